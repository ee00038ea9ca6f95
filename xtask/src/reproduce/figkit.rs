//! What the uncertainty and conflict figures of Chapter 3 and Appendix A share: fitting an
//! estimator on raw columns, the statistics their checks measure, and their panels.

use concord_conflict::{ConflictConfig, conflict_report};
use concord_data::progress::Silent;
use concord_data::{Dataset, Matrix};
use concord_plot::{Axis, Colour, Layer, Panel, Scale};
use concord_uncertainty::{Training, UncertaintyEstimator};

/// Means and variances of one output dimension at a set of query points.
pub struct Estimate {
    pub mean: Vec<f64>,
    pub variance: Vec<f64>,
}

/// `rows x width` matrix from row-major values.
pub fn matrix(width: usize, values: Vec<f64>) -> Result<Matrix, String> {
    Matrix::new(values.len() / width, width, values).map_err(|e| e.to_string())
}

/// Fits `estimator` on states `x` (`rows x width`, row-major) and targets `y`.
pub fn fit(estimator: &mut dyn UncertaintyEstimator, x: &Matrix, y: &Matrix) -> Result<(), String> {
    estimator.fit(x, y, &Silent).map_err(|e| e.to_string())
}

/// Output dimension `k` of `estimator`'s prediction at `x`.
pub fn estimate(
    estimator: &dyn UncertaintyEstimator,
    x: &Matrix,
    k: usize,
) -> Result<Estimate, String> {
    let p = estimator.predict(x).map_err(|e| e.to_string())?;
    Ok(Estimate {
        mean: p.mean.column(k).collect(),
        variance: p.variance.column(k).collect(),
    })
}

/// The per-point maximum conflict value of every action dimension (thesis' CVA defaults).
pub fn point_max_conflicts(x: &Matrix, y: &Matrix) -> Result<Vec<Vec<f64>>, String> {
    let data = Dataset::builder(x.clone(), y.clone())
        .build()
        .map_err(|e| e.to_string())?;
    let report =
        conflict_report(&data, &ConflictConfig::default(), &Silent).map_err(|e| e.to_string())?;
    Ok(report.dimensions.into_iter().map(|d| d.point_max).collect())
}

/// The network shape and schedule every figure uses: two hidden layers of 32 (the
/// thesis' two hidden layers) and `steps` full-batch Adam steps.
pub fn training(seed: u64, steps: usize) -> Training {
    Training {
        hidden: vec![32, 32],
        epochs: 0,
        min_steps: steps,
        batch_size: 256,
        seed,
        ..Training::default()
    }
}

pub fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
        .collect()
}

pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

pub fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// `mean((v - mean(v))^2)`.
pub fn population_variance(v: &[f64]) -> f64 {
    let m = mean(v);
    v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64
}

/// The values of `v` at the positions where `keep` holds.
pub fn pick(v: &[f64], keep: &[bool]) -> Vec<f64> {
    v.iter()
        .zip(keep)
        .filter(|(_, k)| **k)
        .map(|(v, _)| *v)
        .collect()
}

/// Root-mean-square difference of two equally long series.
pub fn rms_error(a: &[f64], b: &[f64]) -> f64 {
    let squares: Vec<f64> = a.iter().zip(b).map(|(a, b)| (a - b) * (a - b)).collect();
    mean(&squares).sqrt()
}

/// Rounds for the JSON: the figures' numbers need no more than 6 significant digits, and
/// shorter files diff better.
pub fn round(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let digits = 5 - v.abs().log10().floor() as i32;
    let scale = 10f64.powi(digits);
    (v * scale).round() / scale
}

pub fn rounded(v: &[f64]) -> Vec<f64> {
    v.iter().map(|&v| round(v)).collect()
}

/// A 1-D prediction panel: the mean, a band of two standard deviations, and the training
/// data as red points, as the thesis draws them.
pub fn band_panel(
    title: &str,
    grid: &[f64],
    estimate: &Estimate,
    train_x: &[f64],
    train_y: &[f64],
) -> Panel {
    let sd: Vec<f64> = estimate.variance.iter().map(|v| v.sqrt()).collect();
    let low: Vec<f64> = estimate
        .mean
        .iter()
        .zip(&sd)
        .map(|(m, s)| m - 2.0 * s)
        .collect();
    let high: Vec<f64> = estimate
        .mean
        .iter()
        .zip(&sd)
        .map(|(m, s)| m + 2.0 * s)
        .collect();
    Panel {
        title: title.into(),
        x: Axis::new("state x"),
        y: Axis::new("action y"),
        layers: vec![
            Layer::Band {
                label: "mean ± 2 sd".into(),
                x: rounded(grid),
                low: rounded(&low),
                high: rounded(&high),
                colour: Colour::Blue,
            },
            Layer::Curve {
                label: "prediction".into(),
                x: rounded(grid),
                y: rounded(&estimate.mean),
                colour: Colour::Blue,
            },
            training_points(train_x, train_y),
        ],
    }
}

/// The training data as red points.
pub fn training_points(x: &[f64], y: &[f64]) -> Layer {
    Layer::Points {
        label: "training data".into(),
        x: rounded(x),
        y: rounded(y),
        colour: Colour::Red,
    }
}

/// A panel of points at `(x, y)` coloured by `value` on a scale labelled `scale`, over
/// `range` (`None` fits the values).
pub fn shaded_panel(
    title: &str,
    (x_label, y_label): (&str, &str),
    (x, y): (&[f64], &[f64]),
    value: &[f64],
    (scale, range): (&str, Option<(f64, f64)>),
) -> Panel {
    Panel::shaded(
        title,
        (Axis::new(x_label), Axis::new(y_label)),
        "",
        (rounded(x), rounded(y)),
        rounded(value),
        Scale {
            label: scale.into(),
            range,
            ..Scale::default()
        },
    )
}
