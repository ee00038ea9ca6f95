//! Vanilla and anchored ensembles: epistemic uncertainty as the members' disagreement.

use concord_data::Matrix;
use concord_data::progress::Progress;
use concord_nn::{Architecture, Init, Loss, Network, Penalty, Table, Trainer};
use rand::RngExt;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::training::{
    Phase, Purpose, Scaled, Scalers, Training, sample_moments, train_stage, warm_data,
};
use crate::{Prediction, UncertaintyError, UncertaintyEstimator};

/// Anchored-ensemble settings (Pearce et al. 2018).
///
/// Each member draws its anchor `theta_0` from the prior `N(0, sigma_prior_l^2)` with
/// `sigma_prior_l^2 = prior_variance_scale / fan_in_l`, starts from it, and minimises
/// `MSE + (1/N) sum_l lambda_l ||theta_l - theta_0,l||^2` with
/// `lambda_l = noise_variance / sigma_prior_l^2`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Anchoring {
    /// Prior variance times fan-in. Default 1.
    pub prior_variance_scale: f64,
    /// The data-noise variance `sigma_noise^2`, in standardised target units. Default
    /// `1e-2`.
    pub noise_variance: f64,
}

impl Default for Anchoring {
    fn default() -> Self {
        Self {
            prior_variance_scale: 1.0,
            noise_variance: 1e-2,
        }
    }
}

/// Ensemble settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnsembleConfig {
    /// Number of members. Default 5.
    pub members: usize,
    /// Network and schedule of every member.
    pub training: Training,
    /// Train each member on a bootstrap resample of the rows. Default off (members differ
    /// by initialisation and batch order only).
    pub bootstrap: bool,
    /// `Some` for an anchored ensemble.
    pub anchoring: Option<Anchoring>,
}

impl Default for EnsembleConfig {
    /// A vanilla ensemble of 5.
    fn default() -> Self {
        Self {
            members: 5,
            training: Training::default(),
            bootstrap: false,
            anchoring: None,
        }
    }
}

#[derive(Serialize, Deserialize)]
struct Member {
    net: Network<f32>,
    penalty: Option<Penalty<f32>>,
    #[serde(skip)]
    trainer: Option<Trainer<f32>>,
}

#[derive(Serialize, Deserialize)]
struct Fitted {
    scalers: Scalers,
    members: Vec<Member>,
    /// Warm starts so far; seeds each update's bootstrap resample.
    updates: u32,
}

/// An ensemble of independently trained networks; predicts the members' mean and their
/// population variance (thesis Eq. 2.12). Members train in parallel on rayon; each has
/// its own RNG streams, so results do not depend on the thread count.
#[derive(Serialize, Deserialize)]
pub struct Ensemble {
    config: EnsembleConfig,
    fitted: Option<Fitted>,
}

impl Ensemble {
    /// An unfitted ensemble.
    pub fn new(config: EnsembleConfig) -> Self {
        Self {
            config,
            fitted: None,
        }
    }

    /// An anchored ensemble with default anchoring and `config`'s other settings.
    pub fn anchored(config: EnsembleConfig) -> Self {
        Self::new(EnsembleConfig {
            anchoring: Some(config.anchoring.unwrap_or_default()),
            ..config
        })
    }

    /// The configuration.
    pub fn config(&self) -> &EnsembleConfig {
        &self.config
    }

    /// Each member's network.
    pub fn networks(&self) -> impl Iterator<Item = &Network<f32>> {
        self.fitted
            .iter()
            .flat_map(|f| f.members.iter().map(|m| &m.net))
    }

    fn new_member(
        &self,
        index: usize,
        inputs: usize,
        outputs: usize,
    ) -> Result<Member, UncertaintyError> {
        let t = &self.config.training;
        let arch = Architecture::mlp(inputs, &t.hidden, t.activation, outputs);
        let mut rng = t.rng(index, Purpose::Init);
        Ok(match self.config.anchoring {
            None => Member {
                net: Network::new(arch, Init::KaimingUniform, &mut rng)?,
                penalty: None,
                trainer: None,
            },
            Some(a) => {
                let init = Init::GaussianPrior {
                    variance_scale: a.prior_variance_scale,
                };
                let net = Network::new(arch, init, &mut rng)?;
                let lambdas = net
                    .layer_params()
                    .map(|(_, fan_in)| a.noise_variance / init.variance(fan_in))
                    .collect();
                let penalty = Penalty::anchored(lambdas, net.params().to_vec());
                Member {
                    net,
                    penalty: Some(penalty),
                    trainer: None,
                }
            }
        })
    }

    fn validate(&self) -> Result<(), UncertaintyError> {
        self.config.training.validate()?;
        if self.config.members == 0 {
            return Err(UncertaintyError::Config(
                "an ensemble needs at least one member".into(),
            ));
        }
        if let Some(a) = self.config.anchoring
            && !(a.prior_variance_scale > 0.0 && a.noise_variance >= 0.0)
        {
            return Err(UncertaintyError::Config(format!(
                "anchoring {a:?} is out of range"
            )));
        }
        Ok(())
    }

    fn train(
        &mut self,
        data: &Scaled,
        phase: Phase,
        progress: &dyn Progress,
    ) -> Result<(), UncertaintyError> {
        let training = &self.config.training;
        let bootstrap = self.config.bootstrap;
        // `train` is only called with a fitted state.
        let fitted = self.fitted.as_mut().expect("fitted before training");
        let updates = fitted.updates;
        let epochs = training.epochs_for(phase, data.x.rows());
        let steps = training.steps_for(phase, data.x.rows());
        progress.start(
            "training ensemble",
            epochs as u64 * fitted.members.len() as u64,
        );
        let reports: Vec<Result<(), UncertaintyError>> = fitted
            .members
            .par_iter_mut()
            .enumerate()
            .map(|(i, m)| {
                let resampled = bootstrap.then(|| resample(data, training, i, updates));
                train_stage(
                    &mut m.net,
                    &mut m.trainer,
                    || training.config(Loss::Mse, Vec::new()),
                    || training.rng(i, Purpose::Train),
                    m.penalty.as_ref(),
                    resampled.as_ref().unwrap_or(data),
                    steps,
                    progress,
                )
                .map(|_| ())
            })
            .collect();
        progress.finish();
        reports.into_iter().collect()
    }
}

/// A bootstrap resample (rows drawn with replacement) for member `index`.
fn resample(data: &Scaled, training: &Training, index: usize, updates: u32) -> Scaled {
    // Each warm start draws a fresh resample of the grown data.
    let mut rng = training.round_rng(index, Purpose::Bootstrap, updates);
    let n = data.x.rows();
    let rows: Vec<usize> = (0..n).map(|_| rng.random_range(0..n)).collect();
    Scaled {
        x: select_rows(&data.x, &rows),
        y: select_rows(&data.y, &rows),
    }
}

fn select_rows(t: &Table<f32>, rows: &[usize]) -> Table<f32> {
    let data = rows
        .iter()
        .flat_map(|&r| t.row(r).iter().copied())
        .collect();
    // `rows.len()` rows of `t.cols()` values each.
    Table::new(rows.len(), t.cols(), data).expect("consistent shape")
}

impl UncertaintyEstimator for Ensemble {
    fn name(&self) -> &'static str {
        if self.config.anchoring.is_some() {
            "anchored ensemble"
        } else {
            "ensemble"
        }
    }

    fn fit(
        &mut self,
        x: &Matrix,
        y: &Matrix,
        progress: &dyn Progress,
    ) -> Result<(), UncertaintyError> {
        self.validate()?;
        let scalers = Scalers::fit(x, y)?;
        let members = (0..self.config.members)
            .map(|i| self.new_member(i, x.cols(), y.cols()))
            .collect::<Result<_, _>>()?;
        let data = scalers.scale_pair(x, y)?;
        self.fitted = Some(Fitted {
            scalers,
            members,
            updates: 0,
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
            Some(data) => {
                if let Some(f) = &mut self.fitted {
                    f.updates = f.updates.wrapping_add(1);
                }
                self.train(&data, Phase::Warm, progress)
            }
            None => self.fit(x, y, progress),
        }
    }

    fn predict(&self, x: &Matrix) -> Result<Prediction, UncertaintyError> {
        let fitted = self.fitted.as_ref().ok_or(UncertaintyError::NotFitted)?;
        let xs = fitted.scalers.scale_query(x)?;
        let outputs: Vec<Table<f32>> = fitted
            .members
            .par_iter()
            .map(|m| m.net.predict(&xs))
            .collect::<Result<_, _>>()?;
        let (mean, var) = sample_moments(&outputs);
        Ok(Prediction::from_standardised(
            &fitted.scalers,
            x.rows(),
            &mean,
            &var,
            None,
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

    fn config(members: usize) -> EnsembleConfig {
        EnsembleConfig {
            members,
            training: Training {
                hidden: vec![8],
                min_steps: 20,
                epochs: 0,
                ..Training::default()
            },
            ..EnsembleConfig::default()
        }
    }

    #[test]
    fn anchored_members_start_at_their_prior_drawn_anchor_with_pearce_coefficients() {
        let ens = Ensemble::anchored(config(2));
        let a = ens.config().anchoring.unwrap();
        assert_eq!(a, Anchoring::default());
        let m0 = ens.new_member(0, 3, 1).unwrap();
        let m1 = ens.new_member(1, 3, 1).unwrap();
        let p = m0.penalty.as_ref().unwrap();
        assert_eq!(p.anchor().unwrap(), m0.net.params(), "starts at theta_0");
        assert_ne!(
            m0.net.params(),
            m1.net.params(),
            "each member draws its own anchor"
        );
        // lambda_l = sigma_noise^2 / sigma_prior_l^2 with sigma_prior_l^2 = 1 / fan_in.
        let fan_ins: Vec<f64> = m0.net.layer_params().map(|(_, f)| f as f64).collect();
        assert_eq!(fan_ins, [3.0, 8.0]);
        let expected: Vec<f64> = fan_ins.iter().map(|f| a.noise_variance * f).collect();
        for (got, want) in p.coefficients().iter().zip(&expected) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
        assert!(
            Ensemble::new(config(2))
                .new_member(0, 3, 1)
                .unwrap()
                .penalty
                .is_none()
        );
    }

    #[test]
    fn bootstrap_draws_a_fresh_resample_per_member_and_round() {
        let x = Table::new(6, 1, (0..6).map(|i| i as f32).collect()).unwrap();
        let data = Scaled { y: x.clone(), x };
        let t = Training::default();
        let rows = |m, round| resample(&data, &t, m, round).x.as_slice().to_vec();
        assert_eq!(rows(0, 0), rows(0, 0));
        assert_ne!(rows(0, 0), rows(1, 0));
        assert_ne!(rows(0, 0), rows(0, 1));
        let r = resample(&data, &t, 0, 0);
        assert_eq!(
            r.x.as_slice(),
            r.y.as_slice(),
            "inputs and targets stay paired"
        );
    }

    #[test]
    fn configuration_errors_are_reported_before_training() {
        let x = Matrix::from_rows(&[[0.0], [1.0]]).unwrap();
        let err = Ensemble::new(config(0)).fit(&x, &x, &Silent).unwrap_err();
        assert!(err.to_string().contains("at least one member"), "{err}");
        let mut bad = config(2);
        bad.anchoring = Some(Anchoring {
            prior_variance_scale: 0.0,
            noise_variance: 1.0,
        });
        assert!(matches!(
            Ensemble::new(bad).fit(&x, &x, &Silent),
            Err(UncertaintyError::Config(_))
        ));
        let mut ens = Ensemble::new(config(3));
        assert_eq!(ens.networks().count(), 0);
        ens.fit(&x, &x, &Silent).unwrap();
        assert_eq!(ens.networks().count(), 3);
    }
}
