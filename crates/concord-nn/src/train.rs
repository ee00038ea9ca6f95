//! Mini-batch training: shuffling, optimiser steps, penalties, freezing, early stopping.

use std::ops::Range;

use concord_data::progress::Progress;
use rand::rngs::ChaCha8Rng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::engine::{self, BackwardPlan, Workspace};
use crate::{
    Architecture, Loss, Network, NnError, Optimiser, OptimiserState, ParamGroup, Penalty, Scalar,
    Table,
};

/// Hold out part of the training rows and stop when their loss stops improving; the
/// parameters of the best validation epoch are restored at the end.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EarlyStopping {
    /// Fraction of the rows held out for validation (at least one row is held out).
    pub validation_fraction: f64,
    /// Epochs without improvement before training stops.
    pub patience: usize,
    /// Smallest decrease of the validation loss that counts as an improvement.
    pub min_delta: f64,
}

impl Default for EarlyStopping {
    /// 10% held out, patience 20 epochs, any decrease counts.
    fn default() -> Self {
        Self {
            validation_fraction: 0.1,
            patience: 20,
            min_delta: 0.0,
        }
    }
}

/// How a [`Trainer`] trains.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Rows per mini-batch (the last batch of an epoch may be smaller).
    pub batch_size: usize,
    /// The optimiser.
    pub optimiser: Optimiser,
    /// The training criterion.
    pub loss: Loss,
    /// Parameter groups left unchanged (for example the mean head in a split network's
    /// second stage).
    pub frozen: Vec<ParamGroup>,
    /// Optional validation split with early stopping.
    pub early_stopping: Option<EarlyStopping>,
}

impl Default for TrainConfig {
    /// Batches of 64, Adam 1e-3, MSE, nothing frozen, no early stopping.
    fn default() -> Self {
        Self {
            batch_size: 64,
            optimiser: Optimiser::default(),
            loss: Loss::Mse,
            frozen: Vec::new(),
            early_stopping: None,
        }
    }
}

/// What one call of [`Trainer::fit`] did.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// Epochs run (fewer than asked when stopped early).
    pub epochs: usize,
    /// Optimiser steps taken by this trainer so far, over all calls.
    pub total_steps: u64,
    /// Mean data loss over the last epoch's batches plus the penalty.
    pub train_loss: f64,
    /// Best validation loss, with early stopping.
    pub validation_loss: Option<f64>,
    /// Whether early stopping ended training.
    pub stopped_early: bool,
}

/// Trains one network: owns the optimiser state, the seeded RNG that shuffles batches and
/// draws dropout masks, and every buffer a step needs, so repeated [`Trainer::fit`] calls
/// continue training (warm start) without allocating per step.
///
/// Same network, data, configuration and RNG state give bitwise the same weights.
pub struct Trainer<T: Scalar = f32> {
    config: TrainConfig,
    arch: Architecture,
    state: OptimiserState<T>,
    penalty: Option<Penalty<T>>,
    rng: ChaCha8Rng,
    ws: Workspace<T>,
    plan: BackwardPlan,
    trainable: Vec<bool>,
    ranges: Vec<Range<usize>>,
    grads: Vec<T>,
    batch_x: Vec<T>,
    batch_y: Vec<T>,
    order: Vec<usize>,
    best: Vec<T>,
}

impl<T: Scalar> Trainer<T> {
    /// A trainer for `net` (and networks of the same architecture) drawing randomness from
    /// `rng`.
    pub fn new(net: &Network<T>, config: TrainConfig, rng: ChaCha8Rng) -> Result<Self, NnError> {
        config.optimiser.validate()?;
        if config.batch_size == 0 {
            return Err(NnError::Config("batch size must be positive".into()));
        }
        if let Some(es) = &config.early_stopping
            && !(es.validation_fraction > 0.0
                && es.validation_fraction < 1.0
                && es.min_delta >= 0.0)
        {
            return Err(NnError::Config(format!(
                "early stopping needs a validation fraction in (0, 1) and min_delta >= 0, got {es:?}"
            )));
        }
        let heads = net.architecture().heads.len();
        if let Some(g) = config
            .frozen
            .iter()
            .find(|g| matches!(g, ParamGroup::Head(h) if *h >= heads))
        {
            return Err(NnError::Config(format!(
                "cannot freeze {g:?}: the network has {heads} heads"
            )));
        }
        let frozen: Vec<bool> = net
            .layers()
            .iter()
            .map(|l| config.frozen.contains(&l.group))
            .collect();
        if frozen.iter().all(|&f| f) {
            return Err(NnError::Config("every layer is frozen".into()));
        }
        let plan = BackwardPlan::new(net, &frozen);
        let ranges = net
            .layers()
            .iter()
            .zip(&frozen)
            .filter(|(_, f)| !**f)
            .map(|(l, _)| l.params())
            .collect();
        Ok(Self {
            arch: net.architecture().clone(),
            state: OptimiserState::new(net.params().len()),
            penalty: None,
            rng,
            ws: Workspace::new(net, config.batch_size),
            trainable: frozen.iter().map(|f| !f).collect(),
            plan,
            ranges,
            grads: vec![T::ZERO; net.params().len()],
            batch_x: vec![T::ZERO; config.batch_size * net.inputs()],
            batch_y: Vec::new(),
            order: Vec::new(),
            best: Vec::new(),
            config,
        })
    }

    /// Adds `penalty` to the loss of every later step.
    pub fn set_penalty(&mut self, penalty: Penalty<T>, net: &Network<T>) -> Result<(), NnError> {
        penalty.check(net)?;
        self.penalty = Some(penalty);
        Ok(())
    }

    /// The configuration.
    pub fn config(&self) -> &TrainConfig {
        &self.config
    }

    /// Optimiser steps taken so far.
    pub fn steps(&self) -> u64 {
        self.state.steps()
    }

    /// Trains `net` on `(x, y)` for `epochs` epochs (fewer with early stopping), advancing
    /// `progress` by one per epoch. Continues from the current weights and optimiser state.
    pub fn fit(
        &mut self,
        net: &mut Network<T>,
        x: &Table<T>,
        y: &Table<T>,
        epochs: usize,
        progress: &dyn Progress,
    ) -> Result<FitReport, NnError> {
        self.fit_budget(net, x, y, epochs, usize::MAX, progress)
    }

    /// Trains `net` on `(x, y)` for exactly `steps` optimiser steps (fewer with early
    /// stopping): whole shuffled epochs, the last one cut short, so the work does not grow
    /// with the number of rows. Advances `progress` by one per epoch, partial ones included
    /// (see [`Trainer::epochs_for_steps`]). Continues from the current weights and optimiser
    /// state.
    pub fn fit_steps(
        &mut self,
        net: &mut Network<T>,
        x: &Table<T>,
        y: &Table<T>,
        steps: usize,
        progress: &dyn Progress,
    ) -> Result<FitReport, NnError> {
        let epochs = self.epochs_for_steps(steps, x.rows());
        self.fit_budget(net, x, y, epochs, steps, progress)
    }

    /// The epochs, the last possibly partial, that [`Trainer::fit_steps`] runs for `steps`
    /// steps on `rows` rows (ignoring early stopping's held-out rows, which only shorten
    /// epochs).
    pub fn epochs_for_steps(&self, steps: usize, rows: usize) -> usize {
        steps.div_ceil(rows.div_ceil(self.config.batch_size).max(1))
    }

    fn fit_budget(
        &mut self,
        net: &mut Network<T>,
        x: &Table<T>,
        y: &Table<T>,
        epochs: usize,
        max_steps: usize,
        progress: &dyn Progress,
    ) -> Result<FitReport, NnError> {
        self.check(net, x, y)?;
        let n = x.rows();
        let mut order = std::mem::take(&mut self.order);
        order.clear();
        order.extend(0..n);
        let held_out = match self.config.early_stopping {
            Some(es) if n >= 2 => {
                order.shuffle(&mut self.rng);
                ((n as f64 * es.validation_fraction).round() as usize).clamp(1, n - 1)
            }
            _ => 0,
        };
        let (validation, train) = order.split_at_mut(held_out);
        let result = self.run_epochs(
            net,
            (x, y),
            train,
            validation,
            (epochs, max_steps),
            progress,
        );
        self.order = order;
        result
    }

    fn check(&self, net: &Network<T>, x: &Table<T>, y: &Table<T>) -> Result<(), NnError> {
        if net.architecture() != &self.arch {
            return Err(NnError::Shape(
                "the trainer was built for a different architecture".into(),
            ));
        }
        net.check_inputs(x)?;
        self.config.loss.check(net.outputs(), y)?;
        if x.rows() != y.rows() || x.rows() == 0 {
            return Err(NnError::Shape(format!(
                "{} input rows and {} target rows: need the same, and at least one",
                x.rows(),
                y.rows()
            )));
        }
        Ok(())
    }

    fn run_epochs(
        &mut self,
        net: &mut Network<T>,
        (x, y): (&Table<T>, &Table<T>),
        train: &mut [usize],
        validation: &[usize],
        (epochs, max_steps): (usize, usize),
        progress: &dyn Progress,
    ) -> Result<FitReport, NnError> {
        let early = self
            .config
            .early_stopping
            .filter(|_| !validation.is_empty());
        self.batch_y
            .resize(self.config.batch_size * y.cols(), T::ZERO);
        let mut best_loss = f64::INFINITY;
        let mut since_best = 0;
        // A previous call's best weights must never be restored into this one.
        self.best.clear();
        let mut report = FitReport {
            epochs: 0,
            total_steps: self.steps(),
            train_loss: f64::NAN,
            validation_loss: None,
            stopped_early: false,
        };
        let mut steps_left = max_steps;
        for epoch in 0..epochs {
            if steps_left == 0 {
                break;
            }
            let (loss, steps) = self.train_epoch(net, x, y, train, steps_left)?;
            steps_left -= steps;
            report.train_loss = loss;
            report.epochs = epoch + 1;
            progress.advance(1);
            let Some(es) = early else { continue };
            let loss = self.mean_loss(net, x, y, validation);
            if loss < best_loss - es.min_delta {
                best_loss = loss;
                since_best = 0;
                self.best.clear();
                self.best.extend_from_slice(net.params());
            } else {
                since_best += 1;
                if since_best >= es.patience {
                    report.stopped_early = true;
                    break;
                }
            }
        }
        if early.is_some() && !self.best.is_empty() {
            net.params_mut().copy_from_slice(&self.best);
            report.validation_loss = Some(best_loss);
        }
        report.total_steps = self.steps();
        Ok(report)
    }

    /// One shuffled pass over `train`, cut after `max_steps` batches: the mean loss over the
    /// rows it saw (plus the penalty) and the steps it took.
    fn train_epoch(
        &mut self,
        net: &mut Network<T>,
        x: &Table<T>,
        y: &Table<T>,
        train: &mut [usize],
        max_steps: usize,
    ) -> Result<(f64, usize), NnError> {
        train.shuffle(&mut self.rng);
        let n_train = train.len();
        let (mut sum, mut seen, mut steps) = (0.0, 0usize, 0usize);
        let mut penalty_value = 0.0;
        for batch in train.chunks(self.config.batch_size).take(max_steps) {
            let rows = batch.len();
            gather(x, batch, &mut self.batch_x);
            gather(y, batch, &mut self.batch_y);
            let loss = engine::loss_and_gradient(
                net,
                &mut self.ws,
                &self.plan,
                (
                    &self.batch_x[..rows * x.cols()],
                    &self.batch_y[..rows * y.cols()],
                    rows,
                ),
                self.config.loss,
                Some(&mut self.rng),
                &mut self.grads,
            );
            if let Some(p) = &self.penalty {
                penalty_value = p.accumulate(net, n_train, &self.trainable, &mut self.grads);
            }
            if !loss.is_finite() {
                return Err(NnError::NonFinite(format!(
                    "training loss diverged after {} steps",
                    self.steps()
                )));
            }
            sum += loss * rows as f64;
            seen += rows;
            steps += 1;
            self.state.update(
                &self.config.optimiser,
                net.params_mut(),
                &self.grads,
                &self.ranges,
            );
        }
        Ok((sum / seen.max(1) as f64 + penalty_value, steps))
    }

    /// Mean loss over `rows` of `(x, y)` without dropout.
    fn mean_loss(&mut self, net: &Network<T>, x: &Table<T>, y: &Table<T>, rows: &[usize]) -> f64 {
        let mut sum = 0.0;
        for batch in rows.chunks(self.ws.capacity()) {
            let n = batch.len();
            gather(x, batch, &mut self.batch_x);
            gather(y, batch, &mut self.batch_y);
            engine::forward(net, &mut self.ws, &self.batch_x[..n * x.cols()], n, None);
            let out = &self.ws.output()[..n * net.outputs()];
            sum +=
                self.config
                    .loss
                    .evaluate(out, net.outputs(), &self.batch_y[..n * y.cols()], None)
                    * n as f64;
        }
        sum / rows.len() as f64
    }
}

/// Copies the rows `indices` of `table` into the front of `buf`.
fn gather<T: Scalar>(table: &Table<T>, indices: &[usize], buf: &mut [T]) {
    let cols = table.cols();
    for (dst, &i) in buf.chunks_exact_mut(cols).zip(indices) {
        dst.copy_from_slice(table.row(i));
    }
}
