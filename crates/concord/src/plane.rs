//! [`conflict_plane`]: a plane to draw wide states on that shows their conflicts.
//!
//! Plots of states with more than two columns need two directions. The first two columns
//! need not see a conflict at all (it may lie in the fifth and sixth), and the directions in
//! which the states merely spread or move (a context that differs per episode, joints that
//! go to each scene's own goal) need not either. What shows a conflict is how two rows that
//! conflict *move apart*: the plane is built from every row's motion (the change of its
//! min-max normalised state over its trajectory's next ten steps: sensor noise in a column
//! does not grow with the steps, a demonstrator's motion does) less the motion of the row it
//! conflicts with most (the pair sits at about the same state, so what both share cancels),
//! each row weighted by the square of its largest conflict (the strongest conflicts decide).
//! **Across** is the leading axis of those differences (where two options part); **along**
//! is the conflicting rows' mean motion without its part across (the way both go). Without
//! a conflicting row that moves (one-row trajectories, or no conflict at all) it is the
//! states' two leading principal axes under the same weights (all rows alike when nothing
//! conflicts).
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
        let unit = self.normaliser.apply(data.states())?;
        let project =
            |w: &[f64]| -> Vec<f64> { (0..unit.rows()).map(|r| dot(unit.row(r), w)).collect() };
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
    let n = data.len();
    let foreign = |d: &concord_conflict::DimensionConflict| {
        d.point_max.len() != n
            || d.point_partner.len() != n
            || d.point_partner.iter().flatten().any(|&p| p >= n)
    };
    if conflicts.dimensions.iter().any(foreign) {
        return Err(Error::Unsupported(format!(
            "the conflict report is of another dataset than the {n} rows given"
        )));
    }
    let normaliser = Normaliser::fit(data.states())?;
    let unit = normaliser.apply(data.states())?;
    // Per row, its largest conflict (squared: the strongest conflicts decide) and the row
    // it has it with (none without a conflict: a partner at conflict 0 is merely the
    // lowest row).
    let (weight, partner): (Vec<f64>, Vec<Option<usize>>) = (0..n)
        .map(|r| {
            let strongest = conflicts
                .dimensions
                .iter()
                .max_by(|a, b| a.point_max[r].total_cmp(&b.point_max[r]));
            match strongest {
                Some(d) if d.point_max[r] > 0.0 => (d.point_max[r].powi(2), d.point_partner[r]),
                _ => (0.0, None),
            }
        })
        .unzip();
    let [across, along] = conflict_axes(data, &unit, &weight, &partner)?;
    Ok(ConflictPlane {
        across,
        along,
        normaliser,
    })
}

/// Steps over which a row's motion is taken: sensor noise in a state column changes it by
/// about the same whatever the steps, a demonstrator's motion by ten times one step's, so
/// noisy columns (an object's jittering pose) do not outweigh where the options go.
const MOTION_STEPS: usize = 10;

/// Across and along (see [`ConflictPlane`]) over the normalised states `unit`, each a unit
/// vector whose largest component is positive (so the axes do not flip between runs).
/// `partner`: per row, the row it conflicts with most.
fn conflict_axes(
    data: &Dataset,
    unit: &Matrix,
    weight: &[f64],
    partner: &[Option<usize>],
) -> Result<[Vec<f64>; 2], Error> {
    // Each row's motion ends `MOTION_STEPS` steps on in its trajectory (or at its last row);
    // a trajectory's last row has none.
    let mut later: Vec<Option<usize>> = vec![None; data.len()];
    for (_, mut rows) in data.trajectory_rows() {
        rows.sort_by_key(|&r| (data.step()[r], r));
        for (i, &r) in rows.iter().enumerate().take(rows.len().saturating_sub(1)) {
            later[r] = Some(rows[(i + MOTION_STEPS).min(rows.len() - 1)]);
        }
    }
    let motion = |r: usize| -> Option<Vec<f64>> {
        let end = later[r]?;
        Some(
            unit.row(end)
                .iter()
                .zip(unit.row(r))
                .map(|(b, a)| b - a)
                .collect(),
        )
    };
    // How each conflicting row's motion differs from its partner's: the two sit at about
    // the same state, so what they share (the region's flow, a layout's other joints)
    // cancels and what is left is where the two options part.
    let parting: Vec<(usize, Vec<f64>)> = (0..data.len())
        .filter_map(|r| {
            let (mine, theirs) = (motion(r)?, motion(partner[r]?)?);
            Some((r, mine.iter().zip(&theirs).map(|(a, b)| a - b).collect()))
        })
        .collect();
    if parting.is_empty() {
        let points: Vec<(usize, &[f64])> = (0..data.len()).map(|r| (r, unit.row(r))).collect();
        let mean = weighted_mean(&points, weight);
        return leading_axes(&points, weight, Some(&mean));
    }
    let [across, second] = leading_axes(&parting, weight, None)?;
    // Along: the conflicting rows' mean motion without its part across (the second parting
    // axis when that mean is (nearly) across, or nothing moves on the whole).
    let moving: Vec<(usize, Vec<f64>)> = (0..data.len())
        .filter(|&r| weight[r] > 0.0)
        .filter_map(|r| Some((r, motion(r)?)))
        .collect();
    let mean = weighted_mean(&moving, weight);
    let scale = dot(&mean, &mean).sqrt();
    let mut along = mean;
    // Twice: one pass leaves rounding of the order of the removed part.
    for _ in 0..2 {
        let d = dot(&along, &across);
        along.iter_mut().zip(&across).for_each(|(m, a)| *m -= d * a);
    }
    let length = dot(&along, &along).sqrt();
    let along = if length > 1e-6 * scale && length > 0.0 {
        signed(along.iter().map(|v| v / length).collect())
    } else {
        second
    };
    Ok([across, along])
}

/// The weights of `points` (row, vector) by their rows' `weight`, summing to 1 (all alike
/// when every weight is 0).
fn normalised_weights<P>(points: &[(usize, P)], weight: &[f64]) -> Vec<f64> {
    let total: f64 = points.iter().map(|(r, _)| weight[*r]).sum();
    points
        .iter()
        .map(|(r, _)| {
            if total > 0.0 {
                weight[*r] / total
            } else {
                1.0 / points.len() as f64
            }
        })
        .collect()
}

/// The weighted mean of `points` ([`normalised_weights`]); `points` is not empty.
fn weighted_mean<P: AsRef<[f64]>>(points: &[(usize, P)], weight: &[f64]) -> Vec<f64> {
    let mut mean = vec![0.0; points[0].1.as_ref().len()];
    for ((_, p), w) in points.iter().zip(normalised_weights(points, weight)) {
        mean.iter_mut()
            .zip(p.as_ref())
            .for_each(|(m, v)| *m += w * v);
    }
    mean
}

/// The two leading eigenvectors of the weighted second moment of `points` (not empty, at
/// least two columns) about `centre` (about 0 when `None`), signed as [`signed`] says.
fn leading_axes<P: AsRef<[f64]>>(
    points: &[(usize, P)],
    weight: &[f64],
    centre: Option<&[f64]>,
) -> Result<[Vec<f64>; 2], Error> {
    let d = points[0].1.as_ref().len();
    let mut moment = faer::Mat::<f64>::zeros(d, d);
    let mut x = vec![0.0; d];
    for ((_, p), w) in points.iter().zip(normalised_weights(points, weight)) {
        for (i, (v, p)) in x.iter_mut().zip(p.as_ref()).enumerate() {
            *v = p - centre.map_or(0.0, |c| c[i]);
        }
        for i in 0..d {
            for j in 0..=i {
                moment[(i, j)] += w * x[i] * x[j];
            }
        }
    }
    // faer reads the lower triangle (`self_adjoint`): the upper one stays 0. Sequential
    // (`Par::Seq`): its parallel reduction for wide matrices would make the axes depend on
    // the number of threads.
    let mut values = faer::diag::Diag::<f64>::zeros(d);
    let mut vectors = faer::Mat::<f64>::zeros(d, d);
    let par = faer::Par::Seq;
    let compute = faer::linalg::evd::ComputeEigenvectors::Yes;
    let mut buffer = faer::dyn_stack::MemBuffer::new(
        faer::linalg::evd::self_adjoint_evd_scratch::<f64>(d, compute, par, Default::default()),
    );
    faer::linalg::evd::self_adjoint_evd(
        moment.as_ref(),
        values.as_mut(),
        Some(vectors.as_mut()),
        par,
        faer::dyn_stack::MemStack::new(&mut buffer),
        Default::default(),
    )
    .map_err(|e| Error::Unsupported(format!("the conflict plane's eigenvectors: {e:?}")))?;
    // Eigenvalues come in nondecreasing order: the leading axes are the last columns.
    let axis = |c: usize| signed((0..d).map(|i| vectors[(i, c)]).collect());
    Ok([axis(d - 1), axis(d - 2)])
}

/// `v`, or `-v` when its largest component (by magnitude; the first of equals) is negative.
fn signed(mut v: Vec<f64>) -> Vec<f64> {
    let largest = v.iter().copied().fold(
        0.0,
        |best: f64, x| if x.abs() > best.abs() { x } else { best },
    );
    if largest < 0.0 {
        v.iter_mut().for_each(|x| *x = -*x);
    }
    v
}

/// `sum_i a_i b_i`.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The default pairwise conflicts of `data`.
    fn conflicts_of(data: &Dataset) -> ConflictReport {
        let config = concord_conflict::ConflictConfig::default();
        concord_conflict::conflict_report(data, &config, &crate::Silent).unwrap()
    }

    /// Demonstrations up a corridor that pass an obstacle on the left or the right, in five
    /// state columns: a clock and a joint that both branches move alike, each towards its
    /// scene's own goal (so the first two columns draw the two branches on top of each
    /// other, and the joint's motions differ most between scenes), then the lateral and
    /// forward positions, then a context that differs per trajectory and jitters every
    /// frame (sensor noise). Trajectory `t` goes left when `t` is even; scene `t / 2 % 2`.
    fn hidden_fork() -> Dataset {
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
                let goal = if (t / 2).is_multiple_of(2) { 0.1 } else { 0.9 };
                let joint = goal * (1.0 - (-f64::from(k) / 10.0).exp());
                let jitter = f64::from((t * 131 + k * 7919) % 97) / 97.0;
                let context = 0.01 * f64::from(t) + 0.05 * jitter;
                states.extend_from_slice(&[clock, joint, x, y, context]);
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
        let conflicts = conflicts_of(&data);
        let plane = conflict_plane(&data, &conflicts).unwrap();
        let (across, up) = (&plane.across, &plane.along);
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
        // Across is the lateral column, not the joint whose motions differ most between
        // scenes nor the jittering context; along, the forward motion with the clock.
        assert!(across[2] > 0.9, "{across:?}");
        assert!(across[1].abs() < 0.2 && across[4].abs() < 0.2, "{across:?}");
        assert!(up[3] > 0.5 && up[0] > 0.1, "{up:?}");
    }

    #[test]
    fn without_conflicts_it_is_the_states_leading_axis_and_another_datasets_report_is_refused() {
        let data = hidden_fork();
        // Everyone does the same: no row conflicts, every row's partner is arbitrary.
        let same = Dataset::builder(
            data.states().clone(),
            Matrix::new(data.len(), 2, vec![0.5; 2 * data.len()]).unwrap(),
        )
        .trajectory(data.trajectory().to_vec())
        .build()
        .unwrap();
        let none = conflicts_of(&same);
        assert!(none.dimensions.iter().all(|d| d.max() == 0.0));
        let plane = conflict_plane(&same, &none).unwrap();
        // Then across is the normalised states' leading principal axis: an eigenvector of
        // their covariance whose variance is at least any one column's.
        let unit = Normaliser::fit(same.states())
            .and_then(|n| n.apply(same.states()))
            .unwrap();
        let (rows, d) = (unit.rows(), unit.cols());
        let mean: Vec<f64> = (0..d)
            .map(|j| unit.column(j).sum::<f64>() / rows as f64)
            .collect();
        let cov = |i: usize, j: usize| {
            (0..rows)
                .map(|r| (unit.get(r, i) - mean[i]) * (unit.get(r, j) - mean[j]))
                .sum::<f64>()
                / rows as f64
        };
        let v = &plane.across;
        let cv: Vec<f64> = (0..d)
            .map(|i| (0..d).map(|j| cov(i, j) * v[j]).sum())
            .collect();
        let variance: f64 = cv.iter().zip(v).map(|(a, b)| a * b).sum();
        for i in 0..d {
            assert!((cv[i] - variance * v[i]).abs() < 1e-9, "{cv:?} {v:?}");
            assert!(variance >= cov(i, i) - 1e-12, "column {i}");
        }

        let conflicts = conflicts_of(&data);
        let half = data
            .select_rows(&(0..data.len() / 2).collect::<Vec<_>>())
            .unwrap();
        let err = conflict_plane(&half, &conflicts).unwrap_err();
        assert!(err.to_string().contains("another dataset"), "{err}");
    }

    proptest! {
        /// Whatever the data: two unit, orthogonal axes, one weight per state column, and
        /// one finite coordinate per row; with trajectories of several rows each or of one
        /// (no motion: the states' own axes).
        #[test]
        fn the_axes_are_unit_and_orthogonal(
            values in proptest::collection::vec(-5.0f64..5.0, 4 * 3 * 6),
            cols in 2usize..5,
            trajectories in prop_oneof![1u32..4, Just(u32::MAX)],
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
            // `u32::MAX`: every row its own trajectory.
            .trajectory((0..rows as u32).map(|r| r % trajectories).collect())
            .build()
            .unwrap();
            let conflicts = conflicts_of(&data);
            let plane = conflict_plane(&data, &conflicts).unwrap();
                prop_assert_eq!(plane.across.len(), cols);
            prop_assert!((dot(&plane.across, &plane.across) - 1.0).abs() < 1e-9);
            prop_assert!((dot(&plane.along, &plane.along) - 1.0).abs() < 1e-9);
            prop_assert!(dot(&plane.across, &plane.along).abs() < 1e-9);
            let (x, y) = plane.project(&data).unwrap();
            prop_assert_eq!((x.len(), y.len()), (rows, rows));
            prop_assert!(x.iter().chain(&y).all(|v| v.is_finite()));
        }
    }
}
