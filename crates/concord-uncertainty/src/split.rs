//! The heteroscedastic split network (Nix & Weigend 1994): aleatoric uncertainty, the
//! default conflict detector.

use concord_data::Matrix;
use concord_data::progress::Progress;
use concord_nn::{
    Architecture, Init, Loss, Network, ParamGroup, Trainer, cholesky_factor, gaussian_variance,
    packed_len,
};
use serde::{Deserialize, Serialize};

use crate::training::{Phase, Purpose, Scaled, Scalers, Training, train_stage, warm_data};
use crate::{Covariances, Prediction, UncertaintyError, UncertaintyEstimator};

/// What the variance branch predicts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CovarianceKind {
    /// One softplus variance per output dimension ([`Loss::GaussianNll`]).
    Diagonal,
    /// A full covariance through a Cholesky factor ([`Loss::CholeskyNll`]).
    Full,
}

/// Split-network settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplitConfig {
    /// Shape of each branch and the schedule of each stage.
    pub training: Training,
    /// Diagonal (default) or full covariance.
    pub covariance: CovarianceKind,
    /// Floor on every predicted variance, in standardised target units. Default `1e-3`:
    /// keeps the NLL bounded where the mean fits exactly, and keeps the variance ratio
    /// between conflicting and clean regions meaningful.
    pub variance_floor: f64,
}

impl Default for SplitConfig {
    fn default() -> Self {
        Self {
            training: Training::default(),
            covariance: CovarianceKind::Diagonal,
            variance_floor: 1e-3,
        }
    }
}

#[derive(Serialize, Deserialize)]
struct Fitted {
    scalers: Scalers,
    net: Network<f32>,
    #[serde(skip)]
    mean_trainer: Option<Trainer<f32>>,
    #[serde(skip)]
    variance_trainer: Option<Trainer<f32>>,
}

/// A network with a mean branch and a separate variance branch on the shared input, each
/// with its own hidden layers. Trained in two stages, as the thesis found necessary:
/// (1) the mean branch with MSE (variance branch frozen), (2) the variance branch with the
/// Gaussian NLL (mean branch frozen). Predicts the mean and the variance per dimension,
/// and with [`CovarianceKind::Full`] the full covariance `Sigma = L L^T`.
#[derive(Serialize, Deserialize)]
pub struct SplitNetwork {
    config: SplitConfig,
    fitted: Option<Fitted>,
}

const MEAN: ParamGroup = ParamGroup::Head(0);
const VARIANCE: ParamGroup = ParamGroup::Head(1);

impl SplitNetwork {
    /// An unfitted split network.
    pub fn new(config: SplitConfig) -> Self {
        Self {
            config,
            fitted: None,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &SplitConfig {
        &self.config
    }

    /// The fitted network: outputs `[mean | raw variance outputs]` in standardised units.
    pub fn network(&self) -> Option<&Network<f32>> {
        self.fitted.as_ref().map(|f| &f.net)
    }

    fn nll(&self) -> Loss {
        let variance_floor = self.config.variance_floor;
        match self.config.covariance {
            CovarianceKind::Diagonal => Loss::GaussianNll { variance_floor },
            CovarianceKind::Full => Loss::CholeskyNll { variance_floor },
        }
    }

    fn train(
        &mut self,
        data: &Scaled,
        phase: Phase,
        progress: &dyn Progress,
    ) -> Result<(), UncertaintyError> {
        let nll = self.nll();
        let t = &self.config.training;
        // `train` is only called with a fitted state.
        let f = self.fitted.as_mut().expect("fitted before training");
        let epochs = t.epochs_for(phase, data.x.rows());
        let steps = t.steps_for(phase, data.x.rows());
        progress.start("training split network", 2 * epochs as u64);
        train_stage(
            &mut f.net,
            &mut f.mean_trainer,
            || t.config(Loss::Mse, vec![VARIANCE]),
            || t.rng(0, Purpose::Train),
            None,
            data,
            steps,
            progress,
        )?;
        train_stage(
            &mut f.net,
            &mut f.variance_trainer,
            || t.config(nll, vec![MEAN]),
            || t.rng(1, Purpose::Train),
            None,
            data,
            steps,
            progress,
        )?;
        progress.finish();
        Ok(())
    }
}

impl UncertaintyEstimator for SplitNetwork {
    fn name(&self) -> &'static str {
        "split network"
    }

    fn fit(
        &mut self,
        x: &Matrix,
        y: &Matrix,
        progress: &dyn Progress,
    ) -> Result<(), UncertaintyError> {
        let t = &self.config.training;
        t.validate()?;
        let floor = self.config.variance_floor;
        if !(floor.is_finite() && floor >= 0.0) {
            return Err(UncertaintyError::Config(format!(
                "variance floor {floor} must be finite and >= 0"
            )));
        }
        let scalers = Scalers::fit(x, y)?;
        let k = y.cols();
        let variance_outputs = match self.config.covariance {
            CovarianceKind::Diagonal => k,
            CovarianceKind::Full => packed_len(k),
        };
        let arch = Architecture::split(x.cols(), &t.hidden, t.activation, k, variance_outputs);
        let net = Network::new(arch, Init::KaimingUniform, &mut t.rng(0, Purpose::Init))?;
        let data = scalers.scale_pair(x, y)?;
        self.nll().check(net.outputs(), &data.y)?;
        self.fitted = Some(Fitted {
            scalers,
            net,
            mean_trainer: None,
            variance_trainer: None,
        });
        self.train(&data, Phase::Full, progress)
    }

    fn update(
        &mut self,
        x: &Matrix,
        y: &Matrix,
        progress: &dyn Progress,
    ) -> Result<(), UncertaintyError> {
        match warm_data(self.fitted.as_ref().map(|f| &f.scalers), x, y)? {
            Some(data) => self.train(&data, Phase::Warm, progress),
            None => self.fit(x, y, progress),
        }
    }

    fn predict(&self, x: &Matrix) -> Result<Prediction, UncertaintyError> {
        let f = self.fitted.as_ref().ok_or(UncertaintyError::NotFitted)?;
        let out = f.net.predict(&f.scalers.scale_query(x)?)?;
        let k = f.scalers.y_scale().len();
        let floor = self.config.variance_floor;
        let rows = x.rows();
        let mut mean = Vec::with_capacity(rows * k);
        let mut var = Vec::with_capacity(rows * k);
        let mut covariance = match self.config.covariance {
            CovarianceKind::Diagonal => None,
            CovarianceKind::Full => Some(Vec::with_capacity(rows * k * k)),
        };
        let mut l = vec![0.0; k * k];
        let mut packed = vec![0.0; packed_len(k)];
        for row in out.as_slice().chunks_exact(out.cols().max(1)) {
            let (mu, raw) = row.split_at(k);
            mean.extend(mu.iter().map(|&v| f64::from(v)));
            match &mut covariance {
                None => var.extend(raw.iter().map(|&r| gaussian_variance(f64::from(r), floor))),
                Some(cov) => {
                    for (p, &r) in packed.iter_mut().zip(raw) {
                        *p = f64::from(r);
                    }
                    cholesky_factor(&packed, k, floor, &mut l);
                    let start = cov.len();
                    cov.extend((0..k * k).map(|ij| {
                        let (i, j) = (ij / k, ij % k);
                        (0..=i.min(j))
                            .map(|m| l[i * k + m] * l[j * k + m])
                            .sum::<f64>()
                    }));
                    var.extend((0..k).map(|i| cov[start + i * k + i]));
                }
            }
        }
        let covariance = covariance.map(|c| Covariances::new(k, c));
        Ok(Prediction::from_standardised(
            &f.scalers, rows, &mean, &var, covariance,
        ))
    }

    fn is_fitted(&self) -> bool {
        self.fitted.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use concord_data::progress::Silent;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, TestRunner};

    /// Whether the symmetric `k x k` matrix `a` has a Cholesky factorisation.
    fn positive_definite(a: &[f64], k: usize) -> bool {
        let mut l = vec![0.0; k * k];
        for i in 0..k {
            for j in 0..=i {
                let s: f64 =
                    a[i * k + j] - (0..j).map(|m| l[i * k + m] * l[j * k + m]).sum::<f64>();
                if i == j {
                    if s <= 0.0 {
                        return false;
                    }
                    l[i * k + i] = s.sqrt();
                } else {
                    l[i * k + j] = s / l[j * k + j];
                }
            }
        }
        true
    }

    #[test]
    fn predicted_covariances_are_symmetric_positive_definite_anywhere() {
        let rows = 30;
        let x = Matrix::new(
            rows,
            2,
            (0..2 * rows).map(|i| (i as f64 * 0.37).sin()).collect(),
        )
        .unwrap();
        let y = Matrix::new(
            rows,
            3,
            (0..3 * rows).map(|i| (i as f64 * 0.11).cos()).collect(),
        )
        .unwrap();
        let training = Training {
            hidden: vec![8],
            min_steps: 50,
            epochs: 0,
            ..Training::default()
        };
        let mut net = SplitNetwork::new(SplitConfig {
            training,
            covariance: CovarianceKind::Full,
            ..SplitConfig::default()
        });
        net.fit(&x, &y, &Silent).unwrap();
        let mut runner = TestRunner::new(Config {
            cases: 200,
            ..Config::default()
        });
        runner
            .run(&(-50.0..50.0f64, -50.0..50.0f64), |(a, b)| {
                let p = net.predict(&Matrix::from_rows(&[[a, b]]).unwrap()).unwrap();
                let c = p.covariance.unwrap();
                let s = c.get(0);
                for i in 0..3 {
                    prop_assert_eq!(p.variance.get(0, i), s[i * 3 + i]);
                }
                prop_assert!(positive_definite(s, 3), "{:?}", s);
                Ok(())
            })
            .unwrap();
    }

    #[test]
    fn bad_settings_and_an_unfitted_network_are_errors() {
        let x = Matrix::from_rows(&[[0.0], [1.0]]).unwrap();
        let mut net = SplitNetwork::new(SplitConfig {
            variance_floor: -1.0,
            ..SplitConfig::default()
        });
        assert!(matches!(
            net.fit(&x, &x, &Silent),
            Err(UncertaintyError::Config(_))
        ));
        assert!(net.network().is_none());
        assert!(matches!(net.predict(&x), Err(UncertaintyError::NotFitted)));
    }
}
