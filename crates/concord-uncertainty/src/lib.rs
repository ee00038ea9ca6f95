//! Networks that estimate their own uncertainty, behind one trait.
//!
//! Concord finds conflicting demonstrations by training a network on the dataset and asking
//! where it is uncertain. This crate provides the estimators of the thesis' Chapters 2.3 and
//! 3.2, on the small-network engine `concord-nn`:
//!
//! | estimator | uncertainty | variance it predicts |
//! |---|---|---|
//! | [`SplitNetwork`] (Nix & Weigend 1994) | aleatoric: finds conflicts | softplus variance + floor per dimension, or a full covariance `L L^T` |
//! | [`Ensemble::anchored`] (Pearce et al. 2018) | epistemic | members' population variance (Eq. 2.12) |
//! | [`Ensemble::new`] (vanilla, optional bootstrap) | epistemic | members' population variance |
//! | [`McDropout`] (Gal & Ghahramani 2016) | epistemic | `1/tau` + variance of `T` dropout passes (Eq. 2.16) |
//! | [`SoftmaxClassifier`] | class ambiguity (discrete actions) | max class probability, [`ClassPrediction::confidence`] |
//!
//! Only the split network detects conflicting labels (two actions for one state): an
//! ensemble or dropout network fits their average with confidence, because it *has* seen
//! data there. The tests in `tests/thesis_claims.rs` check exactly this, and the thesis'
//! other claims (Figs 3.3, 3.4, 3.5, A.1, A.2); `docs/uncertainty.md` explains the methods.
//!
//! # The trait (stable API)
//!
//! ```text
//! pub trait UncertaintyEstimator: Send {
//!     fn name(&self) -> &'static str;
//!     fn fit(&mut self, x: &Matrix, y: &Matrix, progress: &dyn Progress) -> Result<(), UncertaintyError>;
//!     fn update(&mut self, x: &Matrix, y: &Matrix, progress: &dyn Progress) -> Result<(), UncertaintyError>;
//!     fn predict(&self, x: &Matrix) -> Result<Prediction, UncertaintyError>;
//!     fn is_fitted(&self) -> bool;
//! }
//! pub struct Prediction { pub mean: Matrix, pub variance: Matrix, pub covariance: Option<Covariances> }
//!
//! SplitNetwork::new(SplitConfig) -> SplitNetwork        // SplitConfig { training, covariance, variance_floor }
//! Ensemble::new(EnsembleConfig) -> Ensemble             // EnsembleConfig { members, training, bootstrap, anchoring }
//! Ensemble::anchored(EnsembleConfig) -> Ensemble        // anchoring defaults to Anchoring::default()
//! McDropout::new(DropoutConfig) -> McDropout            // DropoutConfig { training, rate, passes, noise }
//! Method::estimator(self, Training) -> Box<dyn UncertaintyEstimator>
//! SoftmaxClassifier::new(Training); fit(&mut self, &Matrix, &[f64], &dyn Progress); predict(&self, &Matrix) -> ClassPrediction
//! ```
//!
//! `x` is `rows x inputs` (states), `y` is `rows x outputs` (actions), both raw: each
//! estimator standardises them inside and predicts in the targets' original units.
//! `update` is the warm start of the interactive loop: it continues from the current weights
//! and optimiser state for [`Training::warm_epochs`] on the grown data (a full fit when not
//! fitted yet or when the widths changed). `progress` advances by one per epoch per trained
//! network (the command line draws it as a bar).
//!
//! # Example
//!
//! A split network on `x sin x` whose two right-most inputs carry contradicting labels:
//!
//! ```
//! use concord_data::Matrix;
//! use concord_data::progress::Silent;
//! use concord_uncertainty::{SplitConfig, SplitNetwork, Training, UncertaintyEstimator};
//!
//! let mut xs: Vec<f64> = (0..16).map(|i| -1.0 + 0.1 * f64::from(i)).collect();
//! let mut ys: Vec<f64> = xs.iter().map(|x| x * x.sin()).collect();
//! xs.extend([0.75, 0.75, 0.9, 0.9]);
//! ys.extend([1.0, -1.0, 1.0, -1.0]);
//! let x = Matrix::new(20, 1, xs)?;
//! let y = Matrix::new(20, 1, ys)?;
//!
//! let training = Training { hidden: vec![16, 16], min_steps: 1500, seed: 7, ..Training::default() };
//! let mut net = SplitNetwork::new(SplitConfig { training, ..SplitConfig::default() });
//! net.fit(&x, &y, &Silent)?;
//!
//! let p = net.predict(&Matrix::new(2, 1, vec![0.0, 0.75])?)?;
//! let (clean, conflict) = (p.variance.get(0, 0), p.variance.get(1, 0));
//! assert!(conflict > 10.0 * clean, "{conflict} vs {clean}");
//! // The mean sits between the two contradicting labels.
//! assert!(p.mean.get(1, 0).abs() < 0.5);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Main types
//!
//! - [`UncertaintyEstimator`], [`Prediction`], [`Covariances`]: the interface.
//! - [`SplitNetwork`] + [`SplitConfig`] + [`CovarianceKind`]; [`Ensemble`] +
//!   [`EnsembleConfig`] + [`Anchoring`]; [`McDropout`] + [`DropoutConfig`] +
//!   [`ObservationNoise`]; [`SoftmaxClassifier`] + [`ClassPrediction`].
//! - [`Training`]: network shape and schedule shared by all; [`Method`]: choose by name.
//! - [`Standardiser`]: the per-column scaling applied inside; [`UncertaintyError`].
//!
//! # Determinism
//!
//! Every random draw comes from a ChaCha8 stream derived from [`Training::seed`], one per
//! member (or dropout pass), purpose and warm-start round. Ensemble members train in
//! parallel on rayon and dropout passes run in parallel, each on its own stream, and their
//! outputs are reduced serially in member order, so the same seed gives bitwise the same
//! predictions for any number of threads (`tests/estimators.rs` checks 1 and 2 threads).
//!
//! # Performance
//!
//! `cargo xtask bench nn` (owned by `concord-nn`) measures the wall time of a full two-stage
//! split-network fit and the speed-up of training ensemble members in parallel; the figures
//! are recorded in `concord-nn`'s crate docs. This crate's whole test suite (the thesis
//! claims, a 10,000-sample covariance recovery, determinism) measured 14 s of test time in
//! the dev profile on 2 cores shared with four other builds (`cargo test -p
//! concord-uncertainty`, compilation excluded).

mod classifier;
mod dropout;
mod ensemble;
mod error;
mod method;
mod scaling;
mod split;
mod training;

use concord_data::Matrix;
use concord_data::progress::Progress;
use serde::{Deserialize, Serialize};

pub use classifier::{ClassPrediction, SoftmaxClassifier};
pub use dropout::{DropoutConfig, McDropout, ObservationNoise};
pub use ensemble::{Anchoring, Ensemble, EnsembleConfig};
pub use error::UncertaintyError;
pub use method::Method;
pub use scaling::Standardiser;
pub use split::{CovarianceKind, SplitConfig, SplitNetwork};
pub use training::Training;

/// An estimator of a predictive mean and variance per output dimension.
///
/// Callers pass raw data: inputs and targets are standardised inside (the scalers are
/// fitted by [`fit`](Self::fit) and kept by [`update`](Self::update)), and predictions
/// come back in the targets' original units.
pub trait UncertaintyEstimator: Send {
    /// A short human-readable name ("split network").
    fn name(&self) -> &'static str;

    /// Trains from fresh weights on inputs `x` (`rows x inputs`) and targets `y`
    /// (`rows x outputs`).
    fn fit(
        &mut self,
        x: &Matrix,
        y: &Matrix,
        progress: &dyn Progress,
    ) -> Result<(), UncertaintyError>;

    /// Warm start: continues training from the current weights (and optimiser state) on
    /// the grown data for [`Training::warm_epochs`] epochs; the interactive loop calls this
    /// after every new demonstration. Falls back to [`fit`](Self::fit) when the estimator
    /// has not been fitted or the data's widths changed. The scalers stay those of the last
    /// full fit (the map is affine, so new rows outside the old range are fine).
    fn update(
        &mut self,
        x: &Matrix,
        y: &Matrix,
        progress: &dyn Progress,
    ) -> Result<(), UncertaintyError>;

    /// Mean and variance (and, where the estimator has it, full covariance) per row of `x`.
    /// Deterministic: the same fitted state and input give bitwise the same output.
    fn predict(&self, x: &Matrix) -> Result<Prediction, UncertaintyError>;

    /// Whether `fit` has run.
    fn is_fitted(&self) -> bool;
}

/// Per-row `K x K` covariance matrices, row-major, one after another.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Covariances {
    dim: usize,
    data: Vec<f64>,
}

impl Covariances {
    fn new(dim: usize, data: Vec<f64>) -> Self {
        Self { dim, data }
    }

    /// `K`, the output dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.data.len() / (self.dim * self.dim).max(1)
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Row `i`'s covariance, `K x K` row-major. Panics if `i >= len()`.
    pub fn get(&self, i: usize) -> &[f64] {
        let kk = self.dim * self.dim;
        &self.data[i * kk..(i + 1) * kk]
    }
}

/// What an estimator predicts for each query row, in the targets' original units.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// `rows x outputs` predictive means.
    pub mean: Matrix,
    /// `rows x outputs` predictive variances.
    pub variance: Matrix,
    /// Full covariances (the split network with [`CovarianceKind::Full`]).
    pub covariance: Option<Covariances>,
}

impl Prediction {
    /// Maps standardised moments back to original units: `mean * s + m`, `var * s^2`,
    /// `Sigma_ij * s_i s_j`.
    fn from_standardised(
        scalers: &training::Scalers,
        rows: usize,
        mean: &[f64],
        var: &[f64],
        covariance: Option<Covariances>,
    ) -> Self {
        let scale = scalers.y_scale();
        let k = scale.len();
        let mean = mean
            .iter()
            .enumerate()
            .map(|(i, &v)| scalers.y.unscale(i % k, v))
            .collect();
        // Same association as the covariances below, so a variance equals its covariance
        // diagonal bit for bit.
        let var = var
            .iter()
            .enumerate()
            .map(|(i, &v)| v * (scale[i % k] * scale[i % k]))
            .collect();
        let covariance = covariance.map(|mut c| {
            for (idx, v) in c.data.iter_mut().enumerate() {
                let ij = idx % (k * k);
                *v *= scale[ij / k] * scale[ij % k];
            }
            c
        });
        // Both vectors have rows * k values, written by the estimators.
        Self {
            mean: Matrix::new(rows, k, mean).expect("rows x outputs means"),
            variance: Matrix::new(rows, k, var).expect("rows x outputs variances"),
            covariance,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standardised_moments_map_back_to_original_units() {
        // Targets with column means (1, 10) and standard deviations (2, 4).
        let y = Matrix::from_rows(&[[-1.0, 6.0], [3.0, 14.0]]).unwrap();
        let scalers =
            training::Scalers::fit(&Matrix::from_rows(&[[0.0], [1.0]]).unwrap(), &y).unwrap();
        let cov = Covariances::new(2, vec![1.0, 0.5, 0.5, 2.0]);
        let p = Prediction::from_standardised(&scalers, 1, &[1.0, -1.0], &[1.0, 2.0], Some(cov));
        assert_eq!(p.mean.row(0), &[3.0, 6.0]);
        assert_eq!(p.variance.row(0), &[4.0, 32.0]);
        let c = p.covariance.unwrap();
        assert_eq!((c.len(), c.dim(), c.is_empty()), (1, 2, false));
        assert_eq!(c.get(0), &[4.0, 4.0, 4.0, 32.0]);
    }
}
