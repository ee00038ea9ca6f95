//! The [`ConflictReport`] and how it is put together from the engine's accumulators.

use serde::{Deserialize, Serialize};

use crate::kernel::{Extremes, NO_PARTNER};
use crate::topk::TopK;
use crate::{Mode, Sigma};

/// The conflicts of a dataset, per action dimension and optionally joint.
///
/// Serialised with serde: the field names below are the JSON keys, `sigma` is a number and
/// `mode` is `"exact"` or `{"pruned": {"tolerance": t}}`. Keys may be added, never renamed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConflictReport {
    /// The kernel width used.
    pub sigma: Sigma,
    /// Rows `M` of the dataset.
    pub rows: usize,
    /// Exact or pruned (with its tolerance).
    pub mode: Mode,
    /// Unordered pairs `i < j` evaluated: `M (M - 1) / 2` in exact mode, fewer in pruned.
    pub evaluated_pairs: u64,
    /// Whether the last [`crate::ConflictTracker::append`] had to recompute everything
    /// because the new rows moved the normalisation bounds (always `false` otherwise).
    pub recomputed: bool,
    /// One entry per action column, in column order.
    pub dimensions: Vec<DimensionConflict>,
    /// The joint measure over all action columns, when asked for.
    pub joint: Option<DimensionConflict>,
}

/// The conflicts of one dimension. Row indices are 0-based positions in the dataset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DimensionConflict {
    /// The action column's name, or `"joint"`.
    pub name: String,
    /// Mean of the full `M x M` matrix, diagonal zeros included: the thesis' dataset-level
    /// figure, `sum_{i != j} c_ij / M^2`.
    pub matrix_mean: f64,
    /// Per row, `max_{j != i} c_ij` (0 for a dataset of one row).
    pub point_max: Vec<f64>,
    /// Per row, the `j` attaining `point_max`: the lowest such `j` in exact mode; `None`
    /// when the row met no other row (one-row dataset, or everything pruned).
    pub point_partner: Vec<Option<usize>>,
    /// Per row, `sum_{j != i} c_ij / (M - 1)` (0 for a dataset of one row).
    pub point_mean: Vec<f64>,
    /// The most conflicting pairs, highest conflict first, ties by `(i, j)`; only pairs
    /// with a conflict above 0, so the list can be shorter than asked.
    pub top_pairs: Vec<ConflictPair>,
    /// How far each output may be from its exact value (all zero in exact mode).
    pub error_bound: ErrorBound,
}

impl DimensionConflict {
    /// The largest per-row conflict, `max_i point_max[i]` (0 for an empty dataset): the
    /// most conflicting pair's value.
    pub fn max(&self) -> f64 {
        self.point_max.iter().copied().fold(0.0, f64::max)
    }
}

/// One conflicting pair `i < j`, with where its rows came from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConflictPair {
    /// The first row (dataset position).
    pub i: usize,
    /// The second row (dataset position), `j > i`.
    pub j: usize,
    /// `c_ij`.
    pub conflict: f64,
    /// Row `i`'s index in the source file.
    pub original_i: usize,
    /// Row `j`'s index in the source file.
    pub original_j: usize,
    /// Row `i`'s trajectory.
    pub trajectory_i: u32,
    /// Row `j`'s trajectory.
    pub trajectory_j: u32,
}

/// Bounds on how much each output of pruned mode may fall short of its exact value.
///
/// Pruned mode only ever leaves pairs out, and a pair left out has weight below the
/// tolerance `t`, so its conflict is below `t * eps_max`, where `eps_max` is the largest
/// dissimilarity the dimension's data allow (the range of its normalised column; 1 with
/// the default normalisation). Every pruned output `v` then satisfies
/// `v <= exact <= v + bound`. Exact mode reports zeros (its outputs are exact up to
/// floating-point rounding).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorBound {
    /// For every `point_max`: `t * eps_max` if the row had any pair left out, else 0.
    pub point_max: f64,
    /// For every `point_mean`: `t * eps_max * (pairs left out of the row) / (M - 1)`,
    /// the largest over rows.
    pub point_mean: f64,
    /// For `matrix_mean`: `t * eps_max * (ordered pairs left out) / M^2`.
    pub matrix_mean: f64,
    /// Every pair with a conflict at or above this value was evaluated: the top pairs
    /// down to this value are exactly the true ones.
    pub exact_above: f64,
}

/// Where rows came from, and the action names: what a report needs beside the numbers.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Provenance {
    pub(crate) original_row: Vec<usize>,
    pub(crate) trajectory: Vec<u32>,
    pub(crate) action_names: Vec<String>,
}

impl Provenance {
    /// The provenance of `data`'s rows.
    pub(crate) fn of(data: &concord_data::Dataset) -> Self {
        Self {
            original_row: data.original_row().to_vec(),
            trajectory: data.trajectory().to_vec(),
            action_names: data.action_names().to_vec(),
        }
    }
}

/// The finished results of a computation, in dataset row order.
pub(crate) struct Outcome<'a> {
    pub(crate) sigma: Sigma,
    pub(crate) mode: Mode,
    pub(crate) recomputed: bool,
    pub(crate) extremes: &'a Extremes,
    pub(crate) evaluated: &'a [u64],
    pub(crate) top: &'a [TopK],
    /// Per dimension, the largest conflict a left-out pair can have (0 in exact mode).
    pub(crate) left_out_max: &'a [f64],
    pub(crate) provenance: &'a Provenance,
}

impl Outcome<'_> {
    /// The report.
    pub(crate) fn report(&self) -> ConflictReport {
        let rows = self.extremes.len();
        let k = self.provenance.action_names.len();
        let dimension = |d: usize| {
            let name = self
                .provenance
                .action_names
                .get(d)
                .map_or("joint", String::as_str);
            self.dimension(d, name)
        };
        ConflictReport {
            sigma: self.sigma,
            rows,
            mode: self.mode,
            evaluated_pairs: self.evaluated.iter().sum::<u64>() / 2,
            recomputed: self.recomputed,
            dimensions: (0..k).map(dimension).collect(),
            joint: (self.top.len() > k).then(|| dimension(k)),
        }
    }

    fn dimension(&self, d: usize, name: &str) -> DimensionConflict {
        let rows = self.extremes.len();
        let others = rows.saturating_sub(1);
        let mut total = 0.0;
        let (mut point_max, mut point_partner, mut point_mean) = (vec![], vec![], vec![]);
        for i in 0..rows {
            let (sum, max, arg) = self.extremes.get(d, i);
            total += sum;
            let met = arg != NO_PARTNER;
            point_max.push(if met { max } else { 0.0 });
            point_partner.push(met.then_some(arg));
            point_mean.push(if others > 0 { sum / others as f64 } else { 0.0 });
        }
        let p = self.provenance;
        let top_pairs = self.top[d]
            .sorted()
            .into_iter()
            .map(|r| ConflictPair {
                i: r.i,
                j: r.j,
                conflict: r.conflict,
                original_i: p.original_row[r.i],
                original_j: p.original_row[r.j],
                trajectory_i: p.trajectory[r.i],
                trajectory_j: p.trajectory[r.j],
            })
            .collect();
        DimensionConflict {
            name: name.to_owned(),
            matrix_mean: if rows > 0 {
                total / (rows * rows) as f64
            } else {
                0.0
            },
            point_max,
            point_partner,
            point_mean,
            top_pairs,
            error_bound: self.error_bound(d),
        }
    }

    fn error_bound(&self, d: usize) -> ErrorBound {
        let rows = self.extremes.len();
        let others = rows.saturating_sub(1) as u64;
        let scale = self.left_out_max[d];
        let most = others - self.evaluated.iter().copied().min().unwrap_or(others);
        let all = rows as u64 * others - self.evaluated.iter().sum::<u64>();
        let any = if most > 0 { scale } else { 0.0 };
        ErrorBound {
            point_max: any,
            point_mean: if others > 0 {
                scale * most as f64 / others as f64
            } else {
                0.0
            },
            matrix_mean: if rows > 0 {
                scale * all as f64 / (rows * rows) as f64
            } else {
                0.0
            },
            exact_above: any,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dimension(point_max: Vec<f64>) -> DimensionConflict {
        DimensionConflict {
            name: "a".into(),
            matrix_mean: 0.0,
            point_partner: vec![None; point_max.len()],
            point_mean: vec![0.0; point_max.len()],
            point_max,
            top_pairs: Vec::new(),
            error_bound: ErrorBound {
                point_max: 0.0,
                point_mean: 0.0,
                matrix_mean: 0.0,
                exact_above: 0.0,
            },
        }
    }

    #[test]
    fn max_is_the_largest_point_max() {
        assert_eq!(dimension(vec![0.2, 0.7, 0.1]).max(), 0.7);
        assert_eq!(dimension(Vec::new()).max(), 0.0);
    }
}
