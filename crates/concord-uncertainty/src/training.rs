//! What every estimator shares: the network and training settings, the scalers, and the
//! train-or-continue step that makes warm starts work.

use concord_data::Matrix;
use concord_data::progress::Progress;
use concord_nn::{
    Activation, EarlyStopping, FitReport, Loss, Network, Optimiser, ParamGroup, Penalty, Table,
    TrainConfig, Trainer, seeded_rng,
};
use rand::rngs::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::UncertaintyError;
use crate::scaling::{Standardiser, check_finite, check_pair};

/// Network shape and training schedule, shared by every estimator.
///
/// Defaults follow the thesis' finding (two hidden layers, leaky relu, Adam) with widths
/// and schedules measured to make its claims hold on Concord's test data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Training {
    /// Hidden layer widths (per branch for the split network). Default `[64, 64]`.
    pub hidden: Vec<usize>,
    /// Hidden activation. Default leaky relu.
    pub activation: Activation,
    /// Epochs of a full fit (per stage for the split network). Default 500.
    pub epochs: usize,
    /// A full fit runs at least this many optimiser steps, so a 20-row dataset (one batch
    /// per epoch) still converges. Default 4000.
    pub min_steps: usize,
    /// A full fit runs at most this many optimiser steps (per stage), so its cost stops
    /// growing with the rows once `epochs` epochs would take more: at the defaults, beyond
    /// 2,560 rows (20,000 steps of 64 rows are 1.28 million samples, 43 passes over 30,000
    /// rows, 4.3 over 300,000). `usize::MAX` trains whole epochs at any size. Default 20,000.
    #[serde(default = "default_max_steps")]
    pub max_steps: usize,
    /// Epochs of a warm-start [`update`](crate::UncertaintyEstimator::update) (per stage).
    /// Default 50.
    pub warm_epochs: usize,
    /// A warm start runs at most this many optimiser steps (per stage), so a pass of the
    /// iterative mode costs the same on a large aggregate as on a small one. Default 2,000
    /// (50 epochs of up to 2,560 rows).
    #[serde(default = "default_warm_max_steps")]
    pub warm_max_steps: usize,
    /// Mini-batch size. Default 64.
    pub batch_size: usize,
    /// Adam learning rate. Default `1e-3`.
    pub learning_rate: f64,
    /// Optional validation split with early stopping. Default off: conflict detection
    /// queries the training rows themselves.
    pub early_stopping: Option<EarlyStopping>,
    /// Seed of every random draw (initialisation, batches, dropout, bootstrap).
    pub seed: u64,
}

impl Default for Training {
    fn default() -> Self {
        Self {
            hidden: vec![64, 64],
            activation: Activation::LeakyRelu,
            epochs: 500,
            min_steps: 4000,
            max_steps: default_max_steps(),
            warm_epochs: 50,
            warm_max_steps: default_warm_max_steps(),
            batch_size: 64,
            learning_rate: 1e-3,
            early_stopping: None,
            seed: 0,
        }
    }
}

fn default_max_steps() -> usize {
    20_000
}

fn default_warm_max_steps() -> usize {
    2_000
}

/// A full fit from fresh weights, or a warm start from the current ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Phase {
    Full,
    Warm,
}

impl Training {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), UncertaintyError> {
        if self.hidden.contains(&0) {
            return Err(UncertaintyError::Config(
                "a hidden layer has zero units".into(),
            ));
        }
        if self.batch_size == 0 {
            return Err(UncertaintyError::Config(
                "batch size must be positive".into(),
            ));
        }
        Optimiser::adam(self.learning_rate).validate()?;
        Ok(())
    }

    /// Optimiser steps one stage runs on `rows` training rows: whole epochs (`epochs`, or
    /// enough to reach `min_steps`; `warm_epochs` for a warm start) unless they exceed the
    /// phase's cap, which then ends the last epoch early.
    pub(crate) fn steps_for(&self, phase: Phase, rows: usize) -> usize {
        let steps_per_epoch = rows.div_ceil(self.batch_size).max(1);
        match phase {
            Phase::Full => self
                .epochs
                .max(self.min_steps.div_ceil(steps_per_epoch))
                .saturating_mul(steps_per_epoch)
                .min(self.max_steps),
            Phase::Warm => self
                .warm_epochs
                .saturating_mul(steps_per_epoch)
                .min(self.warm_max_steps),
        }
    }

    /// The epochs (the last possibly partial) of [`Training::steps_for`]: a stage's
    /// progress total.
    pub(crate) fn epochs_for(&self, phase: Phase, rows: usize) -> usize {
        self.steps_for(phase, rows)
            .div_ceil(rows.div_ceil(self.batch_size).max(1))
    }

    /// The trainer configuration of one stage.
    pub(crate) fn config(&self, loss: Loss, frozen: Vec<ParamGroup>) -> TrainConfig {
        TrainConfig {
            batch_size: self.batch_size,
            optimiser: Optimiser::adam(self.learning_rate),
            loss,
            frozen,
            early_stopping: self.early_stopping,
        }
    }

    /// The RNG for `purpose` of ensemble member (or pass) `index`.
    pub(crate) fn rng(&self, index: usize, purpose: Purpose) -> ChaCha8Rng {
        self.round_rng(index, purpose, 0)
    }

    /// The RNG for `purpose` of member `index` in warm-start round `round` (0 for the full
    /// fit): the round occupies the stream's high 32 bits, so rounds never share a stream.
    pub(crate) fn round_rng(&self, index: usize, purpose: Purpose, round: u32) -> ChaCha8Rng {
        let stream = (u64::from(round) << 32) | (index as u64 * Purpose::COUNT + purpose as u64);
        seeded_rng(self.seed, stream)
    }
}

/// What a random stream is for; each member/pass gets one stream per purpose.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Purpose {
    Init = 0,
    Train = 1,
    Bootstrap = 2,
    Predict = 3,
}

impl Purpose {
    const COUNT: u64 = 4;
}

/// The scalers of inputs and targets, fitted at the last full fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct Scalers {
    pub x: Standardiser,
    pub y: Standardiser,
}

/// The standardised data a warm start continues on, or `None` when it must be a full fit
/// (nothing fitted yet, or the data's widths changed).
pub(crate) fn warm_data(
    scalers: Option<&Scalers>,
    x: &Matrix,
    y: &Matrix,
) -> Result<Option<Scaled>, UncertaintyError> {
    match scalers {
        Some(s) if s.fits(x, y) => s.scale_pair(x, y).map(Some),
        _ => Ok(None),
    }
}

/// Standardised training data.
pub(crate) struct Scaled {
    pub x: Table<f32>,
    pub y: Table<f32>,
}

impl Scalers {
    pub fn fit(x: &Matrix, y: &Matrix) -> Result<Self, UncertaintyError> {
        check_pair(x, y)?;
        Ok(Self {
            x: Standardiser::fit(x),
            y: Standardiser::fit(y),
        })
    }

    /// Whether data of these widths can continue this fit.
    pub fn fits(&self, x: &Matrix, y: &Matrix) -> bool {
        x.cols() == self.x.cols() && y.cols() == self.y.cols()
    }

    pub fn scale_pair(&self, x: &Matrix, y: &Matrix) -> Result<Scaled, UncertaintyError> {
        check_pair(x, y)?;
        Ok(Scaled {
            x: self.x.apply(x),
            y: self.y.apply(y),
        })
    }

    /// Standardised query inputs.
    pub fn scale_query(&self, x: &Matrix) -> Result<Table<f32>, UncertaintyError> {
        if x.cols() != self.x.cols() {
            return Err(UncertaintyError::Shape(format!(
                "the estimator was fitted on {} input columns, the query has {}",
                self.x.cols(),
                x.cols()
            )));
        }
        check_finite(x, "inputs")?;
        Ok(self.x.apply(x))
    }

    /// Target column scales: a variance in standardised units times `scale^2` is in
    /// original units.
    pub fn y_scale(&self) -> &[f64] {
        self.y.scale()
    }
}

/// One training stage of one network: continues `slot`'s trainer (warm start) or creates
/// it (with `penalty`, drawing from `rng`) when there is none.
#[allow(clippy::too_many_arguments)]
pub(crate) fn train_stage(
    net: &mut Network<f32>,
    slot: &mut Option<Trainer<f32>>,
    config: impl FnOnce() -> TrainConfig,
    rng: impl FnOnce() -> ChaCha8Rng,
    penalty: Option<&Penalty<f32>>,
    data: &Scaled,
    steps: usize,
    progress: &dyn Progress,
) -> Result<FitReport, UncertaintyError> {
    let trainer = match slot {
        Some(t) => t,
        None => {
            let mut t = Trainer::new(net, config(), rng())?;
            if let Some(p) = penalty {
                t.set_penalty(p.clone(), net)?;
            }
            slot.insert(t)
        }
    };
    Ok(trainer.fit_steps(net, &data.x, &data.y, steps, progress)?)
}

/// Per-cell mean and population variance over samples `(row-major tables of equal shape)`,
/// reduced serially in sample order so the result does not depend on how the samples were
/// computed in parallel. Returns `(mean, variance)` in standardised units, as `f64`.
pub(crate) fn sample_moments(samples: &[Table<f32>]) -> (Vec<f64>, Vec<f64>) {
    let len = samples.first().map_or(0, |s| s.as_slice().len());
    let m = samples.len().max(1) as f64;
    let mut mean = vec![0.0; len];
    for s in samples {
        for (acc, &v) in mean.iter_mut().zip(s.as_slice()) {
            *acc += f64::from(v);
        }
    }
    mean.iter_mut().for_each(|v| *v /= m);
    let mut var = vec![0.0; len];
    for s in samples {
        for ((acc, &v), &mu) in var.iter_mut().zip(s.as_slice()).zip(&mean) {
            let d = f64::from(v) - mu;
            *acc += d * d;
        }
    }
    var.iter_mut().for_each(|v| *v /= m);
    (mean, var)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    #[test]
    fn a_full_fit_runs_at_least_min_steps_and_a_warm_start_warm_epochs() {
        let t = Training {
            epochs: 10,
            min_steps: 100,
            warm_epochs: 3,
            batch_size: 8,
            ..Training::default()
        };
        // 20 rows in batches of 8: 3 steps per epoch, so 34 epochs reach 100 steps.
        assert_eq!(t.epochs_for(Phase::Full, 20), 34);
        assert_eq!(t.steps_for(Phase::Full, 20), 102);
        assert_eq!(t.epochs_for(Phase::Full, 8000), 10);
        assert_eq!(t.epochs_for(Phase::Warm, 20), 3);
    }

    #[test]
    fn the_step_budget_stops_growing_with_the_rows() {
        let t = Training::default();
        // Below the cap: whole epochs, as without one (500 epochs of 32 batches).
        assert_eq!(t.steps_for(Phase::Full, 2_000), 16_000);
        assert_eq!(t.steps_for(Phase::Warm, 2_000), 1_600);
        for rows in [30_000, 300_000, 3_000_000] {
            assert_eq!(t.steps_for(Phase::Full, rows), t.max_steps);
            assert_eq!(t.steps_for(Phase::Warm, rows), t.warm_max_steps);
        }
        // 300,000 rows are 4,688 batches: 20,000 steps end in the fifth epoch.
        assert_eq!(t.epochs_for(Phase::Full, 300_000), 5);
        let unbounded = Training {
            max_steps: usize::MAX,
            ..Training::default()
        };
        assert_eq!(unbounded.steps_for(Phase::Full, 300_000), 500 * 4_688);
    }

    #[test]
    fn streams_differ_by_member_purpose_and_round() {
        let t = Training::default();
        let first = |mut r: ChaCha8Rng| r.random::<u64>();
        let draws = [
            first(t.rng(0, Purpose::Init)),
            first(t.rng(1, Purpose::Init)),
            first(t.rng(0, Purpose::Train)),
            first(t.round_rng(0, Purpose::Init, 1)),
        ];
        for i in 0..draws.len() {
            for j in i + 1..draws.len() {
                assert_ne!(draws[i], draws[j], "{i} vs {j}");
            }
        }
        assert_eq!(
            first(t.rng(2, Purpose::Bootstrap)),
            first(t.round_rng(2, Purpose::Bootstrap, 0))
        );
    }

    #[test]
    fn sample_moments_are_the_mean_and_population_variance() {
        let samples: Vec<Table<f32>> = [[1.0, 4.0], [3.0, 4.0]]
            .iter()
            .map(|r| Table::new(1, 2, r.to_vec()).unwrap())
            .collect();
        assert_eq!(sample_moments(&samples), (vec![2.0, 4.0], vec![1.0, 0.0]));
    }
}
