//! Cutting a dataset into parts that can be processed apart: by group first, then, inside a
//! group too large for one part, by state-space cells with a halo.
//!
//! Conflicts are local in state space and never cross groups (tasks), so any computation
//! that only looks at the rows within a radius `r` of a row — neighbour counts, DBSCAN's
//! core test, the nearest neighbour when it is nearer than `r`, a kernel weight above a
//! tolerance — gives the same answer for a part's *core* rows on the part alone as on the
//! whole dataset, provided the part holds every row of the group within `r` of its cells
//! (the *halo*). That is the contract of [`partition`], and what its tests check.

use concord_data::Matrix;

use crate::ClusterError;
use crate::kdtree::axis_gap;

/// How [`partition`] cuts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PartitionConfig {
    /// The most core rows a part may own (at least 1). A group with at most this many rows
    /// is one part with no halo; a larger one is cut into cells of at most this many rows.
    pub max_core_rows: usize,
    /// Every row of the group within this Euclidean distance of a cell (its closed box)
    /// joins the cell's part as a halo row. Finite and `>= 0`.
    pub halo: f64,
}

/// One part: the rows it owns and the rows it only reads. Row numbers are positions in the
/// partitioned matrix, ascending.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Part {
    /// The group every row of the part belongs to (0 when no groups were given).
    pub group: u32,
    /// The rows this part owns: every row is a core row of exactly one part.
    pub core: Vec<usize>,
    /// Rows of other cells of the same group within `halo` of this part's cell.
    pub halo: Vec<usize>,
}

impl Part {
    /// Core and halo rows together, ascending: what the part's computation reads.
    pub fn rows(&self) -> Vec<usize> {
        let mut rows: Vec<usize> = self.core.iter().chain(&self.halo).copied().collect();
        rows.sort_unstable();
        rows
    }
}

/// Cuts the rows of `states` into [`Part`]s: first by `groups` (one key per row; `None`:
/// one group), then every group with more than `max_core_rows` rows by recursive median
/// splits along the widest side of its cell, each cell with the halo of
/// [`PartitionConfig::halo`].
///
/// Guarantees (tested): every row is a core row of exactly one part; a part has at most
/// `max_core_rows` core rows and only rows of its group; for every core row `i` of a part,
/// every row `j` of the same group with `||x_i - x_j|| <= halo` is in the part. Parts come
/// in ascending group order, cells of a group in a fixed depth-first order, so the result
/// is a function of the input alone. Work is `O(M log(M / max_core_rows))` plus the halo
/// rows' share.
pub fn partition(
    states: &Matrix,
    groups: Option<&[u32]>,
    config: PartitionConfig,
) -> Result<Vec<Part>, ClusterError> {
    if config.max_core_rows == 0 {
        return Err(ClusterError::InvalidPartSize);
    }
    if !(config.halo.is_finite() && config.halo >= 0.0) {
        return Err(ClusterError::InvalidRadius {
            name: "halo",
            value: config.halo,
        });
    }
    if let Some((row, column)) = states.first_non_finite() {
        return Err(ClusterError::NonFiniteState {
            row,
            column,
            value: states.get(row, column),
        });
    }
    if let Some(g) = groups
        && g.len() != states.rows()
    {
        return Err(ClusterError::GroupCount {
            rows: states.rows(),
            groups: g.len(),
        });
    }
    let mut by_group: Vec<(u32, usize)> = (0..states.rows())
        .map(|i| (groups.map_or(0, |g| g[i]), i))
        .collect();
    by_group.sort_unstable();
    let mut parts = Vec::new();
    for rows in by_group.chunk_by(|a, b| a.0 == b.0) {
        let group = rows[0].0;
        let members: Vec<usize> = rows.iter().map(|&(_, i)| i).collect();
        let cutter = Cutter {
            states,
            config,
            group,
        };
        cutter.cut(members, Vec::new(), &mut parts);
    }
    Ok(parts)
}

/// A closed axis-aligned box.
struct Cell {
    low: Vec<f64>,
    high: Vec<f64>,
}

impl Cell {
    fn bounding(states: &Matrix, rows: &[usize]) -> Self {
        let d = states.cols();
        let mut cell = Cell {
            low: vec![f64::INFINITY; d],
            high: vec![f64::NEG_INFINITY; d],
        };
        for &r in rows {
            for (k, &v) in states.row(r).iter().enumerate() {
                cell.low[k] = cell.low[k].min(v);
                cell.high[k] = cell.high[k].max(v);
            }
        }
        cell
    }

    /// Squared distance from `x` to the box (0 inside).
    fn distance2(&self, x: &[f64]) -> f64 {
        x.iter()
            .zip(self.low.iter().zip(&self.high))
            .map(|(&v, (&lo, &hi))| {
                let d = axis_gap(v, lo, hi);
                d * d
            })
            .sum()
    }
}

struct Cutter<'a> {
    states: &'a Matrix,
    config: PartitionConfig,
    group: u32,
}

impl Cutter<'_> {
    /// Cuts the cell owning `core`, whose halo candidates are `near` (rows of the group
    /// outside `core` within `halo` of the parent cell, a superset of this cell's halo: a
    /// cell's box is the bounding box of its own rows, inside its parent's).
    fn cut(&self, mut core: Vec<usize>, near: Vec<usize>, parts: &mut Vec<Part>) {
        let cell = Cell::bounding(self.states, &core);
        // The halo is compared with a margin of one part in 1e9 of the squared radius, so
        // rounding in the box distance never drops a row exactly at `halo`.
        let reach2 = self.config.halo * self.config.halo * (1.0 + 1e-9);
        let near: Vec<usize> = near
            .into_iter()
            .filter(|&r| cell.distance2(self.states.row(r)) <= reach2)
            .collect();
        if core.len() <= self.config.max_core_rows {
            core.sort_unstable();
            let mut halo = near;
            halo.sort_unstable();
            parts.push(Part {
                group: self.group,
                core,
                halo,
            });
            return;
        }
        // The widest side; ties: the lowest column.
        let axis = (0..cell.low.len())
            .max_by(|&a, &b| {
                let (wa, wb) = (cell.high[a] - cell.low[a], cell.high[b] - cell.low[b]);
                wa.total_cmp(&wb).then(b.cmp(&a))
            })
            .unwrap_or(0);
        core.sort_by(|&a, &b| {
            self.states
                .get(a, axis)
                .total_cmp(&self.states.get(b, axis))
                .then(a.cmp(&b))
        });
        // Cut by position, so duplicates never stop the recursion.
        let upper = core.split_off(core.len() / 2);
        // Each side's halo candidates: the parent's, plus the other side's rows.
        let lower_near: Vec<usize> = near.iter().chain(&upper).copied().collect();
        let upper_near: Vec<usize> = near.iter().chain(&core).copied().collect();
        self.cut(core, lower_near, parts);
        self.cut(upper, upper_near, parts);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: usize) -> Matrix {
        Matrix::new(n, 1, (0..n).map(|i| i as f64).collect()).unwrap()
    }

    #[test]
    fn a_small_group_is_one_part_without_halo() {
        let parts = partition(
            &line(5),
            None,
            PartitionConfig {
                max_core_rows: 5,
                halo: 10.0,
            },
        )
        .unwrap();
        assert_eq!(
            parts,
            vec![Part {
                group: 0,
                core: vec![0, 1, 2, 3, 4],
                halo: vec![]
            }]
        );
    }

    #[test]
    fn cells_of_a_line_read_their_neighbours_within_the_halo() {
        let parts = partition(
            &line(8),
            None,
            PartitionConfig {
                max_core_rows: 4,
                halo: 1.0,
            },
        )
        .unwrap();
        assert_eq!(parts.len(), 2);
        assert_eq!(
            (parts[0].core.clone(), parts[0].halo.clone()),
            (vec![0, 1, 2, 3], vec![4])
        );
        assert_eq!(
            (parts[1].core.clone(), parts[1].halo.clone()),
            (vec![4, 5, 6, 7], vec![3])
        );
    }

    #[test]
    fn groups_never_share_a_part_and_duplicates_still_split() {
        let states = Matrix::new(6, 1, vec![0.0; 6]).unwrap();
        let parts = partition(
            &states,
            Some(&[1, 0, 1, 0, 1, 1]),
            PartitionConfig {
                max_core_rows: 2,
                halo: 0.0,
            },
        )
        .unwrap();
        assert_eq!(parts[0].group, 0);
        assert_eq!(parts[0].core, vec![1, 3]);
        assert!(parts[1..].iter().all(|p| p.group == 1 && p.core.len() <= 2));
        // Identical points are all within a halo of 0 of each other.
        assert_eq!(parts[1].rows(), vec![0, 2, 4, 5]);
    }

    #[test]
    fn bad_settings_and_input_are_errors() {
        let cfg = PartitionConfig {
            max_core_rows: 0,
            halo: 1.0,
        };
        assert_eq!(
            partition(&line(3), None, cfg),
            Err(ClusterError::InvalidPartSize)
        );
        let cfg = PartitionConfig {
            max_core_rows: 2,
            halo: f64::NAN,
        };
        assert!(matches!(
            partition(&line(3), None, cfg),
            Err(ClusterError::InvalidRadius { name: "halo", .. })
        ));
        let cfg = PartitionConfig {
            max_core_rows: 2,
            halo: 1.0,
        };
        assert_eq!(
            partition(&line(3), Some(&[0, 1]), cfg),
            Err(ClusterError::GroupCount { rows: 3, groups: 2 })
        );
    }
}
