//! Scripted demonstrators that make *equivalent action choices*: which goal, or which side
//! of the obstacle, is a free choice per trajectory, and two demonstrators that choose
//! differently disagree about the same states. That disagreement is the conflict Concord
//! measures and resolves.

use rand::RngExt;
use rand::rngs::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::error::ensure;
use crate::{ActionKind, EnvError, EnvSpec, Policy};

/// One of the two equivalent choices: the goal or the side of the obstacle.
///
/// `Left` is the negative direction of the lateral coordinate (`x`), `Right` the positive
/// one; in TwoGoal1D they are the goals at `-0.95` and `+0.95`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Towards negative `x`.
    Left,
    /// Towards positive `x`.
    Right,
}

impl Side {
    /// `-1` for `Left`, `+1` for `Right`.
    pub fn sign(self) -> f64 {
        match self {
            Side::Left => -1.0,
            Side::Right => 1.0,
        }
    }

    /// The other side.
    pub fn opposite(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

/// How a demonstrator picks its side.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SideChoice {
    /// Always the same side: conflict-free ground truth.
    Fixed(Side),
    /// A fresh draw per trajectory (and per intervention, as an HG-DAgger teacher).
    Random {
        /// Probability of `Left`; `Right` has the rest.
        left_probability: f64,
    },
}

impl Default for SideChoice {
    fn default() -> Self {
        SideChoice::Random {
            left_probability: 0.5,
        }
    }
}

/// A demonstrator's choice rule and imperfection.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DemonstratorConfig {
    /// How the side (or goal) is picked (default: random, 50/50).
    pub choice: SideChoice,
    /// Standard deviation of the Gaussian noise added to every action value before it is
    /// clipped to `[-1, 1]` (SPEC: 0.05). Continuous variant only: discrete actions are
    /// exact levels.
    pub action_noise: f64,
}

impl Default for DemonstratorConfig {
    fn default() -> Self {
        Self {
            choice: SideChoice::default(),
            action_noise: 0.05,
        }
    }
}

impl DemonstratorConfig {
    /// A noisy demonstrator that always takes `side`.
    pub fn fixed(side: Side) -> Self {
        Self {
            choice: SideChoice::Fixed(side),
            ..Self::default()
        }
    }
}

/// The noise-free controller behind a demonstrator: the action a competent, committed
/// human would give in any state for a given side.
///
/// It must answer in *every* state of the environment, not only along its own paths, since
/// HG-DAgger's simulated teacher takes over wherever the novice went.
pub trait Expert {
    /// The environment the expert was made for.
    fn spec(&self) -> &EnvSpec;

    /// The action for `state` when committed to `side`, each value in `[-1, 1]`.
    ///
    /// `state` has `spec().state_dim()` values ([`Demonstrator`] checks before asking).
    fn action(&self, state: &[f64], side: Side) -> Vec<f64>;
}

/// A scripted demonstrator: an [`Expert`], a rule for choosing its side, and action noise.
///
/// As a [`Policy`] it picks a side when a rollout begins and keeps it (the per-trajectory
/// choice). As an HG-DAgger teacher it is asked through [`Demonstrator::choose_side`] at
/// the start of each intervention and [`Demonstrator::action`] for each corrective step.
#[derive(Clone, Debug, PartialEq)]
pub struct Demonstrator<X> {
    expert: X,
    config: DemonstratorConfig,
}

impl<X: Expert> Demonstrator<X> {
    /// A demonstrator; the choice probability must be in `[0, 1]` and the noise
    /// non-negative.
    pub fn new(expert: X, config: DemonstratorConfig) -> Result<Self, EnvError> {
        const OWNER: &str = "Demonstrator";
        if let SideChoice::Random { left_probability } = config.choice {
            ensure(
                (0.0..=1.0).contains(&left_probability),
                OWNER,
                "choice.left_probability",
                || format!("must be in [0, 1], got {left_probability}"),
            )?;
        }
        let noise = config.action_noise;
        ensure(
            noise.is_finite() && noise >= 0.0,
            OWNER,
            "action_noise",
            || format!("must be a non-negative number, got {noise}"),
        )?;
        Ok(Self { expert, config })
    }

    /// The controller.
    pub fn expert(&self) -> &X {
        &self.expert
    }

    /// The choice rule and noise.
    pub fn config(&self) -> &DemonstratorConfig {
        &self.config
    }

    /// The environment the demonstrator was made for.
    pub fn spec(&self) -> &EnvSpec {
        self.expert.spec()
    }

    /// Draws a side by the configured rule (no draw for a fixed side).
    pub fn choose_side(&self, rng: &mut ChaCha8Rng) -> Side {
        match self.config.choice {
            SideChoice::Fixed(side) => side,
            SideChoice::Random { left_probability } => {
                if rng.random_bool(left_probability) {
                    Side::Left
                } else {
                    Side::Right
                }
            }
        }
    }

    /// The demonstrated action in `state` for `side`: the expert's action with noise
    /// (continuous variant), admitted as the environment would execute it.
    pub fn action(
        &self,
        state: &[f64],
        side: Side,
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<f64>, EnvError> {
        let spec = self.expert.spec();
        if state.len() != spec.state_dim() {
            return Err(EnvError::StateDimension {
                env: spec.name().to_owned(),
                expected: spec.state_dim(),
                found: state.len(),
            });
        }
        let mut action = self.expert.action(state, side);
        if spec.action_kind() == ActionKind::Continuous && self.config.action_noise > 0.0 {
            for value in &mut action {
                let z: f64 = rng.sample(StandardNormal);
                *value += self.config.action_noise * z;
            }
        }
        spec.admit(&action)
    }
}

impl<X: Expert> Policy for Demonstrator<X> {
    type Memory = Side;

    fn begin(&self, rng: &mut ChaCha8Rng) -> Side {
        self.choose_side(rng)
    }

    fn act(
        &self,
        side: &mut Side,
        state: &[f64],
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<f64>, EnvError> {
        self.action(state, *side, rng)
    }
}
