//! Monte Carlo dropout (Gal & Ghahramani 2016): one network trained with dropout, queried
//! with dropout still on.

use concord_data::Matrix;
use concord_data::progress::Progress;
use concord_nn::{Architecture, Init, Loss, Network, Table, Trainer};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::training::{
    Phase, Purpose, Scaled, Scalers, Training, sample_moments, train_stage, warm_data,
};
use crate::{Prediction, UncertaintyError, UncertaintyEstimator};

/// The homoscedastic noise term `1/tau` of Eq. 2.16.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObservationNoise {
    /// A fixed `1/tau` per output dimension, in standardised target units.
    Fixed(f64),
    /// The mean squared training residual of the dropout-free network, per dimension
    /// (re-estimated at every fit and update).
    TrainingResidual,
}

/// MC-dropout settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DropoutConfig {
    /// Network and schedule.
    pub training: Training,
    /// Dropout rate on every hidden layer. Default 0.1.
    pub rate: f64,
    /// Stochastic forward passes per prediction. Default 50.
    pub passes: usize,
    /// The `1/tau` term. Default [`ObservationNoise::TrainingResidual`].
    pub noise: ObservationNoise,
}

impl Default for DropoutConfig {
    fn default() -> Self {
        Self {
            training: Training::default(),
            rate: 0.1,
            passes: 50,
            noise: ObservationNoise::TrainingResidual,
        }
    }
}

#[derive(Serialize, Deserialize)]
struct Fitted {
    scalers: Scalers,
    net: Network<f32>,
    /// `1/tau` per output dimension, standardised units.
    inverse_tau: Vec<f64>,
    #[serde(skip)]
    trainer: Option<Trainer<f32>>,
}

/// An MC-dropout estimator: predicts the mean of `passes` sampled forward passes and the
/// variance `1/tau + sample variance` (thesis Eq. 2.16). Passes run in parallel, each on
/// its own RNG stream, so a prediction is deterministic.
#[derive(Serialize, Deserialize)]
pub struct McDropout {
    config: DropoutConfig,
    fitted: Option<Fitted>,
}

impl McDropout {
    /// An unfitted estimator.
    pub fn new(config: DropoutConfig) -> Self {
        Self {
            config,
            fitted: None,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &DropoutConfig {
        &self.config
    }

    /// The estimated `1/tau` per output dimension, in original units.
    pub fn inverse_tau(&self) -> Option<Vec<f64>> {
        let f = self.fitted.as_ref()?;
        Some(
            f.inverse_tau
                .iter()
                .zip(f.scalers.y_scale())
                .map(|(v, s)| v * s * s)
                .collect(),
        )
    }

    fn validate(&self) -> Result<(), UncertaintyError> {
        self.config.training.validate()?;
        let c = &self.config;
        if !(c.rate > 0.0 && c.rate < 1.0) || c.passes < 2 {
            return Err(UncertaintyError::Config(format!(
                "MC dropout needs a rate in (0, 1) and at least 2 passes, got {} and {}",
                c.rate, c.passes
            )));
        }
        if let ObservationNoise::Fixed(v) = c.noise
            && !(v.is_finite() && v >= 0.0)
        {
            return Err(UncertaintyError::Config(format!(
                "1/tau = {v} must be finite and >= 0"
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
        // `train` is only called with a fitted state.
        let f = self.fitted.as_mut().expect("fitted before training");
        let epochs = training.epochs_for(phase, data.x.rows());
        let steps = training.steps_for(phase, data.x.rows());
        progress.start("training dropout network", epochs as u64);
        train_stage(
            &mut f.net,
            &mut f.trainer,
            || training.config(Loss::Mse, Vec::new()),
            || training.rng(0, Purpose::Train),
            None,
            data,
            steps,
            progress,
        )?;
        progress.finish();
        f.inverse_tau = match self.config.noise {
            ObservationNoise::Fixed(v) => vec![v; data.y.cols()],
            ObservationNoise::TrainingResidual => {
                mean_squared_residual(&f.net.predict(&data.x)?, &data.y)
            }
        };
        Ok(())
    }
}

fn mean_squared_residual(pred: &Table<f32>, y: &Table<f32>) -> Vec<f64> {
    let k = y.cols();
    let mut sum = vec![0.0; k];
    for (p, t) in pred
        .as_slice()
        .chunks_exact(k)
        .zip(y.as_slice().chunks_exact(k))
    {
        for ((s, &pi), &ti) in sum.iter_mut().zip(p).zip(t) {
            let e = f64::from(pi) - f64::from(ti);
            *s += e * e;
        }
    }
    sum.iter().map(|s| s / y.rows().max(1) as f64).collect()
}

impl UncertaintyEstimator for McDropout {
    fn name(&self) -> &'static str {
        "MC dropout"
    }

    fn fit(
        &mut self,
        x: &Matrix,
        y: &Matrix,
        progress: &dyn Progress,
    ) -> Result<(), UncertaintyError> {
        self.validate()?;
        let t = &self.config.training;
        let scalers = Scalers::fit(x, y)?;
        let arch = Architecture::mlp(x.cols(), &t.hidden, t.activation, y.cols())
            .with_hidden_dropout(self.config.rate);
        let net = Network::new(arch, Init::KaimingUniform, &mut t.rng(0, Purpose::Init))?;
        let data = scalers.scale_pair(x, y)?;
        self.fitted = Some(Fitted {
            scalers,
            net,
            inverse_tau: Vec::new(),
            trainer: None,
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
        let xs = f.scalers.scale_query(x)?;
        let t = &self.config.training;
        let samples: Vec<Table<f32>> = (0..self.config.passes)
            .into_par_iter()
            .map(|pass| {
                f.net
                    .predict_sampled(&xs, &mut t.rng(pass, Purpose::Predict))
            })
            .collect::<Result<_, _>>()?;
        let (mean, mut var) = sample_moments(&samples);
        let k = f.inverse_tau.len();
        for (i, v) in var.iter_mut().enumerate() {
            *v += f.inverse_tau[i % k];
        }
        Ok(Prediction::from_standardised(
            &f.scalers,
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
