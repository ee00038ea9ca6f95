//! Step 5: whether a cluster is an option class, and the one label it gets.

use concord_cluster::{Bandwidth, Grid, Kde, KdeConfig, Kernel, PeakOptions, find_peaks};
use concord_data::ActionDim;
use rand::RngExt;
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use serde::Serialize;

use crate::score::compare_rows;
use crate::{LabelSelector, OptionsError};

/// Density peaks lower than this fraction of the highest peak's prominence are ripples of
/// the kernel, not a second way of acting.
const MIN_RELATIVE_PROMINENCE: f64 = 0.05;

/// An alternative needs at least this fraction of the label's weight (density or count) to
/// be the one the label rejects.
const MIN_REJECTED_WEIGHT: f64 = 0.25;

/// The alternative a label rejects: among the candidates `(value, weight)` other than the
/// label with enough weight, the one farthest from the label. Farthest, not heaviest: in a
/// cluster of left, right and a few standing-still rows, left's opponent is right.
fn rejected_alternative(
    label: f64,
    label_weight: f64,
    candidates: impl Iterator<Item = (f64, f64)>,
) -> Option<Vec<f64>> {
    candidates
        .filter(|&(v, w)| v != label && w >= MIN_REJECTED_WEIGHT * label_weight)
        .max_by(|a, b| {
            (a.0 - label)
                .abs()
                .total_cmp(&(b.0 - label).abs())
                .then(b.0.total_cmp(&a.0))
        })
        .map(|(v, _)| vec![v])
}

/// Why a class got its label.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "rule", rename_all = "snake_case")]
pub enum LabelReason {
    /// The most frequent value: `count` of the class's `total` rows.
    Frequency {
        /// Rows with the label.
        count: usize,
        /// Rows in the class.
        total: usize,
    },
    /// Drawn with probability `probability` (its frequency).
    Proportional {
        /// The chance it had.
        probability: f64,
    },
    /// The highest kernel-density peak; `peaks` lists every peak found as
    /// `(location, height)`, highest first.
    KdePeak {
        /// The label's density.
        height: f64,
        /// The kernel's bandwidth in action units.
        bandwidth: f64,
        /// All peaks, highest first.
        peaks: Vec<(f64, f64)>,
    },
    /// The joint resolution's vote: the option shown by the most trajectories in and around
    /// the class.
    Vote {
        /// Trajectories that voted for the winner.
        support: usize,
        /// Trajectories whose stretch in the class shows the winner.
        trajectories: usize,
        /// Options the class has.
        options: usize,
    },
    /// The candidate action row whose rows the detector is least uncertain about.
    LeastUncertain {
        /// Its mean normalised score.
        uncertainty: f64,
        /// How many of the class's rows carry it.
        count: usize,
    },
}

/// The verdict on one cluster of one channel.
pub(crate) struct Verdict {
    /// The label, one value per dimension of the channel.
    pub label: Vec<f64>,
    /// The strongest alternative the label replaces (for fringe growth).
    pub rejected: Option<Vec<f64>>,
    pub reason: LabelReason,
}

/// Distinct values with their counts, ascending by value.
fn frequencies(values: &[f64]) -> Vec<(f64, usize)> {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let mut out: Vec<(f64, usize)> = Vec::new();
    for v in sorted {
        match out.last_mut() {
            Some((last, n)) if *last == v => *n += 1,
            _ => out.push((v, 1)),
        }
    }
    out
}

/// Values by descending frequency, ties by ascending value.
fn by_frequency(values: &[f64]) -> Vec<(f64, usize)> {
    let mut f = frequencies(values);
    f.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.total_cmp(&b.0)));
    f
}

/// One dimension's verdict: `None` when the cluster agrees (one value; for continuous
/// actions, one density peak and a spread within `spread_tolerance` of the range).
/// `stream` and `seed` seed the proportional draw.
pub(crate) fn one_dimension(
    values: &[f64],
    dim: &ActionDim,
    selector: LabelSelector,
    spread_tolerance: f64,
    seed: u64,
    stream: u64,
) -> Result<Option<Verdict>, OptionsError> {
    if frequencies(values).len() < 2 {
        return Ok(None);
    }
    let (lo, hi) = dim.bounds();
    let spread_exceeded = || {
        let (min, max) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        max - min > spread_tolerance * (hi - lo)
    };
    match (selector, dim) {
        (
            LabelSelector::KdePeak {
                kernel, bandwidth, ..
            },
            ActionDim::Discrete { levels },
        ) => discrete_kde(values, levels, kernel, bandwidth, (lo, hi)).map(Some),
        (
            LabelSelector::KdePeak {
                kernel,
                bandwidth,
                grid,
            },
            ActionDim::Continuous { .. },
        ) => {
            let verdict = continuous_kde(values, kernel, bandwidth, grid, (lo, hi))?;
            Ok((verdict.rejected.is_some() || spread_exceeded()).then_some(verdict))
        }
        (_, ActionDim::Continuous { .. }) if !spread_exceeded() => Ok(None),
        (LabelSelector::Greedy, _) => Ok(Some(greedy(values))),
        (LabelSelector::Proportional, _) => Ok(Some(proportional(values, seed, stream))),
    }
}

fn greedy(values: &[f64]) -> Verdict {
    let ranked = by_frequency(values);
    let (label, count) = ranked[0];
    Verdict {
        label: vec![label],
        rejected: rejected_alternative(
            label,
            count as f64,
            ranked.iter().map(|&(v, n)| (v, n as f64)),
        ),
        reason: LabelReason::Frequency {
            count: ranked[0].1,
            total: values.len(),
        },
    }
}

fn proportional(values: &[f64], seed: u64, stream: u64) -> Verdict {
    let distinct = frequencies(values);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    let mut draw = rng.random_range(0..values.len());
    let mut chosen = distinct[distinct.len() - 1];
    for &(v, n) in &distinct {
        if draw < n {
            chosen = (v, n);
            break;
        }
        draw -= n;
    }
    let rejected = rejected_alternative(
        chosen.0,
        chosen.1 as f64,
        distinct.iter().map(|&(v, n)| (v, n as f64)),
    );
    Verdict {
        label: vec![chosen.0],
        rejected,
        reason: LabelReason::Proportional {
            probability: chosen.1 as f64 / values.len() as f64,
        },
    }
}

/// The density of `values`, rescaled to the unit interval of the action range `(lo, hi)`;
/// a fixed bandwidth is in those units.
fn unit_kde(
    values: &[f64],
    kernel: Kernel,
    bandwidth: Bandwidth,
    (lo, hi): (f64, f64),
) -> Result<Kde, OptionsError> {
    let span = hi - lo;
    let unit: Vec<f64> = values.iter().map(|v| (v - lo) / span).collect();
    Ok(Kde::new(&unit, KdeConfig { kernel, bandwidth })?)
}

/// Thesis Fig. 4.3: density on a grid over the action range, padded by one bandwidth so a
/// mode at the range's edge (clipped actions) is still an interior peak; the highest peak is
/// the label, the second the rejected alternative.
fn continuous_kde(
    values: &[f64],
    kernel: Kernel,
    bandwidth: Bandwidth,
    grid: usize,
    (lo, hi): (f64, f64),
) -> Result<Verdict, OptionsError> {
    let span = hi - lo;
    let kde = unit_kde(values, kernel, bandwidth, (lo, hi))?;
    let h = kde.bandwidth();
    let grid = Grid::new(-h, 1.0 + h, grid)?;
    let density = kde.evaluate(&grid);
    let mut peaks = find_peaks(&density, PeakOptions::default())?;
    let strongest = peaks.iter().map(|p| p.prominence).fold(0.0, f64::max);
    peaks.retain(|p| p.prominence >= MIN_RELATIVE_PROMINENCE * strongest);
    let to_action = |i: usize| lo + span * grid.point(i).clamp(0.0, 1.0);
    let (best_index, best_height) = match peaks.first() {
        Some(p) => (p.index, p.height),
        // A density whose maximum is not a strict interior maximum (e.g. a plateau touching
        // the padded edge): its highest grid point is still the mode.
        None => density
            .iter()
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |best, (i, &d)| {
                if d > best.1 { (i, d) } else { best }
            }),
    };
    let label = to_action(best_index);
    Ok(Verdict {
        label: vec![label],
        rejected: rejected_alternative(
            label,
            best_height,
            peaks.iter().map(|p| (to_action(p.index), p.height)),
        ),
        reason: LabelReason::KdePeak {
            height: best_height / span,
            bandwidth: h * span,
            peaks: peaks
                .iter()
                .map(|p| (to_action(p.index), p.height / span))
                .collect(),
        },
    })
}

/// The density evaluated at the levels only: the label is always a level.
fn discrete_kde(
    values: &[f64],
    levels: &[f64],
    kernel: Kernel,
    bandwidth: Bandwidth,
    range: (f64, f64),
) -> Result<Verdict, OptionsError> {
    let span = range.1 - range.0;
    let kde = unit_kde(values, kernel, bandwidth, range)?;
    let present = frequencies(values);
    let mut ranked: Vec<(f64, f64)> = levels
        .iter()
        .filter(|l| present.iter().any(|(v, _)| v == *l))
        .map(|&l| (l, kde.density((l - range.0) / span) / span))
        .collect();
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.total_cmp(&b.0)));
    let (label, height) = ranked[0];
    Ok(Verdict {
        label: vec![label],
        rejected: rejected_alternative(label, height, ranked.iter().copied()),
        reason: LabelReason::KdePeak {
            height: ranked[0].1,
            bandwidth: kde.bandwidth() * span,
            peaks: ranked,
        },
    })
}

/// Co-dependent actions: the candidates are the distinct action rows of the class; the label
/// is the one whose rows have the lowest mean score (ties: the more frequent, then the
/// lexicographically smaller). `None` when every row acts the same.
pub(crate) fn joint(rows: &[&[f64]], scores: &[f64]) -> Option<Verdict> {
    let mut candidates: Vec<(&[f64], f64, usize)> = Vec::new();
    for (row, &s) in rows.iter().zip(scores) {
        match candidates.iter_mut().find(|c| c.0 == *row) {
            Some(c) => {
                c.1 += s;
                c.2 += 1;
            }
            None => candidates.push((row, s, 1)),
        }
    }
    if candidates.len() < 2 {
        return None;
    }
    candidates.iter_mut().for_each(|c| c.1 /= c.2 as f64);
    let mut ranked = candidates.clone();
    ranked.sort_by(|a, b| {
        a.1.total_cmp(&b.1)
            .then(b.2.cmp(&a.2))
            .then(compare_rows(a.0, b.0))
    });
    let best = ranked[0];
    let mut alternatives: Vec<_> = candidates.iter().filter(|c| c.0 != best.0).collect();
    alternatives.sort_by(|a, b| b.2.cmp(&a.2).then(compare_rows(a.0, b.0)));
    Some(Verdict {
        label: best.0.to_vec(),
        rejected: alternatives.first().map(|c| c.0.to_vec()),
        reason: LabelReason::LeastUncertain {
            uncertainty: best.1,
            count: best.2,
        },
    })
}

/// Whether `value` sits on the rejected alternative's side: nearer to it than to the label by
/// at least half the label-alternative distance (a point three quarters of the way over).
pub(crate) fn on_rejected_side(value: &[f64], label: &[f64], rejected: &[f64]) -> bool {
    let dist = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt()
    };
    dist(value, label) - dist(value, rejected) >= 0.5 * dist(label, rejected)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn continuous() -> ActionDim {
        ActionDim::continuous(-1.0, 1.0).unwrap()
    }

    #[test]
    fn kde_picks_the_heavier_mode_even_at_the_range_edge() {
        let mut values = vec![-1.0; 7];
        values.extend([0.98, 1.0, 1.0]);
        let v = one_dimension(&values, &continuous(), LabelSelector::default(), 0.25, 0, 0)
            .unwrap()
            .unwrap();
        assert!((v.label[0] + 1.0).abs() < 0.02, "label {:?}", v.label);
        let rejected = v.rejected.unwrap()[0];
        assert!((rejected - 1.0).abs() < 0.05, "rejected {rejected}");
    }

    #[test]
    fn one_peak_and_small_spread_is_no_class() {
        let values = [0.5, 0.52, 0.48, 0.51];
        for selector in [
            LabelSelector::default(),
            LabelSelector::Greedy,
            LabelSelector::Proportional,
        ] {
            assert!(
                one_dimension(&values, &continuous(), selector, 0.25, 0, 0)
                    .unwrap()
                    .is_none()
            );
        }
    }

    #[test]
    fn greedy_breaks_ties_by_smallest_value() {
        let dim = ActionDim::discrete([-1.0, 0.0, 1.0]).unwrap();
        let v = one_dimension(
            &[1.0, -1.0, 1.0, -1.0],
            &dim,
            LabelSelector::Greedy,
            0.0,
            0,
            0,
        )
        .unwrap()
        .unwrap();
        assert_eq!((v.label, v.rejected), (vec![-1.0], Some(vec![1.0])));
    }

    #[test]
    fn proportional_is_seeded() {
        let dim = ActionDim::discrete([0.0, 1.0]).unwrap();
        let values = [0.0, 1.0, 1.0, 0.0, 1.0];
        let draw = |seed| {
            one_dimension(&values, &dim, LabelSelector::Proportional, 0.0, seed, 3)
                .unwrap()
                .unwrap()
                .label
        };
        assert_eq!(draw(5), draw(5));
        let labels: Vec<_> = (0..40).map(draw).collect();
        assert!(labels.contains(&vec![0.0]) && labels.contains(&vec![1.0]));
    }

    #[test]
    fn joint_label_is_the_least_uncertain_row() {
        let a = [1.0, 0.0];
        let b = [0.0, 1.0];
        let rows: Vec<&[f64]> = vec![&a, &b, &b, &a];
        let v = joint(&rows, &[0.2, 0.9, 0.7, 0.4]).unwrap();
        assert_eq!(v.label, a.to_vec());
        assert_eq!(v.rejected, Some(b.to_vec()));
    }

    #[test]
    fn rejected_side_needs_three_quarters_of_the_way() {
        assert!(on_rejected_side(&[0.6], &[-1.0], &[1.0]));
        assert!(!on_rejected_side(&[0.05], &[-1.0], &[1.0]));
        assert!(!on_rejected_side(&[-0.9], &[-1.0], &[1.0]));
    }
}
