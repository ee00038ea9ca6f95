//! Behaviour every estimator shares: determinism across runs and thread counts, warm
//! starts, and typed errors on bad input.

use concord_data::Matrix;
use concord_data::progress::{Progress, Silent};
use concord_uncertainty::{
    CovarianceKind, DropoutConfig, Ensemble, EnsembleConfig, McDropout, Method, Prediction,
    SplitConfig, SplitNetwork, Training, UncertaintyError, UncertaintyEstimator,
};
use std::sync::atomic::{AtomicU64, Ordering};

fn training(seed: u64) -> Training {
    Training {
        hidden: vec![16, 16],
        epochs: 0,
        min_steps: 300,
        warm_epochs: 300,
        batch_size: 8,
        seed,
        ..Training::default()
    }
}

/// Every estimator kind, small: both ensembles bootstrap, so resampling is covered too.
fn all(seed: u64) -> Vec<Box<dyn UncertaintyEstimator>> {
    let ensemble = EnsembleConfig {
        members: 3,
        training: training(seed),
        bootstrap: true,
        anchoring: None,
    };
    vec![
        Box::new(Ensemble::new(ensemble.clone())),
        Box::new(Ensemble::anchored(ensemble)),
        Box::new(McDropout::new(DropoutConfig {
            training: training(seed),
            passes: 10,
            ..DropoutConfig::default()
        })),
        Box::new(SplitNetwork::new(SplitConfig {
            training: training(seed),
            ..SplitConfig::default()
        })),
        Box::new(SplitNetwork::new(SplitConfig {
            training: training(seed),
            covariance: CovarianceKind::Full,
            ..SplitConfig::default()
        })),
    ]
}

/// 24 rows, 2 inputs, 2 targets.
fn data(rows: usize) -> (Matrix, Matrix) {
    let x: Vec<f64> = (0..rows * 2)
        .map(|i| ((i * 37 % 23) as f64) / 7.0 - 1.5)
        .collect();
    let y: Vec<f64> = x
        .chunks(2)
        .flat_map(|r| [r[0].sin() + 0.3 * r[1], r[0] * r[1]])
        .collect();
    (
        Matrix::new(rows, 2, x).unwrap(),
        Matrix::new(rows, 2, y).unwrap(),
    )
}

fn fit_all(seed: u64) -> Vec<Prediction> {
    let (x, y) = data(24);
    all(seed)
        .into_iter()
        .map(|mut e| {
            e.fit(&x, &y, &Silent).unwrap();
            e.predict(&x).unwrap()
        })
        .collect()
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

#[test]
fn same_seed_gives_bitwise_identical_predictions_for_one_and_two_threads() {
    let one = in_pool(1, || fit_all(3));
    let two = in_pool(2, || fit_all(3));
    let again = in_pool(2, || fit_all(3));
    // `Prediction: PartialEq` compares every f64 exactly.
    assert_eq!(one, two);
    assert_eq!(two, again);
    let other = fit_all(4);
    for (a, b) in one.iter().zip(&other) {
        assert_ne!(a.mean, b.mean, "another seed trains another model");
    }
}

#[test]
fn predictions_have_the_right_shapes_and_positive_variances() {
    let (x, _) = data(24);
    for (p, est) in fit_all(5).iter().zip(all(5)) {
        assert_eq!((p.mean.rows(), p.mean.cols()), (24, 2), "{}", est.name());
        assert_eq!((p.variance.rows(), p.variance.cols()), (24, 2));
        assert!(
            p.variance
                .as_slice()
                .iter()
                .all(|v| v.is_finite() && *v > 0.0),
            "{}",
            est.name()
        );
        if let Some(c) = &p.covariance {
            assert_eq!((c.len(), c.dim()), (x.rows(), 2));
        }
    }
}

/// Counts progress units and checks they match the announced total.
#[derive(Default)]
struct Counter {
    total: AtomicU64,
    done: AtomicU64,
}

impl Progress for Counter {
    fn start(&self, _task: &str, total: u64) {
        self.total.fetch_add(total, Ordering::Relaxed);
    }
    fn advance(&self, done: u64) {
        self.done.fetch_add(done, Ordering::Relaxed);
    }
}

#[test]
fn training_reports_all_the_progress_it_announces() {
    let (x, y) = data(24);
    for mut est in all(1) {
        let counter = Counter::default();
        est.fit(&x, &y, &counter).unwrap();
        let total = counter.total.load(Ordering::Relaxed);
        assert!(total > 0, "{}", est.name());
        assert_eq!(
            counter.done.load(Ordering::Relaxed),
            total,
            "{}",
            est.name()
        );
    }
}

fn rmse(p: &Prediction, y: &Matrix) -> f64 {
    let sq: f64 = p
        .mean
        .as_slice()
        .iter()
        .zip(y.as_slice())
        .map(|(a, b)| (a - b) * (a - b))
        .sum();
    (sq / y.as_slice().len() as f64).sqrt()
}

#[test]
fn warm_start_continues_training_on_the_grown_data() {
    let (x, y) = data(24);
    let (new_x, new_y) = {
        // New rows in a region the first fit never saw.
        let nx: Vec<f64> = x.as_slice().iter().map(|v| v + 4.0).collect();
        let ny: Vec<f64> = nx
            .chunks(2)
            .flat_map(|r| [1.0 + 0.1 * r[0], -1.0])
            .collect();
        (
            Matrix::new(24, 2, nx).unwrap(),
            Matrix::new(24, 2, ny).unwrap(),
        )
    };
    let mut grown_x = x.clone();
    grown_x.append_rows(&new_x).unwrap();
    let mut grown_y = y.clone();
    grown_y.append_rows(&new_y).unwrap();
    for mut est in all(2) {
        est.fit(&x, &y, &Silent).unwrap();
        let before = est.predict(&new_x).unwrap();
        let old_fit = est.predict(&x).unwrap();
        est.update(&grown_x, &grown_y, &Silent).unwrap();
        let after = est.predict(&new_x).unwrap();
        let name = est.name();
        assert!(
            rmse(&after, &new_y) < 0.5 * rmse(&before, &new_y),
            "{name}: error on the new rows {} -> {}",
            rmse(&before, &new_y),
            rmse(&after, &new_y)
        );
        // Continued from the old weights, not restarted: the old rows stay fitted.
        let old_after = est.predict(&x).unwrap();
        assert!(
            rmse(&old_after, &y) < 2.0 * rmse(&old_fit, &y) + 0.1,
            "{name}"
        );
    }
}

#[test]
fn update_before_fit_or_with_new_widths_is_a_full_fit() {
    let (x, y) = data(24);
    let fresh = fit_all(6);
    for (mut est, expected) in all(6).into_iter().zip(&fresh) {
        assert!(!est.is_fitted());
        est.update(&x, &y, &Silent).unwrap();
        assert!(est.is_fitted());
        assert_eq!(
            &est.predict(&x).unwrap(),
            expected,
            "{}: update == fit",
            est.name()
        );
        let wide = Matrix::new(
            24,
            3,
            x.iter_rows().flat_map(|r| [r[0], r[1], 1.0]).collect(),
        )
        .unwrap();
        est.update(&wide, &y, &Silent).unwrap();
        assert_eq!(est.predict(&wide).unwrap().mean.rows(), 24);
        assert!(
            matches!(est.predict(&x), Err(UncertaintyError::Shape(_))),
            "{}",
            est.name()
        );
    }
}

#[test]
fn bad_input_gets_a_typed_error_naming_the_cell() {
    let (x, y) = data(24);
    for method in Method::ALL {
        let mut est = method.estimator(training(0));
        assert!(
            matches!(est.predict(&x), Err(UncertaintyError::NotFitted)),
            "{method}"
        );
        let mut bad = y.clone();
        bad.set(7, 1, f64::NAN);
        let err = est.fit(&x, &bad, &Silent).unwrap_err();
        assert!(
            matches!(
                err,
                UncertaintyError::NonFinite {
                    matrix: "targets",
                    row: 7,
                    col: 1
                }
            ),
            "{method}: {err}"
        );
        assert_eq!(err.to_string(), "targets row 7, column 1 is not finite");
        let short = Matrix::new(23, 2, y.as_slice()[..46].to_vec()).unwrap();
        assert!(
            matches!(
                est.fit(&x, &short, &Silent),
                Err(UncertaintyError::Shape(_))
            ),
            "{method}"
        );
        let bad_config = Training {
            hidden: vec![0],
            ..training(0)
        };
        let err = method
            .estimator(bad_config)
            .fit(&x, &y, &Silent)
            .unwrap_err();
        assert!(
            matches!(err, UncertaintyError::Config(_)),
            "{method}: {err}"
        );
    }
}

fn round_trip<E>(mut est: E) -> (Prediction, Prediction)
where
    E: UncertaintyEstimator + serde::Serialize + serde::de::DeserializeOwned,
{
    let (x, y) = data(24);
    est.fit(&x, &y, &Silent).unwrap();
    let copy: E = serde_json::from_str(&serde_json::to_string(&est).unwrap()).unwrap();
    assert!(copy.is_fitted());
    (est.predict(&x).unwrap(), copy.predict(&x).unwrap())
}

#[test]
fn json_round_trip_reproduces_predictions_exactly() {
    let ensemble = EnsembleConfig {
        members: 2,
        training: training(8),
        ..EnsembleConfig::default()
    };
    let (a, b) = round_trip(Ensemble::anchored(ensemble));
    assert_eq!(a, b);
    let (a, b) = round_trip(McDropout::new(DropoutConfig {
        training: training(8),
        passes: 5,
        ..DropoutConfig::default()
    }));
    assert_eq!(a, b);
    let (a, b) = round_trip(SplitNetwork::new(SplitConfig {
        training: training(8),
        covariance: CovarianceKind::Full,
        ..SplitConfig::default()
    }));
    assert_eq!(a, b);
}
