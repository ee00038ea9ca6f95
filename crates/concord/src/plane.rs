//! [`conflict_plane`]: a plane to draw wide states on that shows their conflicts.
//!
//! Plots of states with more than two columns need two directions. The first two columns
//! need not see a conflict at all (it may lie in the fifth and sixth), and the directions in
//! which the states merely spread (a context that differs per episode, an object's
//! position) need not either. What shows a conflict is how the conflicting rows *move*:
//! two options part where their motions differ. So the plane is built from every row's
//! motion (the change of its min-max normalised state to its trajectory's next step),
//! weighted by the square of the row's largest conflict (the strongest conflicts decide):
//! **across** is the leading principal axis of those motions (where they differ most),
//! **along** their mean motion without its part across (the way both options go). Without
//! any next step (one-row trajectories) it is the states' two leading principal axes under
//! the same weights.
//!
//! ```
//! use concord::{ConflictReport, Dataset, Matrix, conflict_plane};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // Two trajectories up a corridor, one stepping left and one right, with a third column
//! // that only counts the steps.
//! let (mut states, mut actions) = (Vec::new(), Vec::new());
//! for side in [-1.0, 1.0] {
//!     for k in 0..10 {
//!         let t = f64::from(k);
//!         states.extend_from_slice(&[t, 0.5 + side * 0.02 * t, 0.1 * t]);
//!         actions.extend_from_slice(&[side, 1.0]);
//!     }
//! }
//! let data = Dataset::builder(Matrix::new(20, 3, states)?, Matrix::new(20, 2, actions)?)
//!     .trajectory([0; 10].into_iter().chain([1; 10]).collect())
//!     .build()?;
//! let conflicts = concord_conflict::conflict_report(
//!     &data,
//!     &concord_conflict::ConflictConfig::default(),
//!     &concord::Silent,
//! )?;
//! let plane = conflict_plane(&data, &conflicts)?;
//! assert!(plane.across[1] > 0.99, "across is the lateral column");
//! let (across, _along) = plane.project(&data)?;
//! assert!(across[9] < across[19], "the two sides part across");
//! # Ok(()) }
//! ```

use concord_data::{Dataset, Matrix, Normaliser};

use crate::{ConflictReport, Error};

/// Two directions in a dataset's state space: [`conflict_plane`].
#[derive(Clone, Debug)]
pub struct ConflictPlane {
    /// Across: a weight per state column over the states min-max normalised to `[0, 1]` (a
    /// constant column counts 0), a unit vector.
    pub across: Vec<f64>,
    /// Along, the same way; orthogonal to `across`.
    pub along: Vec<f64>,
    normaliser: Normaliser,
}

impl ConflictPlane {
    /// Every row's coordinates `(across, along)`: `sum_j w_j * (s_j - min_j) / (max_j -
    /// min_j)` with the minima and maxima of the data the plane was fitted on. `data` must
    /// have as many state columns.
    pub fn project(&self, data: &Dataset) -> Result<(Vec<f64>, Vec<f64>), Error> {
        if data.state_dim() != self.across.len() {
            return Err(Error::Unsupported(format!(
                "the conflict plane has {} state columns, the data {}",
                self.across.len(),
                data.state_dim()
            )));
        }
        let project = |w: &[f64]| -> Vec<f64> {
            (0..data.len())
                .map(|r| {
                    normalised(data.states(), &self.normaliser, r)
                        .zip(w)
                        .map(|(v, w)| v * w)
                        .sum()
                })
                .collect()
        };
        Ok((project(&self.across), project(&self.along)))
    }
}

/// The plane of the module docs for `data` and its pairwise `conflicts` (one row's largest
/// conflict over the action dimensions weighs it). Needs at least two state columns.
pub fn conflict_plane(data: &Dataset, conflicts: &ConflictReport) -> Result<ConflictPlane, Error> {
    if data.state_dim() < 2 {
        return Err(Error::Unsupported(
            "a plane of states needs at least two state columns".into(),
        ));
    }
    if conflicts
        .dimensions
        .iter()
        .any(|d| d.point_max.len() != data.len())
    {
        return Err(Error::Unsupported(format!(
            "the conflict report is of another dataset than the {} rows given",
            data.len()
        )));
    }
    let normaliser = Normaliser::fit(data.states())?;
    let weight: Vec<f64> = (0..data.len())
        .map(|r| {
            let c = conflicts
                .dimensions
                .iter()
                .map(|d| d.point_max[r])
                .fold(0.0, f64::max);
            c * c
        })
        .collect();
    let [across, along] = conflict_axes(data, &normaliser, &weight)?;
    Ok(ConflictPlane {
        across,
        along,
        normaliser,
    })
}

/// Row `r` of `states`, min-max normalised.
fn normalised<'a>(
    states: &'a Matrix,
    normaliser: &'a Normaliser,
    r: usize,
) -> impl Iterator<Item = f64> + 'a {
    states
        .row(r)
        .iter()
        .enumerate()
        .map(|(j, &v)| normaliser.forward(j, v))
}

/// Across and along (see [`ConflictPlane`]), each a unit vector whose largest component is
/// positive (so the axes do not flip between runs).
fn conflict_axes(
    data: &Dataset,
    normaliser: &Normaliser,
    weight: &[f64],
) -> Result<[Vec<f64>; 2], Error> {
    let states = data.states();
    let d = states.cols();
    let row = |r: usize| -> Vec<f64> { normalised(states, normaliser, r).collect() };
    // Each row's motion: the change to its trajectory's next step.
    let mut motions: Vec<(usize, Vec<f64>)> = Vec::new();
    for (_, mut rows) in data.trajectory_rows() {
        rows.sort_by_key(|&r| (data.step()[r], r));
        for w in rows.windows(2) {
            let (now, next) = (row(w[0]), row(w[1]));
            motions.push((w[0], next.iter().zip(&now).map(|(b, a)| b - a).collect()));
        }
    }
    if motions.is_empty() {
        let points: Vec<(usize, Vec<f64>)> = (0..data.len()).map(|r| (r, row(r))).collect();
        let (axes, _) = leading_axes(&points, weight, d)?;
        return Ok(axes);
    }
    let ([across, second], mean) = leading_axes(&motions, weight, d)?;
    // Along: the mean motion without its part across (the second axis of the motions when
    // the mean motion is across, or nothing moves on the whole).
    let dot: f64 = mean.iter().zip(&across).map(|(m, a)| m * a).sum();
    let along: Vec<f64> = mean.iter().zip(&across).map(|(m, a)| m - dot * a).collect();
    let length = along.iter().map(|v| v * v).sum::<f64>().sqrt();
    let along = if length > 1e-12 * mean.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300) {
        signed(along.iter().map(|v| v / length).collect())
    } else {
        second
    };
    Ok([across, along])
}

/// The two leading principal axes of `points` (row, vector) weighted by their rows'
/// `weight` (all alike when every weight is 0), signed as [`signed`] says, and the points'
/// weighted mean.
fn leading_axes(
    points: &[(usize, Vec<f64>)],
    weight: &[f64],
    d: usize,
) -> Result<([Vec<f64>; 2], Vec<f64>), Error> {
    let total: f64 = points.iter().map(|(r, _)| weight[*r]).sum();
    let weight_of = |r: usize| {
        if total > 0.0 {
            weight[r] / total
        } else {
            1.0 / points.len() as f64
        }
    };
    let mut mean = vec![0.0; d];
    for (r, p) in points {
        mean.iter_mut()
            .zip(p)
            .for_each(|(m, v)| *m += weight_of(*r) * v);
    }
    let mut covariance = faer::Mat::<f64>::zeros(d, d);
    for (r, p) in points {
        let w = weight_of(*r);
        for i in 0..d {
            for j in 0..=i {
                covariance[(i, j)] += w * (p[i] - mean[i]) * (p[j] - mean[j]);
            }
        }
    }
    let eigen = covariance
        .self_adjoint_eigen(faer::Side::Lower)
        .map_err(|e| Error::Unsupported(format!("the conflict plane's eigenvectors: {e:?}")))?;
    // Eigenvalues come in nondecreasing order: the leading axes are the last columns.
    let axis = |c: usize| signed((0..d).map(|i| eigen.U()[(i, c)]).collect());
    Ok(([axis(d - 1), axis(d - 2)], mean))
}

/// `v`, or `-v` when its largest component (by magnitude) is negative.
fn signed(mut v: Vec<f64>) -> Vec<f64> {
    let largest = v
        .iter()
        .copied()
        .max_by(|a, b| a.abs().total_cmp(&b.abs()))
        .unwrap_or(0.0);
    if largest < 0.0 {
        v.iter_mut().for_each(|x| *x = -*x);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Demonstrations up a corridor that pass an obstacle on the left or the right, in five
    /// state columns: a clock and a joint that both branches move alike first (so the
    /// first two columns draw the two branches on top of each other), then the lateral and
    /// forward positions, then a context that differs per trajectory. Trajectory `t` goes
    /// left when `t` is even.
    pub(crate) fn hidden_fork() -> Dataset {
        let (mut states, mut actions, mut trajectory) = (Vec::new(), Vec::new(), Vec::new());
        for t in 0..20u32 {
            let side = if t.is_multiple_of(2) { -1.0 } else { 1.0 };
            let (mut x, mut y) = (0.5 + 0.002 * f64::from(t % 5), 0.0);
            for k in 0..50 {
                let lateral = if (0.3..0.6).contains(&y) {
                    side * 0.6
                } else {
                    0.0
                };
                let clock = f64::from(k) / 50.0;
                states.extend_from_slice(&[clock, 0.4 * clock, x, y, 0.01 * f64::from(t)]);
                actions.extend_from_slice(&[lateral, 0.8]);
                trajectory.push(t);
                x += 0.02 * lateral;
                y += 0.02 * 0.8;
            }
        }
        let n = trajectory.len();
        Dataset::builder(
            Matrix::new(n, 5, states).unwrap(),
            Matrix::new(n, 2, actions).unwrap(),
        )
        .trajectory(trajectory)
        .state_names(
            ["clock", "joint", "x", "y", "context"]
                .map(String::from)
                .to_vec(),
        )
        .action_names(vec!["a_x".into(), "a_y".into()])
        .build()
        .unwrap()
    }

    #[test]
    fn wide_states_are_drawn_on_the_plane_where_the_conflicting_rows_part() {
        let data = hidden_fork();
        let conflicts = concord_conflict::conflict_report(
            &data,
            &concord_conflict::ConflictConfig::default(),
            &concord_data::progress::Silent,
        )
        .unwrap();
        let plane = conflict_plane(&data, &conflicts).unwrap();
        let (across, up) = (&plane.across, &plane.along);
        for axis in [across, up] {
            let length: f64 = axis.iter().map(|w| w * w).sum();
            assert!((length - 1.0).abs() < 1e-9, "{axis:?}");
        }
        // Where the branches are apart (y in [0.45, 0.6]), the plane keeps them apart: along
        // the line between the two sides' mean positions, every left row lies before every
        // right row. The first two columns, a clock and a joint that both branches move
        // alike, draw them on top of each other.
        let (px, py) = plane.project(&data).unwrap();
        let side_points = |left: bool| -> Vec<(f64, f64)> {
            (0..data.len())
                .filter(|&r| {
                    data.trajectory()[r].is_multiple_of(2) == left
                        && (0.45..0.6).contains(&data.states().get(r, 3))
                })
                .map(|r| (px[r], py[r]))
                .collect()
        };
        let (left, right) = (side_points(true), side_points(false));
        let mean = |p: &[(f64, f64)]| {
            let n = p.len() as f64;
            (
                p.iter().map(|q| q.0).sum::<f64>() / n,
                p.iter().map(|q| q.1).sum::<f64>() / n,
            )
        };
        let (ml, mr) = (mean(&left), mean(&right));
        let along = |q: &(f64, f64)| (q.0 - ml.0) * (mr.0 - ml.0) + (q.1 - ml.1) * (mr.1 - ml.1);
        let last_left = left.iter().map(along).fold(f64::NEG_INFINITY, f64::max);
        let first_right = right.iter().map(along).fold(f64::INFINITY, f64::min);
        assert!(
            last_left < first_right,
            "{last_left} {first_right} ({} and {} rows)",
            left.len(),
            right.len()
        );
        // Across is the lateral column; along, the forward motion (with the clock and the
        // joint that move with it); the context, which never moves, is on neither.
        assert!(across[2] > 0.9, "{across:?}");
        assert!(up[3] > 0.5 && up[0] > 0.1, "{up:?}");
        assert!(
            across[4].abs() < 1e-9 && up[4].abs() < 1e-9,
            "{across:?} {up:?}"
        );
    }

    proptest! {
        /// Whatever the data: two unit, orthogonal axes, one weight per state column, and
        /// one coordinate per row.
        #[test]
        fn the_axes_are_unit_and_orthogonal(
            values in proptest::collection::vec(-5.0f64..5.0, 4 * 3 * 6),
            cols in 2usize..5,
        ) {
            let rows = values.len() / (cols + 1);
            let (states, actions): (Vec<f64>, Vec<f64>) = (
                values[..rows * cols].to_vec(),
                values[rows * cols..rows * (cols + 1)].to_vec(),
            );
            let data = Dataset::builder(
                Matrix::new(rows, cols, states).unwrap(),
                Matrix::new(rows, 1, actions).unwrap(),
            )
            .trajectory((0..rows as u32).map(|r| r % 3).collect())
            .build()
            .unwrap();
            let conflicts = concord_conflict::conflict_report(
                &data,
                &concord_conflict::ConflictConfig::default(),
                &crate::Silent,
            )
            .unwrap();
            let plane = conflict_plane(&data, &conflicts).unwrap();
            let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
            prop_assert_eq!(plane.across.len(), cols);
            prop_assert!((dot(&plane.across, &plane.across) - 1.0).abs() < 1e-9);
            prop_assert!((dot(&plane.along, &plane.along) - 1.0).abs() < 1e-9);
            prop_assert!(dot(&plane.across, &plane.along).abs() < 1e-9);
            let (x, y) = plane.project(&data).unwrap();
            prop_assert_eq!((x.len(), y.len()), (rows, rows));
        }
    }
}
