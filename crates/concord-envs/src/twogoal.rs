//! TwoGoal1D (thesis Fig. 3.1): an agent on a line between two equally good goals.

use rand::rngs::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::env::uniform;
use crate::error::ensure;
use crate::{
    ActionKind, Demonstrator, DemonstratorConfig, Env, EnvError, EnvSpec, EpisodeRules, Event,
    Expert, Rewards, Side, Transition,
};

/// The constants of [`TwoGoal1D`]; `Default` gives the SPEC values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TwoGoal1DConfig {
    /// The line is `x` in `[-half_length, half_length]` (SPEC: 1).
    pub half_length: f64,
    /// Starts are uniform in `[-start_half_width, start_half_width]` (SPEC: 0.25).
    pub start_half_width: f64,
    /// Success once `|x| >= goal_distance`: the goals are at `±goal_distance` (SPEC: 0.95).
    pub goal_distance: f64,
    /// `x += step_length * a` (SPEC: 0.05).
    pub step_length: f64,
    /// Steps before a time-out (SPEC: 100).
    pub max_steps: usize,
    /// Continuous or discrete actions.
    pub action_kind: ActionKind,
    /// What an episode pays.
    pub rewards: Rewards,
}

impl Default for TwoGoal1DConfig {
    fn default() -> Self {
        Self {
            half_length: 1.0,
            start_half_width: 0.25,
            goal_distance: 0.95,
            step_length: 0.05,
            max_steps: 100,
            action_kind: ActionKind::Continuous,
            rewards: Rewards::default(),
        }
    }
}

/// The one-dimensional two-goal world: state `x`, action `a_x` (the velocity of `x`).
///
/// The agent starts near the middle and must reach either end; which end is the
/// equivalent choice. There is nothing to collide with: the line's ends lie beyond the
/// goals, and a move past an end stops there.
#[derive(Clone, Debug, PartialEq)]
pub struct TwoGoal1D {
    config: TwoGoal1DConfig,
    spec: EnvSpec,
}

impl TwoGoal1D {
    const NAME: &'static str = "TwoGoal1D";

    /// The environment; the start interval must lie strictly inside the goals, which lie on
    /// the line.
    pub fn new(config: TwoGoal1DConfig) -> Result<Self, EnvError> {
        let rules = EpisodeRules::checked(
            Self::NAME,
            config.action_kind,
            config.step_length,
            config.max_steps,
            config.rewards,
        )?;
        let TwoGoal1DConfig {
            half_length,
            start_half_width,
            goal_distance,
            ..
        } = config;
        ensure(
            start_half_width >= 0.0 && start_half_width < goal_distance,
            Self::NAME,
            "start_half_width",
            || format!("must be in [0, goal_distance = {goal_distance}), got {start_half_width}"),
        )?;
        ensure(
            goal_distance.is_finite() && goal_distance <= half_length,
            Self::NAME,
            "goal_distance",
            || {
                format!(
                    "must be finite and at most half_length = {half_length}, got {goal_distance}"
                )
            },
        )?;
        let spec = EnvSpec::cartesian(Self::NAME, &["x"], -half_length, half_length, rules)?;
        Ok(Self { config, spec })
    }

    /// The constants.
    pub fn config(&self) -> &TwoGoal1DConfig {
        &self.config
    }

    /// A demonstrator that runs at full speed to the goal it chose.
    pub fn demonstrator(
        &self,
        config: DemonstratorConfig,
    ) -> Result<Demonstrator<TwoGoalExpert>, EnvError> {
        Demonstrator::new(
            TwoGoalExpert {
                spec: self.spec.clone(),
            },
            config,
        )
    }
}

impl Env for TwoGoal1D {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn sample_start(&self, rng: &mut ChaCha8Rng) -> Vec<f64> {
        let w = self.config.start_half_width;
        vec![uniform(rng, -w, w)]
    }

    fn transition(&self, state: &[f64], action: &[f64]) -> Transition {
        let h = self.config.half_length;
        let x = (state[0] + self.config.step_length * action[0]).clamp(-h, h);
        let event = if x.abs() >= self.config.goal_distance {
            Event::Reached
        } else {
            Event::Moved
        };
        Transition {
            state: vec![x],
            event,
        }
    }
}

/// The TwoGoal1D expert: full speed towards the chosen goal (`Left` is `-x`).
#[derive(Clone, Debug, PartialEq)]
pub struct TwoGoalExpert {
    spec: EnvSpec,
}

impl Expert for TwoGoalExpert {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn action(&self, _state: &[f64], side: Side) -> Vec<f64> {
        vec![side.sign()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Outcome;

    fn env() -> TwoGoal1D {
        TwoGoal1D::new(TwoGoal1DConfig::default()).unwrap()
    }

    #[test]
    fn moves_by_the_step_length_and_clips_actions() {
        let env = env();
        let mut ep = env.reset_to(&[0.1]).unwrap();
        let step = ep.step(&[0.5]).unwrap();
        assert!((step.state[0] - 0.125).abs() < 1e-12);
        let step = ep.step(&[-7.0]).unwrap();
        assert_eq!(step.info.action, vec![-1.0]);
        assert!((step.state[0] - 0.075).abs() < 1e-12);
        assert_eq!((step.reward, step.done), (-1.0, false));
    }

    #[test]
    fn reaching_either_goal_succeeds_and_pays() {
        let env = env();
        for (start, a) in [(0.92, 1.0), (-0.92, -1.0)] {
            let mut ep = env.reset_to(&[start]).unwrap();
            let step = ep.step(&[a]).unwrap();
            assert!(step.done && step.info.success && !step.info.collision);
            assert_eq!(step.info.outcome(), Some(Outcome::Success));
            assert_eq!(step.reward, 99.0);
        }
    }

    #[test]
    fn standing_still_times_out_after_max_steps() {
        let env = env();
        let mut ep = env.reset_to(&[0.0]).unwrap();
        for _ in 0..99 {
            assert!(!ep.step(&[0.0]).unwrap().done);
        }
        let last = ep.step(&[0.0]).unwrap();
        assert!(last.done && last.info.timeout && !last.info.success);
        assert_eq!(ep.total_reward(), -100.0);
        assert!(matches!(
            ep.step(&[0.0]),
            Err(EnvError::EpisodeOver { steps: 100 })
        ));
    }

    #[test]
    fn starts_are_inside_the_start_interval() {
        let env = env();
        for seed in 0..200 {
            let x = env.reset(seed).state()[0];
            assert!(x.abs() <= 0.25, "seed {seed}: {x}");
        }
        assert_ne!(env.reset(1).state(), env.reset(2).state());
    }

    #[test]
    fn discrete_variant_rounds_actions() {
        let config = TwoGoal1DConfig {
            action_kind: ActionKind::Discrete,
            ..TwoGoal1DConfig::default()
        };
        let env = TwoGoal1D::new(config).unwrap();
        let mut ep = env.reset_to(&[0.0]).unwrap();
        assert_eq!(ep.step(&[0.4]).unwrap().info.action, vec![0.0]);
        assert_eq!(ep.step(&[0.6]).unwrap().info.action, vec![1.0]);
    }

    #[test]
    fn bad_configs_are_rejected() {
        let bad = TwoGoal1DConfig {
            start_half_width: 0.96,
            ..TwoGoal1DConfig::default()
        };
        let err = TwoGoal1D::new(bad).unwrap_err().to_string();
        assert!(
            err.contains("TwoGoal1D") && err.contains("start_half_width"),
            "{err}"
        );
        let bad = TwoGoal1DConfig {
            step_length: 0.0,
            ..TwoGoal1DConfig::default()
        };
        assert!(TwoGoal1D::new(bad).is_err());
    }
}
