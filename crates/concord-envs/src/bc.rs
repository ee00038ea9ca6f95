//! Behavioural cloning: a multi-layer perceptron regressed onto a dataset's actions.

use concord_data::progress::Silent;
use concord_data::{ActionDim, ActionSpace, Dataset, Normaliser};
use concord_nn::{
    Activation, Architecture, FitReport, Init, Network, Optimiser, Table, TrainConfig, Trainer,
    seeded_rng,
};
use rand::rngs::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{ensure, ensure_positive};
use crate::{EnvError, Policy};

/// How [`behavioural_cloning`] trains its network.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BcConfig {
    /// Widths of the hidden layers (SPEC: two of 64).
    pub hidden: Vec<usize>,
    /// Activation of every hidden layer (SPEC: leaky relu); the output layer is linear.
    pub activation: Activation,
    /// Passes over the dataset (default 30). This is the knob that decides whether a
    /// clone of conflicting demonstrations averages them (few epochs: a smooth fit, the
    /// thesis' regime, where mixed-side agents hit the obstacle) or memorises which start
    /// went which way (many epochs); see the crate docs for measurements.
    pub epochs: usize,
    /// Rows per Adam step (default 32).
    pub batch_size: usize,
    /// Adam's step size (default 1e-3, the SPEC's Adam default).
    pub learning_rate: f64,
}

impl Default for BcConfig {
    fn default() -> Self {
        Self {
            hidden: vec![64, 64],
            activation: Activation::LeakyRelu,
            epochs: 30,
            batch_size: 32,
            learning_rate: 1e-3,
        }
    }
}

impl BcConfig {
    fn validate(&self) -> Result<(), EnvError> {
        const OWNER: &str = "BcConfig";
        ensure(self.hidden.iter().all(|&w| w > 0), OWNER, "hidden", || {
            format!("every layer needs at least one unit, got {:?}", self.hidden)
        })?;
        ensure(self.epochs > 0, OWNER, "epochs", || {
            "must be at least 1".into()
        })?;
        ensure(self.batch_size > 0, OWNER, "batch_size", || {
            "must be at least 1".into()
        })?;
        ensure_positive(self.learning_rate, OWNER, "learning_rate")
    }
}

/// A cloned policy: min-max normalised states in, the dataset's actions out.
///
/// Outputs are kept inside the dataset's action space: clipped to a continuous dimension's
/// bounds, and rounded to the nearest level of a discrete one (the thesis' discrete
/// agents). The policy is deterministic and memoryless.
#[derive(Clone, Debug, PartialEq)]
pub struct BcPolicy {
    network: Network<f32>,
    normaliser: Normaliser,
    action_space: ActionSpace,
    report: FitReport,
}

/// Trains a [`BcPolicy`] on `data` (every row one state-action pair), seeded by `seed`:
/// the same data, configuration and seed give bitwise the same network.
///
/// Trajectory ids and steps are ignored; a network's input is the state normalised to
/// `[0, 1]` per column with the bounds of `data`.
pub fn behavioural_cloning(
    data: &Dataset,
    config: &BcConfig,
    seed: u64,
) -> Result<BcPolicy, EnvError> {
    config.validate()?;
    let normaliser = Normaliser::fit(data.states())?;
    let x = to_table(&normaliser.apply(data.states())?)?;
    let y = to_table(data.actions())?;
    let arch = Architecture::mlp(
        data.state_dim(),
        &config.hidden,
        config.activation,
        data.action_dim(),
    );
    let mut network = Network::new(arch, Init::KaimingUniform, &mut seeded_rng(seed, 0))?;
    let train = TrainConfig {
        batch_size: config.batch_size,
        optimiser: Optimiser::adam(config.learning_rate),
        ..TrainConfig::default()
    };
    let mut trainer = Trainer::new(&network, train, seeded_rng(seed, 1))?;
    let report = trainer.fit(&mut network, &x, &y, config.epochs, &Silent)?;
    Ok(BcPolicy {
        network,
        normaliser,
        action_space: data.action_space().clone(),
        report,
    })
}

fn to_table(m: &concord_data::Matrix) -> Result<Table<f32>, EnvError> {
    // Narrowing to the networks' f32 precision (SPEC §4) is the point of the cast.
    let values = m.as_slice().iter().map(|&v| v as f32).collect();
    Ok(Table::new(m.rows(), m.cols(), values)?)
}

impl BcPolicy {
    /// The trained network (inputs: normalised states).
    pub fn network(&self) -> &Network<f32> {
        &self.network
    }

    /// The state normalisation fitted on the training data.
    pub fn normaliser(&self) -> &Normaliser {
        &self.normaliser
    }

    /// The action space outputs are kept inside.
    pub fn action_space(&self) -> &ActionSpace {
        &self.action_space
    }

    /// How training went (final training loss, epochs).
    pub fn fit_report(&self) -> &FitReport {
        &self.report
    }

    /// The action for `state`: the network's output, clipped to each continuous
    /// dimension's bounds or rounded to the nearest discrete level.
    pub fn predict(&self, state: &[f64]) -> Result<Vec<f64>, EnvError> {
        if state.len() != self.normaliser.cols() {
            return Err(EnvError::Policy(format!(
                "the cloned policy takes {} state value(s), got {}",
                self.normaliser.cols(),
                state.len()
            )));
        }
        let input = state
            .iter()
            .enumerate()
            .map(|(j, &v)| self.normaliser.forward(j, v) as f32)
            .collect();
        let output = self.network.predict(&Table::new(1, state.len(), input)?)?;
        Ok(output
            .row(0)
            .iter()
            .zip(self.action_space.dims())
            .map(|(&v, dim)| snap(f64::from(v), dim))
            .collect())
    }
}

/// `value` inside `dim`: the nearest level (ties to the lower), or clipped to the bounds.
fn snap(value: f64, dim: &ActionDim) -> f64 {
    match dim {
        ActionDim::Discrete { levels } => levels
            .iter()
            .copied()
            .min_by(|a, b| (a - value).abs().total_cmp(&(b - value).abs()))
            // A discrete dimension always has at least one level (ActionSpace validates).
            .expect("a discrete dimension has levels"),
        ActionDim::Continuous { low, high } => value.clamp(*low, *high),
    }
}

impl Policy for BcPolicy {
    type Memory = ();

    fn begin(&self, _rng: &mut ChaCha8Rng) {}

    fn act(&self, _: &mut (), state: &[f64], _rng: &mut ChaCha8Rng) -> Result<Vec<f64>, EnvError> {
        self.predict(state)
    }
}

#[cfg(test)]
mod tests {
    use concord_data::Matrix;

    use super::*;

    fn line(discrete: bool) -> Dataset {
        let xs: Vec<f64> = (0..40).map(|i| f64::from(i) / 39.0).collect();
        let acts: Vec<f64> = xs
            .iter()
            .map(|&x| if x < 0.5 { -1.0 } else { 1.0 })
            .collect();
        let dim = if discrete {
            ActionDim::discrete([-1.0, 0.0, 1.0]).unwrap()
        } else {
            ActionDim::continuous(-1.0, 1.0).unwrap()
        };
        Dataset::builder(
            Matrix::new(40, 1, xs).unwrap(),
            Matrix::new(40, 1, acts).unwrap(),
        )
        .action_space(ActionSpace::new(vec![dim]).unwrap())
        .build()
        .unwrap()
    }

    #[test]
    fn snapping_rounds_to_levels_and_clips_to_bounds() {
        let levels = ActionDim::discrete([-1.0, 0.0, 1.0]).unwrap();
        assert_eq!(snap(0.4, &levels), 0.0);
        assert_eq!(snap(0.6, &levels), 1.0);
        assert_eq!(snap(-3.0, &levels), -1.0);
        let range = ActionDim::continuous(-1.0, 1.0).unwrap();
        assert_eq!(snap(1.3, &range), 1.0);
        assert_eq!(snap(-0.2, &range), -0.2);
    }

    #[test]
    fn clones_a_step_function_and_rounds_discrete_outputs() {
        let config = BcConfig {
            epochs: 400,
            ..BcConfig::default()
        };
        let policy = behavioural_cloning(&line(true), &config, 3).unwrap();
        assert_eq!(policy.predict(&[0.1]).unwrap(), vec![-1.0]);
        assert_eq!(policy.predict(&[0.9]).unwrap(), vec![1.0]);
        let continuous = behavioural_cloning(&line(false), &config, 3).unwrap();
        let near_one = continuous.predict(&[0.95]).unwrap()[0];
        assert!(near_one > 0.8 && near_one <= 1.0, "{near_one}");
        let loss = continuous.fit_report().train_loss;
        assert!(loss < 0.1, "{loss}");
    }

    #[test]
    fn training_is_seeded() {
        let config = BcConfig {
            epochs: 20,
            ..BcConfig::default()
        };
        let a = behavioural_cloning(&line(false), &config, 5).unwrap();
        let b = behavioural_cloning(&line(false), &config, 5).unwrap();
        let c = behavioural_cloning(&line(false), &config, 6).unwrap();
        assert_eq!(a, b);
        assert_ne!(a.network().params(), c.network().params());
    }

    #[test]
    fn rejects_bad_configs_and_states() {
        let zero = BcConfig {
            epochs: 0,
            ..BcConfig::default()
        };
        let err = behavioural_cloning(&line(false), &zero, 1)
            .unwrap_err()
            .to_string();
        assert!(err.contains("epochs"), "{err}");
        let policy = behavioural_cloning(
            &line(false),
            &BcConfig {
                epochs: 1,
                ..BcConfig::default()
            },
            1,
        )
        .unwrap();
        assert!(matches!(
            policy.predict(&[0.1, 0.2]),
            Err(EnvError::Policy(_))
        ));
    }
}
