//! The incremental [`ConflictTracker`] against a full recompute of the grown dataset.

mod common;

use common::naive::naive_report;
use common::{Shape, assert_reports_match, random_dataset};
use concord_conflict::{
    ConflictConfig, ConflictError, ConflictReport, ConflictTracker, Mode, Normalisation, Tolerance,
    conflict_report,
};
use concord_data::progress::Silent;
use concord_data::{Dataset, Matrix, Normaliser};

/// Splits `data` into its first `first` rows and trajectories of `step` rows after them.
fn pieces(data: &Dataset, first: usize, step: usize) -> Vec<Dataset> {
    let mut starts: Vec<usize> = (first..data.len()).step_by(step).collect();
    starts.insert(0, 0);
    starts.push(data.len());
    starts
        .windows(2)
        .map(|w| data.select_rows(&(w[0]..w[1]).collect::<Vec<_>>()).unwrap())
        .collect()
}

fn tracked(pieces: &[Dataset], config: &ConflictConfig) -> (ConflictTracker, Vec<bool>) {
    let mut tracker = ConflictTracker::new(&pieces[0], config, &Silent).unwrap();
    let recomputed = pieces[1..]
        .iter()
        .map(|p| {
            tracker.append(p, &Silent).unwrap();
            tracker.report().recomputed
        })
        .collect();
    (tracker, recomputed)
}

/// Maxima, partners and top pairs are exact; sums may differ by rounding only.
fn assert_equal_to_recompute(incremental: &ConflictReport, full: &ConflictReport) {
    assert_reports_match(incremental, full, 1e-12);
    for (a, b) in incremental.dimensions.iter().zip(&full.dimensions) {
        assert_eq!(a.point_max, b.point_max);
        assert_eq!(a.top_pairs, b.top_pairs);
    }
    assert_eq!(incremental.evaluated_pairs, full.evaluated_pairs);
}

#[test]
fn appending_within_the_bounds_equals_a_full_recompute() {
    // Row 0..300 span the box the later rows are drawn from, so no append moves a bound.
    let data = random_dataset(
        11,
        900,
        3,
        2,
        Shape {
            duplicates: true,
            ..Shape::default()
        },
    );
    let mut order: Vec<usize> = (0..data.len()).collect();
    let extreme = |col: usize, states: bool| {
        let m = if states {
            data.states()
        } else {
            data.actions()
        };
        let values: Vec<f64> = m.column(col).collect();
        let lo = (0..values.len())
            .min_by(|&a, &b| values[a].total_cmp(&values[b]))
            .unwrap();
        let hi = (0..values.len())
            .max_by(|&a, &b| values[a].total_cmp(&values[b]))
            .unwrap();
        [lo, hi]
    };
    let mut front: Vec<usize> = (0..3).flat_map(|c| extreme(c, true)).collect();
    front.extend((0..2).flat_map(|c| extreme(c, false)));
    order.sort_by_key(|i| !front.contains(i));
    let data = data.select_rows(&order).unwrap();
    let config = ConflictConfig {
        joint: true,
        top_k: 12,
        ..ConflictConfig::default()
    };
    let parts = pieces(&data, 300, 37);
    let (tracker, recomputed) = tracked(&parts, &config);
    assert!(recomputed.iter().all(|r| !r), "an append moved the bounds");
    assert_eq!(tracker.len(), data.len());
    let full = conflict_report(&data, &config, &Silent).unwrap();
    let incremental = tracker.report();
    assert_equal_to_recompute(&incremental, &full);
    assert_reports_match(&incremental, &naive_report(&data, &config), 1e-12);
}

#[test]
fn appending_outside_the_bounds_recomputes_and_says_so() {
    let data = random_dataset(12, 400, 2, 2, Shape::default());
    // Sorted by the first state, every append brings a new maximum.
    let mut order: Vec<usize> = (0..data.len()).collect();
    order.sort_by(|&a, &b| data.states().get(a, 0).total_cmp(&data.states().get(b, 0)));
    let data = data.select_rows(&order).unwrap();
    let config = ConflictConfig {
        joint: true,
        ..ConflictConfig::default()
    };
    let (tracker, recomputed) = tracked(&pieces(&data, 200, 50), &config);
    assert!(recomputed.iter().all(|&r| r));
    assert_equal_to_recompute(
        &tracker.report(),
        &conflict_report(&data, &config, &Silent).unwrap(),
    );
}

#[test]
fn fixed_bounds_never_recompute() {
    let data = random_dataset(13, 500, 2, 1, Shape::default());
    let bounds = |m: &Matrix| {
        let n = Normaliser::fit(m).unwrap();
        Normaliser::from_bounds(
            n.low().iter().map(|v| v - 1.0).collect(),
            n.high().iter().map(|v| v + 1.0).collect(),
        )
        .unwrap()
    };
    let config = ConflictConfig {
        normalisation: Normalisation::Fixed {
            states: bounds(data.states()),
            actions: bounds(data.actions()),
        },
        ..ConflictConfig::default()
    };
    let (tracker, recomputed) = tracked(&pieces(&data, 10, 70), &config);
    assert!(recomputed.iter().all(|r| !r));
    let full = conflict_report(&data, &config, &Silent).unwrap();
    assert_equal_to_recompute(&tracker.report(), &full);
    assert_reports_match(&full, &naive_report(&data, &config), 1e-12);
}

#[test]
fn pruned_appends_stay_within_the_bound() {
    let data = random_dataset(14, 1200, 2, 1, Shape::default());
    let tolerance = 1e-3;
    let config = ConflictConfig {
        mode: Mode::Pruned {
            tolerance: Tolerance::new(tolerance).unwrap(),
        },
        ..ConflictConfig::default()
    };
    let (tracker, _) = tracked(&pieces(&data, 900, 100), &config);
    let report = tracker.report();
    // The engine's exact report has bitwise the same per-pair values as the tracker's.
    let exact = conflict_report(&data, &ConflictConfig::default(), &Silent).unwrap();
    let (p, e) = (&report.dimensions[0], &exact.dimensions[0]);
    for i in 0..data.len() {
        assert!(p.point_max[i] <= e.point_max[i]);
        assert!(e.point_max[i] - p.point_max[i] <= p.error_bound.point_max);
    }
    assert!(e.matrix_mean - p.matrix_mean <= p.error_bound.matrix_mean + 1e-12);
}

#[test]
fn appending_other_columns_is_an_error() {
    let data = random_dataset(15, 20, 2, 1, Shape::default());
    let other = random_dataset(16, 5, 3, 1, Shape::default());
    let mut tracker = ConflictTracker::new(&data, &ConflictConfig::default(), &Silent).unwrap();
    let err = tracker.append(&other, &Silent).unwrap_err();
    assert!(matches!(err, ConflictError::AppendColumns { .. }), "{err}");
    assert_eq!(tracker.len(), 20);
}
