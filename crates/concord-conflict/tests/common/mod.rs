//! Shared helpers of the integration tests: random datasets and report comparisons.

#![allow(dead_code)] // each test binary uses a different subset

pub mod naive;

use concord_conflict::{ConflictReport, DimensionConflict};
use concord_data::{Dataset, Matrix};
use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};

/// What a random dataset should contain beside uniform noise.
#[derive(Clone, Copy, Debug, Default)]
pub struct Shape {
    /// Copy some rows over others, so that exact ties and zero distances occur.
    pub duplicates: bool,
    /// Make state column 0 and action column 0 constant.
    pub constant_columns: bool,
    /// Actions from {-1, 0, 1} only.
    pub discrete_actions: bool,
}

/// `m` rows, `n` state and `k` action columns, from `seed`. States are clustered around a
/// few centres so that many pairs are close; columns have different scales and offsets.
pub fn random_dataset(seed: u64, m: usize, n: usize, k: usize, shape: Shape) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let centres: Vec<Vec<f64>> = (0..4)
        .map(|_| (0..n).map(|_| rng.random_range(0.0..1.0)).collect())
        .collect();
    let mut states = Vec::with_capacity(m * n);
    let mut actions = Vec::with_capacity(m * k);
    for _ in 0..m {
        let centre = &centres[rng.random_range(0..centres.len())];
        for (c, &centre) in centre.iter().enumerate() {
            let v: f64 = centre + rng.random_range(-0.1..0.1);
            states.push(v * (1.0 + c as f64) - 3.0 * c as f64);
        }
        for _ in 0..k {
            actions.push(if shape.discrete_actions {
                f64::from(rng.random_range(-1i32..=1))
            } else {
                rng.random_range(-2.0..2.0)
            });
        }
    }
    let mut states = Matrix::new(m, n, states).unwrap();
    let mut actions = Matrix::new(m, k, actions).unwrap();
    if shape.duplicates && m > 2 {
        for _ in 0..m / 3 {
            let (from, to) = (rng.random_range(0..m), rng.random_range(0..m));
            let (s, a) = (states.row(from).to_vec(), actions.row(from).to_vec());
            states.row_mut(to).copy_from_slice(&s);
            if rng.random_range(0..2) == 0 {
                actions.row_mut(to).copy_from_slice(&a);
            }
        }
    }
    if shape.constant_columns {
        for i in 0..m {
            states.set(i, 0, 4.0);
            actions.set(i, 0, -0.5);
        }
    }
    let trajectory = (0..m).map(|i| (i / 7) as u32).collect();
    Dataset::builder(states, actions)
        .trajectory(trajectory)
        .build()
        .unwrap()
}

/// `|a - b| <= rel * max(|a|, |b|)`, with a floor far below any normal conflict so that
/// subnormal weights (which have few significant bits) do not count.
pub fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()) + 1e-300
}

fn assert_all_close(what: &str, a: &[f64], b: &[f64], rel: f64) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(close(*x, *y, rel), "{what}[{i}]: {x:e} vs {y:e}");
    }
}

/// Every number of two dimensions agrees to `rel`; partners and top pairs are identical.
pub fn assert_dimension_matches(a: &DimensionConflict, b: &DimensionConflict, rel: f64) {
    assert_eq!(a.name, b.name);
    let name = &a.name;
    assert!(
        close(a.matrix_mean, b.matrix_mean, rel),
        "{name} matrix_mean: {:e} vs {:e}",
        a.matrix_mean,
        b.matrix_mean
    );
    assert_all_close(
        &format!("{name} point_max"),
        &a.point_max,
        &b.point_max,
        rel,
    );
    assert_all_close(
        &format!("{name} point_mean"),
        &a.point_mean,
        &b.point_mean,
        rel,
    );
    assert_eq!(a.point_partner, b.point_partner, "{name} partners");
    let pairs = |d: &DimensionConflict| d.top_pairs.iter().map(|p| (p.i, p.j)).collect::<Vec<_>>();
    assert_eq!(pairs(a), pairs(b), "{name} top pairs");
    let values = |d: &DimensionConflict| d.top_pairs.iter().map(|p| p.conflict).collect::<Vec<_>>();
    assert_all_close(
        &format!("{name} top conflicts"),
        &values(a),
        &values(b),
        rel,
    );
}

/// Two reports agree dimension by dimension (see [`assert_dimension_matches`]).
pub fn assert_reports_match(a: &ConflictReport, b: &ConflictReport, rel: f64) {
    assert_eq!((a.rows, a.sigma), (b.rows, b.sigma));
    assert_eq!(a.dimensions.len(), b.dimensions.len());
    for (x, y) in a.dimensions.iter().zip(&b.dimensions) {
        assert_dimension_matches(x, y, rel);
    }
    assert_eq!(a.joint.is_some(), b.joint.is_some());
    if let (Some(x), Some(y)) = (&a.joint, &b.joint) {
        assert_dimension_matches(x, y, rel);
    }
}
