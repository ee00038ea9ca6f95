//! The thesis' claims about its uncertainty estimators (Figs 3.3, 3.4, 3.5, A.1, A.2), on
//! 1-D data from `x sin x` with about 20 training points, each for several seeds.
//!
//! The settings (two hidden layers of 32, 2000 full-batch Adam steps) are the smallest that
//! keep every claim true with a wide margin; the margins measured when these tests were
//! written are noted at each assertion.

use concord_data::Matrix;
use concord_data::progress::Silent;
use concord_uncertainty::{
    DropoutConfig, Ensemble, EnsembleConfig, McDropout, SplitConfig, SplitNetwork, Training,
    UncertaintyEstimator,
};

const SEEDS: [u64; 3] = [0, 1, 2];

fn column(xs: &[f64]) -> Matrix {
    Matrix::new(xs.len(), 1, xs.to_vec()).unwrap()
}

fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
        .collect()
}

fn x_sin_x(xs: &[f64]) -> Vec<f64> {
    xs.iter().map(|x| x * x.sin()).collect()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn training(seed: u64, steps: usize) -> Training {
    Training {
        hidden: vec![32, 32],
        epochs: 0,
        min_steps: steps,
        seed,
        ..Training::default()
    }
}

fn anchored(seed: u64) -> Ensemble {
    Ensemble::anchored(EnsembleConfig {
        training: training(seed, 2000),
        ..EnsembleConfig::default()
    })
}

fn vanilla(seed: u64) -> Ensemble {
    Ensemble::new(EnsembleConfig {
        training: training(seed, 2000),
        ..EnsembleConfig::default()
    })
}

fn dropout(seed: u64) -> McDropout {
    McDropout::new(DropoutConfig {
        training: training(seed, 2000),
        ..DropoutConfig::default()
    })
}

fn split(seed: u64, steps: usize) -> SplitNetwork {
    SplitNetwork::new(SplitConfig {
        training: training(seed, steps),
        ..SplitConfig::default()
    })
}

fn fitted<E: UncertaintyEstimator>(mut est: E, xs: &[f64], ys: &[f64]) -> E {
    est.fit(&column(xs), &column(ys), &Silent).unwrap();
    est
}

fn variances(est: &dyn UncertaintyEstimator, xs: &[f64]) -> Vec<f64> {
    est.predict(&column(xs))
        .unwrap()
        .variance
        .as_slice()
        .to_vec()
}

/// Mean variance at `at` over mean variance at `reference`.
fn mean_ratio(est: &dyn UncertaintyEstimator, at: &[f64], reference: &[f64]) -> f64 {
    mean(&variances(est, at)) / mean(&variances(est, reference))
}

/// Mean variance at `at` over the median variance at `reference`.
fn median_ratio(est: &dyn UncertaintyEstimator, at: &[f64], reference: &[f64]) -> f64 {
    mean(&variances(est, at)) / median(&variances(est, reference))
}

#[test]
fn fig_3_3_epistemic_variance_grows_away_from_the_data() {
    let xs = linspace(-3.0, 3.0, 20);
    let ys = x_sin_x(&xs);
    let far = [-6.0, -5.0, 5.0, 6.0];
    for seed in SEEDS {
        let estimators: [(&str, Box<dyn UncertaintyEstimator>); 3] = [
            ("ensemble", Box::new(fitted(vanilla(seed), &xs, &ys))),
            (
                "anchored ensemble",
                Box::new(fitted(anchored(seed), &xs, &ys)),
            ),
            ("MC dropout", Box::new(fitted(dropout(seed), &xs, &ys))),
        ];
        for (name, est) in &estimators {
            // Measured: ensembles 1200..75000, dropout 22..47.
            let r = mean_ratio(est.as_ref(), &far, &xs);
            assert!(r >= 10.0, "seed {seed}, {name}: far/data variance {r}");
        }
    }
}

#[test]
fn fig_3_4_anchored_ensemble_sees_the_gap_and_dropout_hardly_does() {
    let mut xs = linspace(-3.0, -1.0, 10);
    xs.extend(linspace(1.0, 3.0, 10));
    let ys = x_sin_x(&xs);
    let gap = linspace(-0.5, 0.5, 5);
    for seed in SEEDS {
        // Measured: anchored 100..360, dropout 0.86..1.23.
        let a = mean_ratio(&fitted(anchored(seed), &xs, &ys), &gap, &xs);
        let d = mean_ratio(&fitted(dropout(seed), &xs, &ys), &gap, &xs);
        assert!(a >= 5.0, "seed {seed}: anchored gap/data variance {a}");
        assert!(
            d - 1.0 < (a - 1.0) / 10.0,
            "seed {seed}: dropout {d} vs anchored {a}"
        );
    }
}

/// 16 points of `x sin x` on [-1, 0.6], then four more at `extra_x` labelled `extra_y`
/// (the thesis' Fig A.1 puts +1 and -1 at both 0.75 and 0.9).
fn with_extra(extra_x: [f64; 4], extra_y: [f64; 4]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let clean = linspace(-1.0, 0.6, 16);
    let mut xs = clean.clone();
    let mut ys = x_sin_x(&clean);
    xs.extend(extra_x);
    ys.extend(extra_y);
    (clean, xs, ys)
}

const CONFLICT_X: [f64; 4] = [0.75, 0.75, 0.9, 0.9];

#[test]
fn fig_3_5_a_1_split_network_flags_conflicting_labels_and_anchored_ensemble_does_not() {
    let (clean, xs, ys) = with_extra(CONFLICT_X, [1.0, -1.0, 1.0, -1.0]);
    for seed in SEEDS {
        // Measured: split 4100..7400, anchored 1.6..4.5.
        let s = median_ratio(&fitted(split(seed, 2000), &xs, &ys), &CONFLICT_X, &clean);
        let a = median_ratio(&fitted(anchored(seed), &xs, &ys), &CONFLICT_X, &clean);
        assert!(s >= 10.0, "seed {seed}: split conflict/median variance {s}");
        assert!(
            a < 10.0,
            "seed {seed}: anchored conflict/median variance {a}"
        );
        assert!(s > 100.0 * a, "seed {seed}: split {s} vs anchored {a}");
    }
}

#[test]
fn fig_a_2_shifted_consistent_labels_give_no_variance_peak() {
    // The same labels, but the +1 pair and the -1 pair moved apart so one function fits
    // them all: a steep step the mean branch needs more steps to fit exactly.
    let shifted = [0.7, 0.75, 0.9, 0.95];
    let (clean, xs, ys) = with_extra(shifted, [1.0, 1.0, -1.0, -1.0]);
    let (_, cx, cy) = with_extra(CONFLICT_X, [1.0, -1.0, 1.0, -1.0]);
    for seed in SEEDS {
        // Measured: 1.00 (the variance floor everywhere) against 4000+ with conflicts.
        let s = median_ratio(&fitted(split(seed, 4000), &xs, &ys), &shifted, &clean);
        let c = median_ratio(&fitted(split(seed, 4000), &cx, &cy), &CONFLICT_X, &clean);
        assert!(s < 3.0, "seed {seed}: shifted/median variance {s}");
        assert!(c > 100.0 * s, "seed {seed}: conflicting {c} vs shifted {s}");
    }
}
