//! Mean nearest-neighbour distance: the `d` of the Option Class algorithm (`eps = d * mf`).

use std::num::NonZero;

use concord_data::Matrix;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use crate::kdtree::check_finite;
use crate::{ClusterError, KdTree};

/// Queries per fixed reduction slot. The slots, not the rayon threads, decide how the sum
/// is split, so the result is bitwise identical for any number of threads.
const SLOT_POINTS: usize = 4096;

/// The query point itself and its nearest other point.
const SELF_AND_NEAREST: NonZero<usize> = NonZero::<usize>::MIN.saturating_add(1);

/// The mean over all rows of the Euclidean distance to the nearest *other* row.
///
/// A row with an exact duplicate elsewhere contributes 0: the duplicate is another row at
/// distance 0 (as in scikit-learn's `NearestNeighbors(n_neighbors=2)` taking the second
/// column). Exact, `O(M log M)` for well-spread data; parallel over fixed slots of queries
/// that are summed serially, so bitwise deterministic for any number of rayon threads.
///
/// States with 1 to 8 columns are searched with kiddo's kd-tree, which measured faster for
/// these pure nearest-neighbour queries (see the crate docs); other widths use [`KdTree`].
/// Both compute the same squared distances (`sum_j (a_j - b_j)^2` in column order) and
/// find the exact minimum, so the result does not depend on which index answered.
///
/// Errors on fewer than two rows or a non-finite value.
///
/// ```
/// use concord_cluster::mean_nn_distance;
/// use concord_data::Matrix;
///
/// let states = Matrix::from_rows(&[[0.0, 0.0], [3.0, 4.0], [3.0, 4.0]])?;
/// // Row 0 is 5 from its nearest other row; rows 1 and 2 are duplicates (0).
/// assert_eq!(mean_nn_distance(&states)?, 5.0 / 3.0);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn mean_nn_distance(states: &Matrix) -> Result<f64, ClusterError> {
    check_finite(states)?;
    if states.rows() < 2 {
        return Err(ClusterError::TooFewRows {
            rows: states.rows(),
        });
    }
    let by_kiddo = match states.cols() {
        1 => kiddo_mean_nn::<1>(states),
        2 => kiddo_mean_nn::<2>(states),
        3 => kiddo_mean_nn::<3>(states),
        4 => kiddo_mean_nn::<4>(states),
        5 => kiddo_mean_nn::<5>(states),
        6 => kiddo_mean_nn::<6>(states),
        7 => kiddo_mean_nn::<7>(states),
        8 => kiddo_mean_nn::<8>(states),
        _ => None,
    };
    match by_kiddo {
        Some(d) => Ok(d),
        None => KdTree::new(states)?.mean_nn_distance(),
    }
}

/// The mean nearest-other distance over kiddo's tree, or `None` when kiddo cannot index
/// the rows (more than `u32::MAX` distinct ones).
///
/// Exact duplicates are grouped first and contribute 0 without a query: kiddo's k-nearest
/// search keeps descending into boxes at distance equal to its current bound, so on many
/// identical points (bound 0, every box at 0) each query visits them all, which measured
/// quadratic. Only rows without a duplicate are queried, against the distinct points, where
/// the second hit (after the point itself) is the nearest other row.
fn kiddo_mean_nn<const K: usize>(states: &Matrix) -> Option<f64> {
    // `+ 0.0` turns -0.0 into 0.0 (equal as coordinates, distinct under `total_cmp`) and
    // changes no other value or distance.
    let points: Vec<[f64; K]> = states
        .iter_rows()
        .map(|row| std::array::from_fn(|j| row[j] + 0.0))
        .collect();
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.par_sort_unstable_by(|&a, &b| {
        let (pa, pb) = (&points[a], &points[b]);
        pa.iter()
            .zip(pb)
            .map(|(x, y)| x.total_cmp(y))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let mut distinct: Vec<[f64; K]> = Vec::new();
    // Per row: its index in `distinct`, or `None` when another row equals it.
    let mut slot_of: Vec<Option<u32>> = vec![None; points.len()];
    for group in order.chunk_by(|&a, &b| points[a] == points[b]) {
        if let [row] = group {
            slot_of[*row] = Some(u32::try_from(distinct.len()).ok()?);
        }
        distinct.push(points[group[0]]);
    }
    let tree = ImmutableKdTree::<f64, K>::new_from_slice(&distinct).ok()?;
    Some(mean_over_slots(points.len(), |row| match slot_of[row] {
        None => 0.0,
        Some(slot) => {
            let found = tree
                .query(&distinct[slot as usize])
                .nearest_n::<SquaredEuclidean<f64>>(SELF_AND_NEAREST)
                .execute();
            // A row without a duplicate exists only with n >= 2 rows, so there are at
            // least 2 distinct points and the query returns 2.
            found[1].distance
        }
    }))
}

/// `(1/n) sum_i sqrt(d2(i))`, with the `n` terms computed in parallel in fixed slots
/// that are summed serially in slot order.
fn mean_over_slots(n: usize, d2: impl Fn(usize) -> f64 + Sync) -> f64 {
    let slots: Vec<f64> = (0..n.div_ceil(SLOT_POINTS))
        .into_par_iter()
        .map(|slot| {
            (slot * SLOT_POINTS..n.min((slot + 1) * SLOT_POINTS))
                .fold(0.0, |sum, i| sum + d2(i).sqrt())
        })
        .collect();
    slots.iter().fold(0.0, |sum, s| sum + s) / n as f64
}

impl KdTree {
    /// The mean distance from each indexed point to its nearest other point, with this
    /// tree; see [`mean_nn_distance`].
    pub fn mean_nn_distance(&self) -> Result<f64, ClusterError> {
        let n = self.len();
        if n < 2 {
            return Err(ClusterError::TooFewRows { rows: n });
        }
        // Summed in row order, like the kiddo path, so both give the same bits.
        let mut pos_of_row = vec![0; n];
        for pos in 0..n {
            pos_of_row[self.row_of(pos)] = pos;
        }
        Ok(mean_over_slots(n, |row| {
            // With n >= 2 points every point has another one to be nearest to.
            self.nearest_other_distance2(pos_of_row[row])
                .expect("n >= 2")
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn too_few_rows_is_an_error() {
        assert_eq!(
            mean_nn_distance(&Matrix::zeros(1, 2)),
            Err(ClusterError::TooFewRows { rows: 1 })
        );
        assert_eq!(
            mean_nn_distance(&Matrix::zeros(0, 2)),
            Err(ClusterError::TooFewRows { rows: 0 })
        );
    }

    #[test]
    fn one_dimensional_spacing() {
        let m = Matrix::new(4, 1, vec![0.0, 1.0, 3.0, 7.0]).unwrap();
        // Nearest others: 1, 1, 2, 4.
        assert_eq!(mean_nn_distance(&m).unwrap(), 2.0);
    }

    #[test]
    fn all_duplicates_give_zero() {
        assert_eq!(mean_nn_distance(&Matrix::zeros(50, 3)).unwrap(), 0.0);
        // Many identical points (quadratic for kiddo's search if not grouped first).
        assert_eq!(mean_nn_distance(&Matrix::zeros(20_000, 2)).unwrap(), 0.0);
        let mut m = Matrix::zeros(20_001, 2);
        m.set(20_000, 0, -3.0);
        m.set(20_000, 1, 4.0);
        assert_eq!(mean_nn_distance(&m).unwrap(), 5.0 / 20_001.0);
        // -0.0 duplicates 0.0.
        let signed = Matrix::new(3, 1, vec![0.0, -0.0, 2.0]).unwrap();
        assert_eq!(mean_nn_distance(&signed).unwrap(), 2.0 / 3.0);
    }

    #[test]
    fn kiddo_and_own_tree_agree_bitwise() {
        // Every width kiddo serves, with duplicates and repeated coordinates.
        for cols in 1..=9 {
            let data: Vec<f64> = (0..300 * cols)
                .map(|i| ((i * 7919) % 101) as f64 * 0.01)
                .collect();
            let m = Matrix::new(300, cols, data).unwrap();
            let own = KdTree::new(&m).unwrap().mean_nn_distance().unwrap();
            assert_eq!(
                mean_nn_distance(&m).unwrap().to_bits(),
                own.to_bits(),
                "{cols}"
            );
        }
    }

    #[test]
    fn non_finite_states_are_errors() {
        let m = Matrix::new(3, 1, vec![0.0, f64::NAN, 1.0]).unwrap();
        assert!(matches!(
            mean_nn_distance(&m),
            Err(ClusterError::NonFiniteState {
                row: 1,
                column: 0,
                ..
            })
        ));
    }
}
