//! What an environment looks like from outside: its coordinates, its actions, how actions are
//! admitted, when an episode ends and what it pays.

use concord_data::{ActionDim, ActionSpace};
use serde::{Deserialize, Serialize};

use crate::EnvError;
use crate::error::{ensure, ensure_positive};

/// The largest magnitude of any action value; every action dimension spans `[-1, 1]`.
pub const ACTION_LIMIT: f64 = 1.0;

/// The levels of the discrete action variant.
pub const ACTION_LEVELS: [f64; 3] = [-1.0, 0.0, 1.0];

/// Whether an environment takes any action in `[-1, 1]` or only the levels `{-1, 0, 1}`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActionKind {
    /// Any value; values outside `[-1, 1]` are clipped.
    #[default]
    Continuous,
    /// Only `-1`, `0` and `1`; other values are clipped and rounded to the nearest level.
    Discrete,
}

impl ActionKind {
    /// The value the environment executes for a requested (finite) action value.
    pub fn admit(self, value: f64) -> f64 {
        let clipped = value.clamp(-ACTION_LIMIT, ACTION_LIMIT);
        // `+ 0.0` turns -0.0 into 0.0, so that a discrete zero is written as "0", not "-0".
        match self {
            ActionKind::Continuous => clipped + 0.0,
            ActionKind::Discrete => clipped.round() + 0.0,
        }
    }

    /// The dataset-level description of one action dimension of this kind.
    pub fn action_dim(self) -> ActionDim {
        match self {
            ActionKind::Continuous => ActionDim::Continuous {
                low: -ACTION_LIMIT,
                high: ACTION_LIMIT,
            },
            ActionKind::Discrete => ActionDim::Discrete {
                levels: ACTION_LEVELS.to_vec(),
            },
        }
    }
}

/// What an episode pays: the thesis' reinforcement-learning-like reward (Table 4.3).
///
/// Every step earns `per_step`; the step that reaches the goal earns `success` on top, the
/// step that collides earns `collision` on top. A time-out earns nothing extra.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rewards {
    /// Reward of every step (SPEC: -1).
    pub per_step: f64,
    /// Added on the step that succeeds (SPEC: +100).
    pub success: f64,
    /// Added on the step that collides (SPEC: -100).
    pub collision: f64,
}

impl Default for Rewards {
    fn default() -> Self {
        Self {
            per_step: -1.0,
            success: 100.0,
            collision: -100.0,
        }
    }
}

impl Rewards {
    pub(crate) fn validate(&self, owner: &'static str) -> Result<(), EnvError> {
        for (field, value) in [
            ("rewards.per_step", self.per_step),
            ("rewards.success", self.success),
            ("rewards.collision", self.collision),
        ] {
            ensure(value.is_finite(), owner, field, || {
                format!("must be finite, got {value}")
            })?;
        }
        Ok(())
    }
}

/// One state coordinate: its name and range.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateAxis {
    /// Column name (`x`).
    pub name: String,
    /// Smallest value a running episode can have.
    pub low: f64,
    /// Largest value a running episode can have.
    pub high: f64,
}

/// One action dimension: its name and the state coordinate it moves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActionAxis {
    /// Column name (`a_x`).
    pub name: String,
    /// Index of the state coordinate this action is the velocity of.
    pub moves: usize,
}

/// How actions are admitted, how far they move the agent and how long an episode lasts.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRules {
    /// Continuous or discrete actions.
    pub action_kind: ActionKind,
    /// Distance a unit action moves its coordinate in one step.
    pub step_length: f64,
    /// Steps after which a running episode times out.
    pub max_steps: usize,
    /// What the episode pays.
    pub rewards: Rewards,
}

impl EpisodeRules {
    /// Validated rules from an environment config's fields; `owner` names the
    /// configuration in the error.
    pub(crate) fn checked(
        owner: &'static str,
        action_kind: ActionKind,
        step_length: f64,
        max_steps: usize,
        rewards: Rewards,
    ) -> Result<Self, EnvError> {
        let rules = Self {
            action_kind,
            step_length,
            max_steps,
            rewards,
        };
        rules.validate(owner)?;
        Ok(rules)
    }

    /// Checks a positive step length, at least one step and finite rewards; `owner` names
    /// the configuration in the error.
    pub(crate) fn validate(&self, owner: &'static str) -> Result<(), EnvError> {
        ensure_positive(self.step_length, owner, "step_length")?;
        ensure(self.max_steps >= 1, owner, "max_steps", || {
            "must be at least 1".into()
        })?;
        self.rewards.validate(owner)
    }
}

/// The fixed description of an environment: everything a learner, a dataset or a conflict
/// metric needs to know about it without running it.
///
/// Built once by the environment's constructor (or by [`EnvSpec::new`] for a new
/// environment) and validated there: at least one state and action, unique names, ordered
/// finite bounds, every action moving an existing coordinate, a positive step length and at
/// least one step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnvSpec {
    name: String,
    states: Vec<StateAxis>,
    actions: Vec<ActionAxis>,
    rules: EpisodeRules,
}

impl EnvSpec {
    /// A validated spec.
    pub fn new(
        name: impl Into<String>,
        states: Vec<StateAxis>,
        actions: Vec<ActionAxis>,
        rules: EpisodeRules,
    ) -> Result<Self, EnvError> {
        const OWNER: &str = "EnvSpec";
        ensure(!states.is_empty(), OWNER, "states", || {
            "must not be empty".into()
        })?;
        ensure(!actions.is_empty(), OWNER, "actions", || {
            "must not be empty".into()
        })?;
        for axis in &states {
            ensure(
                axis.low.is_finite() && axis.high.is_finite() && axis.low < axis.high,
                OWNER,
                "states",
                || {
                    format!(
                        "'{}': bounds [{}, {}] must be finite and ordered",
                        axis.name, axis.low, axis.high
                    )
                },
            )?;
        }
        for axis in &actions {
            ensure(axis.moves < states.len(), OWNER, "actions", || {
                format!(
                    "'{}' moves coordinate {}, which does not exist",
                    axis.name, axis.moves
                )
            })?;
        }
        let mut names: Vec<&str> = states
            .iter()
            .map(|s| s.name.as_str())
            .chain(actions.iter().map(|a| a.name.as_str()))
            .collect();
        names.sort_unstable();
        let repeated = names
            .windows(2)
            .find(|w| w[0] == w[1])
            .map(|w| w[0].to_owned());
        ensure(repeated.is_none(), OWNER, "names", || {
            format!("'{}' is used twice", repeated.unwrap_or_default())
        })?;
        rules.validate(OWNER)?;
        Ok(Self {
            name: name.into(),
            states,
            actions,
            rules,
        })
    }

    /// A spec whose coordinates `names` all span `[low, high]` and whose action `a_<name>`
    /// is the velocity of coordinate `<name>`: the shape of every built-in environment.
    pub(crate) fn cartesian(
        name: &'static str,
        names: &[&str],
        low: f64,
        high: f64,
        rules: EpisodeRules,
    ) -> Result<Self, EnvError> {
        let states = names
            .iter()
            .map(|&n| StateAxis {
                name: n.into(),
                low,
                high,
            })
            .collect();
        let actions = names
            .iter()
            .enumerate()
            .map(|(moves, n)| ActionAxis {
                name: format!("a_{n}"),
                moves,
            })
            .collect();
        Self::new(name, states, actions, rules)
    }

    /// The environment's name (`Obstacle2D`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Number of state coordinates.
    pub fn state_dim(&self) -> usize {
        self.states.len()
    }

    /// Number of action dimensions.
    pub fn action_dim(&self) -> usize {
        self.actions.len()
    }

    /// The state coordinates.
    pub fn states(&self) -> &[StateAxis] {
        &self.states
    }

    /// The action dimensions.
    pub fn actions(&self) -> &[ActionAxis] {
        &self.actions
    }

    /// State column names (`x`, `y`).
    pub fn state_names(&self) -> Vec<String> {
        self.states.iter().map(|s| s.name.clone()).collect()
    }

    /// Action column names (`a_x`, `a_y`).
    pub fn action_names(&self) -> Vec<String> {
        self.actions.iter().map(|a| a.name.clone()).collect()
    }

    /// For every action dimension `k`, the state coordinate it is the velocity of: what a
    /// conflict metric needs to ask whether two demonstrations move towards each other.
    pub fn velocity_map(&self) -> Vec<usize> {
        self.actions.iter().map(|a| a.moves).collect()
    }

    /// Distance a unit action moves its coordinate in one step (the natural length scale
    /// of the state space, e.g. for a conflict radius of 1.5 step lengths).
    pub fn step_length(&self) -> f64 {
        self.rules.step_length
    }

    /// Continuous or discrete actions.
    pub fn action_kind(&self) -> ActionKind {
        self.rules.action_kind
    }

    /// Steps after which a running episode times out.
    pub fn max_steps(&self) -> usize {
        self.rules.max_steps
    }

    /// What an episode pays.
    pub fn rewards(&self) -> Rewards {
        self.rules.rewards
    }

    /// Action kind, step length, step limit and rewards together.
    pub fn rules(&self) -> EpisodeRules {
        self.rules
    }

    /// The action space of datasets recorded in this environment: `[-1, 1]` per dimension,
    /// or the levels `{-1, 0, 1}`.
    pub fn action_space(&self) -> ActionSpace {
        // Both kinds describe valid dimensions (finite, ordered bounds; sorted unique
        // levels), so this cannot fail.
        ActionSpace::new(vec![
            self.rules.action_kind.action_dim();
            self.actions.len()
        ])
        .expect("the fixed action dimensions are valid")
    }

    /// The action the environment executes for `action`: clipped to `[-1, 1]` and, in the
    /// discrete variant, rounded to the nearest level.
    pub fn admit(&self, action: &[f64]) -> Result<Vec<f64>, EnvError> {
        if action.len() != self.actions.len() {
            return Err(EnvError::ActionDimension {
                env: self.name.clone(),
                expected: self.actions.len(),
                found: action.len(),
            });
        }
        action
            .iter()
            .zip(&self.actions)
            .enumerate()
            .map(|(dimension, (&value, axis))| {
                if value.is_finite() {
                    Ok(self.rules.action_kind.admit(value))
                } else {
                    Err(EnvError::NonFiniteAction {
                        env: self.name.clone(),
                        dimension,
                        name: axis.name.clone(),
                        value,
                    })
                }
            })
            .collect()
    }

    /// Checks that `state` has the right length and lies inside the bounds.
    pub fn check_state(&self, state: &[f64]) -> Result<(), EnvError> {
        if state.len() != self.states.len() {
            return Err(EnvError::StateDimension {
                env: self.name.clone(),
                expected: self.states.len(),
                found: state.len(),
            });
        }
        for (dimension, (&value, axis)) in state.iter().zip(&self.states).enumerate() {
            // Written so that NaN fails too.
            if !(value >= axis.low && value <= axis.high) {
                return Err(EnvError::StateOutOfBounds {
                    env: self.name.clone(),
                    dimension,
                    name: axis.name.clone(),
                    value,
                    low: axis.low,
                    high: axis.high,
                });
            }
        }
        Ok(())
    }

    /// Whether something made for `other` (a demonstrator, a policy) can act here: same
    /// name, coordinates, actions and action kind.
    pub fn check_compatible(&self, other: &EnvSpec) -> Result<(), EnvError> {
        let same = self.name == other.name
            && self.state_names() == other.state_names()
            && self.action_names() == other.action_names()
            && self.action_kind() == other.action_kind();
        if same {
            Ok(())
        } else {
            Err(EnvError::Mismatch {
                expected: other.name.clone(),
                expected_detail: other.summary(),
                found: self.name.clone(),
                found_detail: self.summary(),
            })
        }
    }

    fn summary(&self) -> String {
        format!(
            "states {}, actions {}, {:?}",
            self.state_names().join(","),
            self.action_names().join(","),
            self.action_kind()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rules() -> EpisodeRules {
        EpisodeRules {
            action_kind: ActionKind::Discrete,
            step_length: 0.1,
            max_steps: 5,
            rewards: Rewards::default(),
        }
    }

    fn axis(name: &str) -> StateAxis {
        StateAxis {
            name: name.into(),
            low: 0.0,
            high: 1.0,
        }
    }

    fn moves(name: &str, moves: usize) -> ActionAxis {
        ActionAxis {
            name: name.into(),
            moves,
        }
    }

    #[test]
    fn admitting_clips_and_rounds() {
        assert_eq!(ActionKind::Continuous.admit(1.7), 1.0);
        assert_eq!(ActionKind::Continuous.admit(-0.3), -0.3);
        assert_eq!(ActionKind::Discrete.admit(0.4), 0.0);
        assert_eq!(ActionKind::Discrete.admit(0.6), 1.0);
        assert_eq!(ActionKind::Discrete.admit(-5.0), -1.0);
        let zero = ActionKind::Discrete.admit(-0.2);
        assert!(zero == 0.0 && zero.is_sign_positive(), "no negative zero");
    }

    #[test]
    fn spec_validates_and_admits() {
        let spec = EnvSpec::new("t", vec![axis("x")], vec![moves("a", 0)], rules()).unwrap();
        assert_eq!(spec.admit(&[0.7]).unwrap(), vec![1.0]);
        assert!(matches!(
            spec.admit(&[0.7, 0.0]),
            Err(EnvError::ActionDimension { .. })
        ));
        let err = spec.admit(&[f64::NAN]).unwrap_err().to_string();
        assert!(err.contains("'a'") && err.contains("NaN"), "{err}");
        assert!(spec.check_state(&[0.5]).is_ok());
        assert!(spec.check_state(&[1.5]).is_err());
        assert!(spec.check_state(&[f64::NAN]).is_err());
        assert!(spec.check_state(&[0.5, 0.5]).is_err());
        assert_eq!(
            spec.action_space().dims(),
            &[ActionDim::Discrete {
                levels: vec![-1.0, 0.0, 1.0]
            }]
        );
    }

    #[test]
    fn spec_rejects_inconsistent_parts() {
        let bad_move = EnvSpec::new("t", vec![axis("x")], vec![moves("a", 1)], rules());
        assert!(bad_move.unwrap_err().to_string().contains("does not exist"));
        let twice = EnvSpec::new("t", vec![axis("x")], vec![moves("x", 0)], rules());
        assert!(twice.unwrap_err().to_string().contains("'x' is used twice"));
        let no_steps = EpisodeRules {
            max_steps: 0,
            ..rules()
        };
        assert!(EnvSpec::new("t", vec![axis("x")], vec![moves("a", 0)], no_steps).is_err());
        let flat = StateAxis {
            high: 0.0,
            ..axis("x")
        };
        assert!(EnvSpec::new("t", vec![flat], vec![moves("a", 0)], rules()).is_err());
    }

    #[test]
    fn compatibility_names_both_sides() {
        let one = EnvSpec::new("one", vec![axis("x")], vec![moves("a", 0)], rules()).unwrap();
        let two = EnvSpec::new("two", vec![axis("x")], vec![moves("a", 0)], rules()).unwrap();
        assert!(one.check_compatible(&one.clone()).is_ok());
        let err = one.check_compatible(&two).unwrap_err().to_string();
        assert!(err.contains("'two'") && err.contains("'one'"), "{err}");
    }
}
