//! How well a correction resolved the conflicts, judged by what a policy trained on the
//! output would learn: the opposing-pair metric behind the thesis' Table 4.4, made precise,
//! plus the failures that metric cannot see (actions nobody demonstrated, rows rewritten to
//! standing still).
//!
//! Two rows of *different* trajectories form an opposing pair in action dimension `k` when
//! their min-max normalised states are within `radius` (inclusive) and their raw actions in
//! `k` have opposite signs, both with magnitude at least `min_magnitude`. When action `k` is
//! the velocity of a state coordinate (declared in [`PairRule::velocity`]), only
//! *converging* pairs count: each row's action points towards the other row, so an agent
//! between them stalls. A *diverging* pair is a consistent split (the left part goes left,
//! the right part goes right) and does not count; [`Outcome::diverging_left`] reports how
//! many the correction leaves across such a cut.
//!
//! A rewritten row is judged against the original data on the data's own scales
//! ([`JudgeScales`], nothing from declared action ranges):
//! - **near** a state means within [`JudgeScales::near`] on normalised states: three mean
//!   step lengths of the demonstrations ([`mean_step_length`]), and never less than the
//!   pair radius;
//! - a value is **within tolerance** of a demonstrated one when it differs by at most
//!   [`JudgeScales::tolerance`] in its dimension: a quarter of that dimension's standard
//!   deviation over the dataset, or the median change between consecutive steps of one
//!   demonstration when that is larger (noisy demonstrators);
//! - a row is **invented** when its rewritten joint action is, in some dimension, outside
//!   the tolerance of *every* action demonstrated near its state (its own original
//!   included): a per-dimension recombination or an average of two options;
//! - a row is **stalled** when its original action moves (norm at least
//!   [`JudgeScales::still_below`]) and its rewritten one does not; the norm is over the
//!   declared velocity dimensions, or over every action dimension if none is declared, and
//!   the bar is a quarter of the data's median action norm.
//!
//! A correction succeeds when no counted pair is left, no row is invented, stalled rows are
//! at most 2% of the conflict set and values changed outside the conflict set at most 25%
//! of it.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use concord_cluster::KdTree;
use concord_data::{Dataset, Matrix, Normaliser};
use rayon::prelude::*;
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
    /// Diverging pairs (a velocity dimension's consistent split) in the corrected data: the
    /// cuts the correction leaves between options. Reported, not judged.
    pub diverging_left: usize,
    /// Values changed in this dimension.
    pub changed: usize,
    /// Values changed in this dimension at rows outside `O_k`.
    pub overcorrected: usize,
}

/// The data's own scales behind the invented and stalled counts (module docs).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JudgeScales {
    /// Two states are near when their normalised distance is at most this.
    pub near: f64,
    /// Per action dimension, how far a rewritten value may be from a demonstrated one.
    pub tolerance: Vec<f64>,
    /// An action whose movement norm is below this barely moves.
    pub still_below: f64,
}

impl JudgeScales {
    /// The scales of `original` (the uncorrected data) under `rule`.
    pub fn of(original: &Dataset, rule: &PairRule) -> Result<Self, OptionsError> {
        rule.check(original)?;
        let actions = original.actions();
        let steps = consecutive_rows(original);
        let spread = &original.summary()[original.state_dim()..];
        let tolerance = spread
            .iter()
            .enumerate()
            .map(|(k, column)| {
                let changes: Vec<f64> = steps
                    .iter()
                    .map(|&(a, b)| (actions.get(a, k) - actions.get(b, k)).abs())
                    .collect();
                (0.25 * column.std).max(median(changes))
            })
            .collect();
        let norms = (0..original.len())
            .map(|i| movement(rule, actions.row(i)))
            .collect();
        Ok(Self {
            near: rule.radius.max(3.0 * mean_step_length(original)?),
            tolerance,
            still_below: 0.25 * median(norms),
        })
    }

    /// Whether `value` is within tolerance of `demonstrated` in every dimension.
    fn matches(&self, value: &[f64], demonstrated: &[f64]) -> bool {
        value
            .iter()
            .zip(demonstrated)
            .zip(&self.tolerance)
            .all(|((v, d), t)| (v - d).abs() <= *t)
    }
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
    /// Diverging pairs left across a cut, summed (reported, not judged).
    pub diverging_left: usize,
    /// Overcorrected values, summed (for a drop: dropped rows outside every conflict set).
    pub overcorrected: usize,
    /// Rows whose rewritten joint action no demonstrator took near their state.
    pub invented: usize,
    /// Rows whose moving action was rewritten to one that barely moves.
    pub stalled: usize,
    /// The invented rows, ascending.
    pub invented_rows: Vec<usize>,
    /// The stalled rows, ascending.
    pub stalled_rows: Vec<usize>,
    /// The scales `invented` and `stalled` were judged on.
    pub scales: JudgeScales,
    /// No remaining pair, no invented row, `stalled <= 0.02 * |O|` and
    /// `overcorrected <= 0.25 * |O|`.
    pub success: bool,
}

/// How an opposite-sign pair of a velocity dimension moves.
#[derive(Clone, Copy, PartialEq)]
enum Motion {
    /// Counted by the rule: converging, or any opposite pair of a non-velocity dimension.
    Counted,
    /// Each row moves away from the other.
    Diverging,
    /// Neither (rows level in the velocity's state coordinate).
    Level,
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
    let states = crate::space::neighbour_space(data, normaliser)?;
    let tree = KdTree::new(&states)?;
    let mut pairs = pairs_in(data, &states, &tree, rule, k..k + 1, |_| true)?;
    Ok(std::mem::take(&mut pairs[k].counted))
}

/// One action dimension's opposite-sign pairs `(i, j)`, `i < j`, ascending, by how they move
/// ([`Motion::Level`] pairs are not kept).
#[derive(Default)]
struct DimensionPairs {
    counted: Vec<(usize, usize)>,
    diverging: Vec<(usize, usize)>,
}

/// The opposite-sign pairs of every action dimension (only `dims` filled; the others empty)
/// that touch a row `from` accepts (every pair with `|_| true`). Each such row's
/// neighbourhood is visited once for all dimensions, rows in parallel; a pair is found from
/// its first row if `from` accepts it, else from its second, and all are sorted at the end,
/// so the result is the same for any number of threads.
fn pairs_in(
    data: &Dataset,
    states: &Matrix,
    tree: &KdTree,
    rule: &PairRule,
    dims: std::ops::Range<usize>,
    from: impl Fn(usize) -> bool + Sync,
) -> Result<Vec<DimensionPairs>, OptionsError> {
    let (actions, traj) = (data.actions(), data.trajectory());
    let strong = |v: f64| v.abs() >= rule.min_magnitude;
    let per_row: Vec<Vec<(usize, Motion, usize, usize)>> = (0..data.len())
        .into_par_iter()
        .with_min_len(256)
        .map(|i| {
            let mut found = Vec::new();
            if !from(i) || !dims.clone().any(|k| strong(actions.get(i, k))) {
                return Ok(found);
            }
            tree.visit_within(states.row(i), rule.radius, |n| {
                let e = n.row;
                if e == i || (e < i && from(e)) || traj[i] == traj[e] {
                    return;
                }
                let (lo, hi) = (i.min(e), i.max(e));
                for k in dims.clone() {
                    let (a_lo, a_hi) = (actions.get(lo, k), actions.get(hi, k));
                    if strong(a_lo) && strong(a_hi) && a_lo * a_hi < 0.0 {
                        let moves = motion(states, rule, k, (lo, a_lo), (hi, a_hi));
                        found.push((k, moves, lo, hi));
                    }
                }
            })?;
            Ok(found)
        })
        .collect::<Result<_, OptionsError>>()?;
    let mut out: Vec<DimensionPairs> = (0..data.action_dim()).map(|_| Default::default()).collect();
    for (k, moves, i, j) in per_row.into_iter().flatten() {
        match moves {
            Motion::Counted => out[k].counted.push((i, j)),
            Motion::Diverging => out[k].diverging.push((i, j)),
            Motion::Level => {}
        }
    }
    for pairs in &mut out {
        pairs.counted.sort_unstable();
        pairs.diverging.sort_unstable();
    }
    Ok(out)
}

/// How the opposite-sign pair of rows `i`, `j` (with actions `ai`, `aj` in dimension `k`)
/// moves under `rule`.
fn motion(
    states: &Matrix,
    rule: &PairRule,
    k: usize,
    (i, ai): (usize, f64),
    (j, aj): (usize, f64),
) -> Motion {
    match rule.velocity[k] {
        None => Motion::Counted,
        Some(c) => {
            let towards = states.get(j, c) - states.get(i, c);
            if towards * ai > 0.0 && -towards * aj > 0.0 {
                Motion::Counted
            } else if towards * ai < 0.0 && -towards * aj < 0.0 {
                Motion::Diverging
            } else {
                Motion::Level
            }
        }
    }
}

/// Compares a correction with its original: the conflict set, the pairs left (counted and
/// diverging), the values changed outside the conflict set, the invented and stalled rows,
/// and `success`. Both datasets must have the same rows in the same order (as
/// [`option_classes`](crate::option_classes) returns them).
pub fn correction_outcome(
    original: &Dataset,
    corrected: &Dataset,
    rule: &PairRule,
) -> Result<Outcome, OptionsError> {
    rule.check(original)?;
    if original.len() != corrected.len()
        || original.states() != corrected.states()
        || original.action_dim() != corrected.action_dim()
    {
        return Err(OptionsError::Config(
            "the corrected dataset must have the original's rows, states and action columns".into(),
        ));
    }
    let judged = Judged::new(original, rule)?;
    let before = judged.pairs(original)?;
    let after = judged.pairs_after(corrected, &before)?;
    let dimensions = judged.dimensions(
        &before,
        |k| {
            (0..original.len())
                .filter(|&i| original.actions().get(i, k) != corrected.actions().get(i, k))
                .collect()
        },
        |k| (after[k].counted.len(), after[k].diverging.len()),
    );
    let scales = JudgeScales::of(original, rule)?;
    let rewritten: Vec<usize> = (0..original.len())
        .filter(|&i| original.actions().row(i) != corrected.actions().row(i))
        .collect();
    let mut invented_rows = Vec::new();
    for &i in &rewritten {
        let value = corrected.actions().row(i);
        let demonstrated = judged.tree.within(judged.states.row(i), scales.near)?;
        if !demonstrated
            .iter()
            .any(|n| scales.matches(value, original.actions().row(n.row)))
        {
            invented_rows.push(i);
        }
    }
    let stalled_rows: Vec<usize> = rewritten
        .into_iter()
        .filter(|&i| {
            movement(rule, original.actions().row(i)) >= scales.still_below
                && movement(rule, corrected.actions().row(i)) < scales.still_below
        })
        .collect();
    let overcorrected = dimensions.iter().map(|d| d.overcorrected).sum();
    Ok(verdict(
        dimensions,
        overcorrected,
        invented_rows,
        stalled_rows,
        scales,
    ))
}

/// Judges a drop: the rows at `dropped` (positions in `original`) are removed and nothing is
/// rewritten. Pairs left are the original's pairs of two kept rows. A dropped row removes
/// every dimension at once, so per dimension `changed` counts the dropped rows, and
/// `overcorrected` (per dimension and in total, counted once) those outside the conflict
/// set of every dimension. No row can be invented or stalled.
pub fn dropping_outcome(
    original: &Dataset,
    dropped: &[usize],
    rule: &PairRule,
) -> Result<Outcome, OptionsError> {
    rule.check(original)?;
    if let Some(&r) = dropped.iter().find(|&&r| r >= original.len()) {
        return Err(OptionsError::Config(format!(
            "dropped row {r} out of range for {} rows",
            original.len()
        )));
    }
    let mut gone = vec![false; original.len()];
    for &r in dropped {
        gone[r] = true;
    }
    let judged = Judged::new(original, rule)?;
    let before = judged.pairs(original)?;
    let mut in_any = vec![false; original.len()];
    for &(i, j) in before.iter().flat_map(|d| &d.counted) {
        in_any[i] = true;
        in_any[j] = true;
    }
    let outside = (0..original.len())
        .filter(|&r| gone[r] && !in_any[r])
        .count();
    let kept =
        |pairs: &[(usize, usize)]| pairs.iter().filter(|&&(i, j)| !gone[i] && !gone[j]).count();
    let mut dimensions = judged.dimensions(
        &before,
        |_| (0..original.len()).filter(|&r| gone[r]).collect(),
        |k| (kept(&before[k].counted), kept(&before[k].diverging)),
    );
    for d in &mut dimensions {
        d.overcorrected = outside;
    }
    let scales = JudgeScales::of(original, rule)?;
    Ok(verdict(dimensions, outside, Vec::new(), Vec::new(), scales))
}

/// The original's normalised states and their kd-tree, which every count is measured on.
struct Judged<'a> {
    original: &'a Dataset,
    rule: &'a PairRule,
    states: Matrix,
    tree: KdTree,
}

impl<'a> Judged<'a> {
    fn new(original: &'a Dataset, rule: &'a PairRule) -> Result<Self, OptionsError> {
        let normaliser = Normaliser::fit(original.states())?;
        let states = crate::space::neighbour_space(original, &normaliser)?;
        let tree = KdTree::new(&states)?;
        Ok(Self {
            original,
            rule,
            states,
            tree,
        })
    }

    /// The pairs of `data` (the original's rows, maybe other actions), per dimension.
    fn pairs(&self, data: &Dataset) -> Result<Vec<DimensionPairs>, OptionsError> {
        pairs_in(
            data,
            &self.states,
            &self.tree,
            self.rule,
            0..data.action_dim(),
            |_| true,
        )
    }

    /// The pairs of `corrected` (the original's rows, other actions in some), given the
    /// original's pairs `before`: a pair's verdict reads only its two rows' actions (states
    /// and trajectories are the original's), so the pairs of two unchanged rows are the
    /// original's, and only the neighbourhoods of changed rows are searched again.
    fn pairs_after(
        &self,
        corrected: &Dataset,
        before: &[DimensionPairs],
    ) -> Result<Vec<DimensionPairs>, OptionsError> {
        let changed: Vec<bool> = (0..corrected.len())
            .map(|r| corrected.actions().row(r) != self.original.actions().row(r))
            .collect();
        let mut after = pairs_in(
            corrected,
            &self.states,
            &self.tree,
            self.rule,
            0..corrected.action_dim(),
            |r| changed[r],
        )?;
        let unchanged = |&&(i, j): &&(usize, usize)| !changed[i] && !changed[j];
        for (now, was) in after.iter_mut().zip(before) {
            now.counted.extend(was.counted.iter().filter(unchanged));
            now.diverging.extend(was.diverging.iter().filter(unchanged));
            now.counted.sort_unstable();
            now.diverging.sort_unstable();
        }
        Ok(after)
    }

    /// Per dimension: the original's pairs (`before`) and conflict set, the rows
    /// `changed(k)` and the pairs `left(k)` after the correction (counted, diverging).
    fn dimensions(
        &self,
        before: &[DimensionPairs],
        changed: impl Fn(usize) -> Vec<usize>,
        left: impl Fn(usize) -> (usize, usize),
    ) -> Vec<DimensionOutcome> {
        let original = self.original;
        (0..original.action_dim())
            .map(|k| {
                let before = &before[k].counted;
                let mut in_set = vec![false; original.len()];
                for &(i, j) in before {
                    in_set[i] = true;
                    in_set[j] = true;
                }
                let changed = changed(k);
                let (remaining, diverging_left) = left(k);
                DimensionOutcome {
                    name: original.action_names()[k].clone(),
                    pairs_before: before.len(),
                    conflict_set: in_set.iter().filter(|&&b| b).count(),
                    remaining,
                    diverging_left,
                    overcorrected: changed.iter().filter(|&&i| !in_set[i]).count(),
                    changed: changed.len(),
                }
            })
            .collect()
    }
}

/// Sums the dimensions and applies the success rule.
fn verdict(
    dimensions: Vec<DimensionOutcome>,
    overcorrected: usize,
    invented_rows: Vec<usize>,
    stalled_rows: Vec<usize>,
    scales: JudgeScales,
) -> Outcome {
    let conflict_set: usize = dimensions.iter().map(|d| d.conflict_set).sum();
    let remaining = dimensions.iter().map(|d| d.remaining).sum();
    Outcome {
        success: remaining == 0
            && invented_rows.is_empty()
            && stalled_rows.len() as f64 <= 0.02 * conflict_set as f64
            && overcorrected as f64 <= 0.25 * conflict_set as f64,
        diverging_left: dimensions.iter().map(|d| d.diverging_left).sum(),
        dimensions,
        conflict_set,
        remaining,
        overcorrected,
        invented: invented_rows.len(),
        stalled: stalled_rows.len(),
        invented_rows,
        stalled_rows,
        scales,
    }
}

/// Two episodes (trajectories) that conflict: rows of one and rows of the other form
/// counted opposing pairs ([`opposing_pairs`]) in some action dimension.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EpisodeConflict {
    /// The lower trajectory id.
    pub episode: u32,
    /// The higher trajectory id.
    pub other: u32,
    /// Counted pairs between them, summed over the action dimensions.
    pub pairs: usize,
    /// Rows of `episode` in such a pair.
    pub rows: usize,
    /// Rows of `other` in such a pair.
    pub other_rows: usize,
    /// How strongly: the share of the two episodes' rows in such a pair, in `(0, 1]`.
    pub share: f64,
    /// The action columns they conflict in.
    pub dimensions: Vec<String>,
}

/// Which episodes conflict with which, and how strongly, in `data` under `rule`: one entry
/// per pair of trajectories with at least one counted opposing pair, the most pairs first
/// (ties by ids).
pub fn episode_conflicts(
    data: &Dataset,
    rule: &PairRule,
) -> Result<Vec<EpisodeConflict>, OptionsError> {
    rule.check(data)?;
    let judged = Judged::new(data, rule)?;
    let lengths: HashMap<u32, usize> = data
        .trajectory_rows()
        .into_iter()
        .map(|(t, rows)| (t, rows.len()))
        .collect();
    // Per ordered pair of episodes: pair count, the rows of each side, the dimensions.
    type Tally = (usize, BTreeSet<usize>, BTreeSet<usize>, BTreeSet<usize>);
    let mut tally: BTreeMap<(u32, u32), Tally> = BTreeMap::new();
    for (k, pairs) in judged.pairs(data)?.into_iter().enumerate() {
        for (i, j) in pairs.counted {
            let (ti, tj) = (data.trajectory()[i], data.trajectory()[j]);
            let (key, lo, hi) = if ti < tj {
                ((ti, tj), i, j)
            } else {
                ((tj, ti), j, i)
            };
            let entry = tally.entry(key).or_default();
            entry.0 += 1;
            entry.1.insert(lo);
            entry.2.insert(hi);
            entry.3.insert(k);
        }
    }
    let mut conflicts: Vec<EpisodeConflict> = tally
        .into_iter()
        .map(
            |((episode, other), (pairs, rows, other_rows, dims))| EpisodeConflict {
                episode,
                other,
                pairs,
                share: (rows.len() + other_rows.len()) as f64
                    / (lengths[&episode] + lengths[&other]) as f64,
                rows: rows.len(),
                other_rows: other_rows.len(),
                dimensions: dims
                    .into_iter()
                    .map(|k| data.action_names()[k].clone())
                    .collect(),
            },
        )
        .collect();
    conflicts.sort_by(|a, b| {
        b.pairs
            .cmp(&a.pairs)
            .then(a.episode.cmp(&b.episode))
            .then(a.other.cmp(&b.other))
    });
    Ok(conflicts)
}

/// The mean distance between consecutive steps of a trajectory, on min-max normalised
/// states: the data's own step length, for [`PairRule::radius`]. `0` when no trajectory has
/// two rows.
pub fn mean_step_length(data: &Dataset) -> Result<f64, OptionsError> {
    let states = Normaliser::fit(data.states())?.apply(data.states())?;
    let steps = consecutive_rows(data);
    let sum: f64 = steps
        .iter()
        .map(|&(a, b)| {
            let d2: f64 = states
                .row(a)
                .iter()
                .zip(states.row(b))
                .map(|(x, y)| (x - y) * (x - y))
                .sum();
            d2.sqrt()
        })
        .sum();
    Ok(if steps.is_empty() {
        0.0
    } else {
        sum / steps.len() as f64
    })
}

/// Every pair of consecutive rows of one trajectory, in step order.
fn consecutive_rows(data: &Dataset) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    for (_, mut rows) in data.trajectory_rows() {
        rows.sort_by_key(|&r| data.step()[r]);
        pairs.extend(rows.windows(2).map(|w| (w[0], w[1])));
    }
    pairs
}

/// The Euclidean norm of an action over the rule's velocity dimensions, or over every
/// dimension when none is declared.
fn movement(rule: &PairRule, action: &[f64]) -> f64 {
    let any_velocity = rule.velocity.iter().any(Option::is_some);
    action
        .iter()
        .zip(&rule.velocity)
        .filter(|(_, v)| !any_velocity || v.is_some())
        .map(|(a, _)| a * a)
        .sum::<f64>()
        .sqrt()
}

/// The median (mean of the middle two for an even count); `0` for none.
pub(crate) fn median(mut values: Vec<f64>) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    let m = values.len() / 2;
    if values.len() % 2 == 1 {
        values[m]
    } else {
        0.5 * (values[m - 1] + values[m])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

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

    /// Obstacle2D in miniature: two trajectories side by side (x = 0 and 0.1) go forward
    /// `(0, 1)`, then sidestep towards each other, `(1, 0)` and `(-1, 0)`; a third far away
    /// (x = 10) only goes forward.
    fn sidesteps() -> Dataset {
        let mut states = Vec::new();
        let mut actions = Vec::new();
        let mut traj = Vec::new();
        for (t, side) in [(0u32, 1.0), (1, -1.0), (2, 0.0)] {
            let x = [0.0, 0.1, 10.0][t as usize];
            for s in 0..10 {
                states.push([x, f64::from(s)]);
                actions.push(if s < 6 { [0.0, 1.0] } else { [side, 0.0] });
                traj.push(t);
            }
        }
        Dataset::builder(
            Matrix::from_rows(&states).unwrap(),
            Matrix::from_rows(&actions).unwrap(),
        )
        .trajectory(traj)
        .build()
        .unwrap()
    }

    fn rewrite(d: &Dataset, rows: &[usize], action: [f64; 2]) -> Dataset {
        let mut a = d.actions().clone();
        for &r in rows {
            a.set(r, 0, action[0]);
            a.set(r, 1, action[1]);
        }
        d.with_actions(a).unwrap()
    }

    #[test]
    fn standing_still_is_invented_and_stalled_and_the_other_option_is_not() {
        let d = sidesteps();
        let rule = PairRule::new(0.2, vec![Some(0), Some(1)]);
        // The averaging failure: forward rows take the sidesteps' `a_y = 0`.
        let o = correction_outcome(&d, &rewrite(&d, &[4, 5], [0.0, 0.0]), &rule).unwrap();
        assert_eq!(
            (o.invented_rows.clone(), o.stalled_rows.clone()),
            (vec![4, 5], vec![4, 5])
        );
        assert!(!o.success);
        // A per-dimension recombination `(1, 1)`: invented, not stalled.
        let o = correction_outcome(&d, &rewrite(&d, &[3], [1.0, 1.0]), &rule).unwrap();
        assert_eq!((o.invented, o.stalled), (1, 0));
        // The first trajectory's sidesteps relabelled to the second's option.
        let o = correction_outcome(&d, &rewrite(&d, &[6, 7, 8, 9], [-1.0, 0.0]), &rule).unwrap();
        assert_eq!(
            (o.conflict_set, o.invented, o.stalled, o.remaining),
            (8, 0, 0, 0)
        );
        assert!(o.success);
    }

    #[test]
    fn diverging_pairs_are_reported_not_judged() {
        // Rows 0 and 1 move apart across x = 0.5: a consistent split.
        let d = data(
            &[[0.45], [0.55], [0.0], [1.0]],
            &[[-1.0], [1.0], [1.0], [-1.0]],
            vec![0, 1, 2, 3],
        );
        let o = correction_outcome(&d, &d, &PairRule::new(0.2, vec![Some(0)])).unwrap();
        assert_eq!((o.remaining, o.diverging_left, o.success), (0, 1, true));
    }

    #[test]
    fn scales_come_from_the_data() {
        let d = sidesteps();
        let rule = PairRule::new(0.01, vec![Some(0), Some(1)]);
        let s = JudgeScales::of(&d, &rule).unwrap();
        // Steps of 1/9 on y's normalised range (x moves nothing).
        assert!((s.near - 3.0 / 9.0).abs() < 1e-9, "{s:?}");
        assert_eq!(s.still_below, 0.25);
        let std_x = (8.0f64 / 30.0).sqrt();
        assert!((s.tolerance[0] - 0.25 * std_x).abs() < 1e-12);
    }

    fn moving_data() -> impl Strategy<Value = (Dataset, Vec<usize>)> {
        (8usize..40).prop_flat_map(|m| {
            (
                prop::collection::vec((0.0f64..1.0, 0.0f64..1.0), m),
                prop::collection::vec((-1.0f64..1.0, 0.5f64..1.0), m),
                prop::collection::vec(0u32..4, m),
                prop::collection::vec(0usize..m, 1..m),
            )
                .prop_map(|(states, actions, traj, rows)| {
                    let s: Vec<[f64; 2]> = states.iter().map(|&(a, b)| [a, b]).collect();
                    let a: Vec<[f64; 2]> = actions.iter().map(|&(a, b)| [a, b]).collect();
                    let d = Dataset::builder(
                        Matrix::from_rows(&s).unwrap(),
                        Matrix::from_rows(&a).unwrap(),
                    )
                    .trajectory(traj)
                    .build()
                    .unwrap();
                    (d, rows)
                })
        })
    }

    proptest! {
        /// The pairs of one neighbourhood visit per row, rows in parallel, are exactly the
        /// pairs a scan of every two rows finds.
        #[test]
        fn the_pairs_are_every_opposite_pair_within_the_radius(
            (d, _) in moving_data(),
            radius in 0.05f64..0.6,
        ) {
            let rule = PairRule { min_magnitude: 0.3, ..PairRule::new(radius, vec![Some(0), None]) };
            let judged = Judged::new(&d, &rule).unwrap();
            let found = judged.pairs(&d).unwrap();
            let strong = |v: f64| v.abs() >= rule.min_magnitude;
            let near = |i: usize, j: usize| {
                let (a, b) = (judged.states.row(i), judged.states.row(j));
                a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt() <= radius
            };
            for (k, pairs) in found.iter().enumerate() {
                let (mut counted, mut diverging) = (Vec::new(), Vec::new());
                for i in 0..d.len() {
                    for j in i + 1..d.len() {
                        let (ai, aj) = (d.actions().get(i, k), d.actions().get(j, k));
                        if d.trajectory()[i] == d.trajectory()[j]
                            || !strong(ai) || !strong(aj) || ai * aj >= 0.0 || !near(i, j)
                        {
                            continue;
                        }
                        match rule.velocity[k] {
                            None => counted.push((i, j)),
                            Some(c) => {
                                let towards = judged.states.get(j, c) - judged.states.get(i, c);
                                if towards * ai > 0.0 && towards * aj < 0.0 {
                                    counted.push((i, j));
                                } else if towards * ai < 0.0 && towards * aj > 0.0 {
                                    diverging.push((i, j));
                                }
                            }
                        }
                    }
                }
                prop_assert_eq!(&pairs.counted, &counted);
                prop_assert_eq!(&pairs.diverging, &diverging);
            }
        }

        /// The pairs after a correction, from the original's pairs and a search around the
        /// changed rows only, are the pairs a full search of the corrected data finds.
        #[test]
        fn the_pairs_after_a_correction_are_those_of_a_full_search(
            (d, rows) in moving_data(),
            radius in 0.05f64..0.6,
            flip in prop::bool::ANY,
        ) {
            let rule = PairRule { min_magnitude: 0.3, ..PairRule::new(radius, vec![Some(0), None]) };
            let judged = Judged::new(&d, &rule).unwrap();
            let mut a = d.actions().clone();
            for &r in &rows {
                // Flip a row's sign (new pairs and lost ones) or make it weak (lost only).
                let k = r % 2;
                a.set(r, k, if flip { -a.get(r, k) } else { 0.1 });
            }
            let corrected = d.with_actions(a).unwrap();
            let before = judged.pairs(&d).unwrap();
            let after = judged.pairs_after(&corrected, &before).unwrap();
            let full = judged.pairs(&corrected).unwrap();
            for (now, want) in after.iter().zip(&full) {
                prop_assert_eq!(&now.counted, &want.counted);
                prop_assert_eq!(&now.diverging, &want.diverging);
            }
        }

        #[test]
        fn copying_a_nearby_demonstrated_action_is_never_invented((d, rows) in moving_data()) {
            let rule = PairRule::new(0.1, vec![None, None]);
            let scales = JudgeScales::of(&d, &rule).unwrap();
            let states = Normaliser::fit(d.states()).unwrap().apply(d.states()).unwrap();
            let tree = KdTree::new(&states).unwrap();
            let mut a = d.actions().clone();
            for &r in &rows {
                // The farthest row still near r: its action is demonstrated near r.
                let near = tree.within(states.row(r), scales.near).unwrap();
                let far = near.iter().max_by(|x, y| x.distance.total_cmp(&y.distance)).unwrap().row;
                for k in 0..2 {
                    a.set(r, k, d.actions().get(far, k));
                }
            }
            let o = correction_outcome(&d, &d.with_actions(a).unwrap(), &rule).unwrap();
            prop_assert_eq!(o.invented, 0);
        }

        #[test]
        fn an_action_off_the_data_is_invented_and_standing_still_stalls((d, rows) in moving_data()) {
            let rule = PairRule::new(0.1, vec![Some(0), Some(1)]);
            let mut rows = rows;
            rows.sort_unstable();
            rows.dedup();
            let off = rewrite(&d, &rows, [3.0, 3.0]);
            let o = correction_outcome(&d, &off, &rule).unwrap();
            prop_assert_eq!(&o.invented_rows, &rows);
            prop_assert!(!o.success);
            // Every action moves at least 0.5, above a quarter of any median norm <= 1.42.
            let still = rewrite(&d, &rows, [0.0, 0.0]);
            let o = correction_outcome(&d, &still, &rule).unwrap();
            prop_assert_eq!(&o.stalled_rows, &rows);
            prop_assert_eq!(&o.invented_rows, &rows);
        }

        #[test]
        fn no_change_is_judged_clean((d, _) in moving_data()) {
            let o = correction_outcome(&d, &d, &PairRule::new(0.1, vec![Some(0), None])).unwrap();
            prop_assert_eq!((o.invented, o.stalled, o.overcorrected), (0, 0, 0));
            prop_assert_eq!(o.success, o.remaining == 0);
        }
    }

    #[test]
    fn episodes_that_meet_head_on_are_listed_with_their_strength() {
        let d = sidesteps();
        let rule = PairRule::new(0.2, vec![Some(0), Some(1)]);
        let table = episode_conflicts(&d, &rule).unwrap();
        assert_eq!(table.len(), 1, "{table:?}");
        let c = &table[0];
        assert_eq!((c.episode, c.other, c.rows, c.other_rows), (0, 1, 4, 4));
        assert_eq!(c.share, 0.4);
        assert_eq!(c.dimensions, vec!["action_0".to_string()]);
        // Dropping one side's sidesteps leaves no pair and changes nothing outside O.
        let o = dropping_outcome(&d, &[6, 7, 8, 9], &rule).unwrap();
        assert_eq!((o.remaining, o.overcorrected, o.invented), (0, 0, 0));
        assert!(o.success);
        // Dropping the far trajectory resolves nothing and only removes rows outside O.
        let o = dropping_outcome(&d, &[20, 21], &rule).unwrap();
        assert!(
            o.remaining > 0 && o.overcorrected == 2 && !o.success,
            "{o:?}"
        );
    }

    #[test]
    fn step_length_follows_steps() {
        let d = data(&[[0.0], [0.5], [1.0]], &[[0.0]; 3], vec![0, 0, 0]);
        assert_eq!(mean_step_length(&d).unwrap(), 0.5);
    }
}
