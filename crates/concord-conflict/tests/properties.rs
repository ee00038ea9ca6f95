//! The SPEC §11 invariants of the measure, as property tests: symmetry, range, zero
//! diagonal, row-permutation and affine-rescaling invariance, thread-count invariance, and
//! pruned mode within its stated bound.

mod common;

use common::{Shape, close, random_dataset};
use concord_conflict::{
    ConflictConfig, ConflictReport, DimensionConflict, Mode, Tolerance, conflict_matrix,
    conflict_report,
};
use concord_data::progress::Silent;
use concord_data::{Dataset, Matrix};
use proptest::prelude::*;

/// A dataset of 1..=40 rows with 1..=3 state and 1..=3 action columns, with values drawn
/// from a few levels so that duplicate rows and near ties occur.
fn dataset() -> impl Strategy<Value = Dataset> {
    (1usize..=40, 1usize..=3, 1usize..=3).prop_flat_map(|(m, n, k)| {
        let value = prop_oneof![(0i32..5).prop_map(|v| f64::from(v) * 0.25), -3.0..3.0f64];
        (
            proptest::collection::vec(value.clone(), m * n),
            proptest::collection::vec(value, m * k),
        )
            .prop_map(move |(s, a)| {
                Dataset::builder(Matrix::new(m, n, s).unwrap(), Matrix::new(m, k, a).unwrap())
                    .trajectory((0..m as u32).map(|i| i / 5).collect())
                    .build()
                    .unwrap()
            })
    })
}

fn config() -> ConflictConfig {
    ConflictConfig {
        joint: true,
        top_k: 5,
        ..ConflictConfig::default()
    }
}

fn all_dimensions(r: &ConflictReport) -> impl Iterator<Item = &DimensionConflict> {
    r.dimensions.iter().chain(&r.joint)
}

fn report_in_pool(threads: usize, data: &Dataset, config: &ConflictConfig) -> ConflictReport {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| conflict_report(data, config, &Silent).unwrap())
}

/// `a` and `b` agree to `rel` relative, or to `abs` where the values are tiny (rescaling
/// rounds the normalised values, which `|y_i - y_j|` can amplify when it cancels).
fn near(a: f64, b: f64, rel: f64, abs: f64) -> bool {
    (a - b).abs() <= abs || close(a, b, rel)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn matrix_is_symmetric_in_range_with_zero_diagonal(data in dataset()) {
        let config = config();
        let matrices = conflict_matrix(&data, &config).unwrap();
        let report = conflict_report(&data, &config, &Silent).unwrap();
        for (matrix, dim) in matrices.iter().zip(all_dimensions(&report)) {
            let c = &matrix.values;
            for i in 0..data.len() {
                prop_assert_eq!(c.get(i, i), 0.0);
                for j in 0..data.len() {
                    prop_assert_eq!(c.get(i, j), c.get(j, i));
                    prop_assert!((0.0..=1.0).contains(&c.get(i, j)));
                }
                // The matrix and the streamed report use the same arithmetic.
                let row_max = c.row(i).iter().enumerate().filter(|&(j, _)| j != i)
                    .map(|(_, v)| *v).fold(0.0, f64::max);
                prop_assert_eq!(row_max, dim.point_max[i]);
                if let Some(j) = dim.point_partner[i] {
                    prop_assert_eq!(c.get(i, j), dim.point_max[i]);
                }
            }
            prop_assert!((0.0..=1.0).contains(&dim.matrix_mean));
            prop_assert!(dim.point_mean.iter().all(|v| (0.0..=1.0).contains(v)));
        }
    }

    #[test]
    fn row_permutation_permutes_the_outputs(
        data in dataset(),
        keys in proptest::collection::vec(any::<u32>(), 40),
    ) {
        let m = data.len();
        let mut order: Vec<usize> = (0..m).collect();
        order.sort_by_key(|&i| (keys[i], i));
        let permuted = data.select_rows(&order).unwrap();
        let config = config();
        let a = conflict_report(&data, &config, &Silent).unwrap();
        let b = conflict_report(&permuted, &config, &Silent).unwrap();
        for (x, y) in all_dimensions(&a).zip(all_dimensions(&b)) {
            prop_assert!(close(x.matrix_mean, y.matrix_mean, 1e-12));
            for (p, &row) in order.iter().enumerate() {
                // One pair's value does not depend on the order of the rows.
                prop_assert_eq!(x.point_max[row], y.point_max[p]);
                prop_assert!(close(x.point_mean[row], y.point_mean[p], 1e-12));
            }
            let values = |d: &DimensionConflict| d.top_pairs.iter().map(|p| p.conflict).collect::<Vec<_>>();
            prop_assert_eq!(values(x), values(y));
            for pair in &y.top_pairs {
                // Top pairs name their rows by where they came from.
                prop_assert_eq!(pair.original_i, order[pair.i]);
                prop_assert_eq!(pair.original_j, order[pair.j]);
            }
        }
    }

    #[test]
    fn positive_affine_rescaling_changes_nothing(
        data in dataset(),
        column in 0usize..6,
        scale in 0.1..1000.0f64,
        shift in -10.0..10.0f64,
    ) {
        let (mut states, mut actions) = (data.states().clone(), data.actions().clone());
        let target = if column % 2 == 0 { &mut states } else { &mut actions };
        let col = column / 2 % target.cols();
        for i in 0..target.rows() {
            target.set(i, col, target.get(i, col) * scale + shift);
        }
        let rescaled = Dataset::builder(states, actions).build().unwrap();
        let config = config();
        let a = conflict_report(&data, &config, &Silent).unwrap();
        let b = conflict_report(&rescaled, &config, &Silent).unwrap();
        for (x, y) in all_dimensions(&a).zip(all_dimensions(&b)) {
            prop_assert!(near(x.matrix_mean, y.matrix_mean, 1e-9, 1e-10));
            for i in 0..data.len() {
                prop_assert!(near(x.point_max[i], y.point_max[i], 1e-9, 1e-10),
                    "point_max[{}]: {} vs {}", i, x.point_max[i], y.point_max[i]);
                prop_assert!(near(x.point_mean[i], y.point_mean[i], 1e-9, 1e-10));
            }
        }
    }

    #[test]
    fn thread_count_does_not_change_a_bit(data in dataset(), pruned in any::<bool>()) {
        let mut config = config();
        if pruned {
            config.mode = Mode::Pruned { tolerance: Tolerance::new(1e-3).unwrap() };
        }
        prop_assert_eq!(report_in_pool(1, &data, &config), report_in_pool(2, &data, &config));
    }
}

/// Pruned outputs `v` satisfy `v <= exact <= v + bound` (up to the rounding of sums, which
/// add the same terms in another order).
fn assert_within_bound(exact: &DimensionConflict, pruned: &DimensionConflict) {
    let b = pruned.error_bound;
    let slack = 1e-12;
    for i in 0..exact.point_max.len() {
        let (e, p) = (exact.point_max[i], pruned.point_max[i]);
        assert!(
            p <= e && e <= p + b.point_max,
            "point_max[{i}]: {p} vs exact {e}, bound {}",
            b.point_max
        );
        let (e, p) = (exact.point_mean[i], pruned.point_mean[i]);
        assert!(
            p <= e + slack && e <= p + b.point_mean + slack,
            "point_mean[{i}]: {p} vs {e}"
        );
    }
    let (e, p) = (exact.matrix_mean, pruned.matrix_mean);
    assert!(
        p <= e + slack && e <= p + b.matrix_mean + slack,
        "matrix_mean: {p} vs {e}"
    );
    let above = |d: &DimensionConflict| {
        d.top_pairs
            .iter()
            .filter(|q| q.conflict >= b.exact_above)
            .map(|q| (q.i, q.j, q.conflict))
            .collect::<Vec<_>>()
    };
    assert_eq!(above(exact), above(pruned));
}

#[test]
fn pruned_mode_is_within_its_bound() {
    let mut pruned_anything = false;
    for (seed, (m, n, k)) in [(900, 2, 2), (1500, 3, 1), (700, 1, 3), (1200, 4, 2)]
        .into_iter()
        .enumerate()
    {
        let data = random_dataset(
            seed as u64 + 100,
            m,
            n,
            k,
            Shape {
                duplicates: seed % 2 == 0,
                ..Shape::default()
            },
        );
        for tolerance in [1e-2, 1e-6] {
            let exact_config = ConflictConfig {
                joint: k > 1,
                top_k: 10,
                ..ConflictConfig::default()
            };
            let pruned_config = ConflictConfig {
                mode: Mode::Pruned {
                    tolerance: Tolerance::new(tolerance).unwrap(),
                },
                ..exact_config.clone()
            };
            let exact = conflict_report(&data, &exact_config, &Silent).unwrap();
            let pruned = conflict_report(&data, &pruned_config, &Silent).unwrap();
            pruned_anything |= pruned.evaluated_pairs < exact.evaluated_pairs;
            for (e, p) in all_dimensions(&exact).zip(all_dimensions(&pruned)) {
                assert!(p.error_bound.point_max <= tolerance);
                assert_within_bound(e, p);
            }
        }
    }
    assert!(pruned_anything, "no test case pruned a single pair");
}

#[test]
fn many_tiles_are_identical_on_one_and_two_threads() {
    let data = random_dataset(
        7,
        1300,
        3,
        2,
        Shape {
            duplicates: true,
            ..Shape::default()
        },
    );
    for mode in [
        Mode::Exact,
        Mode::Pruned {
            tolerance: Tolerance::new(1e-4).unwrap(),
        },
    ] {
        let config = ConflictConfig {
            joint: true,
            mode,
            ..ConflictConfig::default()
        };
        assert_eq!(
            report_in_pool(1, &data, &config),
            report_in_pool(2, &data, &config)
        );
    }
}
