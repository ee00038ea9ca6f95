//! How well a correction resolved the conflicts: the opposing-pair metric behind the thesis'
//! Table 4.4, made precise.
//!
//! Two rows of *different* trajectories form an opposing pair in action dimension `k` when
//! their min-max normalised states are within `radius` (inclusive) and their raw actions in
//! `k` have opposite signs, both with magnitude at least `min_magnitude`. When action `k` is
//! the velocity of a state coordinate (declared in [`PairRule::velocity`]), only
//! *converging* pairs count: each row's action points towards the other row, so an agent
//! between them stalls. A diverging pair is a consistent split (the left part goes left, the
//! right part goes right) and does not count.

use concord_cluster::KdTree;
use concord_data::{Dataset, Matrix, Normaliser};
use serde::Serialize;

use crate::OptionsError;

/// What counts as an opposing pair.
#[derive(Clone, Debug, PartialEq)]
pub struct PairRule {
    /// Neighbourhood radius on normalised states; the environments use 1.5 step lengths
    /// (see [`mean_step_length`]).
    pub radius: f64,
    /// Both actions need at least this magnitude. Default 0.5.
    pub min_magnitude: f64,
    /// Per action dimension, the state column it is the velocity of (`None`: not a velocity,
    /// every opposing pair counts).
    pub velocity: Vec<Option<usize>>,
}

impl PairRule {
    /// A rule with the default magnitude 0.5.
    pub fn new(radius: f64, velocity: Vec<Option<usize>>) -> Self {
        Self {
            radius,
            min_magnitude: 0.5,
            velocity,
        }
    }

    fn check(&self, data: &Dataset) -> Result<(), OptionsError> {
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return Err(OptionsError::Config(format!(
                "pair radius must be positive, got {}",
                self.radius
            )));
        }
        if self.velocity.len() != data.action_dim() {
            return Err(OptionsError::Config(format!(
                "the velocity map has {} entries for {} action columns",
                self.velocity.len(),
                data.action_dim()
            )));
        }
        if let Some(c) = self
            .velocity
            .iter()
            .flatten()
            .find(|&&c| c >= data.state_dim())
        {
            return Err(OptionsError::Config(format!(
                "velocity of state column {c}, but there are {} state columns",
                data.state_dim()
            )));
        }
        Ok(())
    }
}

/// The conflict metrics of one action dimension.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DimensionOutcome {
    /// The action column.
    pub name: String,
    /// Counted pairs in the original data.
    pub pairs_before: usize,
    /// `|O_k|`: rows with a counted partner in the original data.
    pub conflict_set: usize,
    /// Counted pairs left in the corrected data.
    pub remaining: usize,
    /// Values changed in this dimension.
    pub changed: usize,
    /// Values changed in this dimension at rows outside `O_k`.
    pub overcorrected: usize,
}

/// The metrics over every dimension, and the verdict.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Outcome {
    /// Per action dimension.
    pub dimensions: Vec<DimensionOutcome>,
    /// `|O|`, summed over dimensions.
    pub conflict_set: usize,
    /// Remaining pairs, summed.
    pub remaining: usize,
    /// Overcorrected values, summed.
    pub overcorrected: usize,
    /// No remaining pair in any dimension and `overcorrected <= 0.25 * |O|`.
    pub success: bool,
}

/// The counted pairs `(i, j)`, `i < j`, of action dimension `k`, with states normalised by
/// `normaliser` (fit it on the original data so before and after use the same scale).
pub fn opposing_pairs(
    data: &Dataset,
    normaliser: &Normaliser,
    rule: &PairRule,
    k: usize,
) -> Result<Vec<(usize, usize)>, OptionsError> {
    rule.check(data)?;
    let states = normaliser.apply(data.states())?;
    let tree = KdTree::new(&states)?;
    pairs_in(data, &states, &tree, rule, k)
}

fn pairs_in(
    data: &Dataset,
    states: &Matrix,
    tree: &KdTree,
    rule: &PairRule,
    k: usize,
) -> Result<Vec<(usize, usize)>, OptionsError> {
    let a = |i: usize| data.actions().get(i, k);
    let strong = |v: f64| v.abs() >= rule.min_magnitude;
    let mut pairs = Vec::new();
    for i in 0..data.len() {
        if !strong(a(i)) {
            continue;
        }
        for n in tree.within(states.row(i), rule.radius)? {
            let j = n.row;
            if j <= i
                || data.trajectory()[i] == data.trajectory()[j]
                || !strong(a(j))
                || a(i) * a(j) >= 0.0
            {
                continue;
            }
            let counts = match rule.velocity[k] {
                None => true,
                Some(c) => {
                    let towards = states.get(j, c) - states.get(i, c);
                    towards * a(i) > 0.0 && -towards * a(j) > 0.0
                }
            };
            if counts {
                pairs.push((i, j));
            }
        }
    }
    pairs.sort_unstable();
    Ok(pairs)
}

/// Compares a correction with its original: the conflict set, the pairs left, the values
/// changed outside the conflict set, and `success`. Both datasets must have the same rows in
/// the same order (as [`option_classes`](crate::option_classes) returns them).
pub fn correction_outcome(
    original: &Dataset,
    corrected: &Dataset,
    rule: &PairRule,
) -> Result<Outcome, OptionsError> {
    rule.check(original)?;
    if original.len() != corrected.len() || original.states() != corrected.states() {
        return Err(OptionsError::Config(
            "the corrected dataset must have the original's rows and states".into(),
        ));
    }
    let normaliser = Normaliser::fit(original.states())?;
    let states = normaliser.apply(original.states())?;
    let tree = KdTree::new(&states)?;
    let mut dimensions = Vec::with_capacity(original.action_dim());
    for k in 0..original.action_dim() {
        let before = pairs_in(original, &states, &tree, rule, k)?;
        let mut in_set = vec![false; original.len()];
        for &(i, j) in &before {
            in_set[i] = true;
            in_set[j] = true;
        }
        let changed: Vec<usize> = (0..original.len())
            .filter(|&i| original.actions().get(i, k) != corrected.actions().get(i, k))
            .collect();
        dimensions.push(DimensionOutcome {
            name: original.action_names()[k].clone(),
            pairs_before: before.len(),
            conflict_set: in_set.iter().filter(|&&b| b).count(),
            remaining: pairs_in(corrected, &states, &tree, rule, k)?.len(),
            overcorrected: changed.iter().filter(|&&i| !in_set[i]).count(),
            changed: changed.len(),
        });
    }
    let conflict_set = dimensions.iter().map(|d| d.conflict_set).sum();
    let remaining = dimensions.iter().map(|d| d.remaining).sum();
    let overcorrected: usize = dimensions.iter().map(|d| d.overcorrected).sum();
    Ok(Outcome {
        success: remaining == 0 && overcorrected as f64 <= 0.25 * conflict_set as f64,
        dimensions,
        conflict_set,
        remaining,
        overcorrected,
    })
}

/// The mean distance between consecutive steps of a trajectory, on min-max normalised
/// states: the data's own step length, for [`PairRule::radius`]. `0` when no trajectory has
/// two rows.
pub fn mean_step_length(data: &Dataset) -> Result<f64, OptionsError> {
    let states = Normaliser::fit(data.states())?.apply(data.states())?;
    let (mut sum, mut n) = (0.0, 0usize);
    for (_, mut rows) in data.trajectory_rows() {
        rows.sort_by_key(|&r| data.step()[r]);
        for w in rows.windows(2) {
            let d2: f64 = states
                .row(w[0])
                .iter()
                .zip(states.row(w[1]))
                .map(|(a, b)| (a - b) * (a - b))
                .sum();
            sum += d2.sqrt();
            n += 1;
        }
    }
    Ok(if n == 0 { 0.0 } else { sum / n as f64 })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(states: &[[f64; 1]], actions: &[[f64; 1]], traj: Vec<u32>) -> Dataset {
        Dataset::builder(
            Matrix::from_rows(states).unwrap(),
            Matrix::from_rows(actions).unwrap(),
        )
        .trajectory(traj)
        .build()
        .unwrap()
    }

    #[test]
    fn only_converging_pairs_of_different_trajectories_count() {
        // Row 0 at 0.0 moves right, row 1 at 0.1 moves left: converging.
        // Rows 2 (at 0.9, left) and 3 (at 1.0, right): diverging.
        let d = data(
            &[[0.0], [0.1], [0.9], [1.0]],
            &[[1.0], [-1.0], [-1.0], [1.0]],
            vec![0, 1, 0, 1],
        );
        let norm = Normaliser::fit(d.states()).unwrap();
        let velocity = PairRule::new(0.15, vec![Some(0)]);
        assert_eq!(
            opposing_pairs(&d, &norm, &velocity, 0).unwrap(),
            vec![(0, 1)]
        );
        let any = PairRule::new(0.15, vec![None]);
        assert_eq!(
            opposing_pairs(&d, &norm, &any, 0).unwrap(),
            vec![(0, 1), (2, 3)]
        );
        let same = data(&[[0.0], [0.1]], &[[1.0], [-1.0]], vec![0, 0]);
        let norm = Normaliser::fit(same.states()).unwrap();
        assert!(opposing_pairs(&same, &norm, &any, 0).unwrap().is_empty());
    }

    #[test]
    fn outcome_counts_remaining_and_overcorrected() {
        let d = data(
            &[[0.0], [0.05], [0.5], [1.0]],
            &[[1.0], [-1.0], [1.0], [1.0]],
            vec![0, 1, 2, 3],
        );
        let rule = PairRule::new(0.1, vec![Some(0)]);
        let fixed = d
            .with_actions(Matrix::from_rows(&[[1.0], [1.0], [1.0], [1.0]]).unwrap())
            .unwrap();
        let o = correction_outcome(&d, &fixed, &rule).unwrap();
        assert_eq!(
            (o.conflict_set, o.remaining, o.overcorrected, o.success),
            (2, 0, 0, true)
        );
        let over = d
            .with_actions(Matrix::from_rows(&[[1.0], [1.0], [-1.0], [1.0]]).unwrap())
            .unwrap();
        let o = correction_outcome(&d, &over, &rule).unwrap();
        assert_eq!((o.remaining, o.overcorrected, o.success), (0, 1, false));
        let o = correction_outcome(&d, &d, &rule).unwrap();
        assert_eq!((o.remaining, o.success), (1, false));
    }

    #[test]
    fn step_length_follows_steps() {
        let d = data(&[[0.0], [0.5], [1.0]], &[[0.0]; 3], vec![0, 0, 0]);
        assert_eq!(mean_step_length(&d).unwrap(), 0.5);
    }
}
