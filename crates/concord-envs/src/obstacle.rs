//! Obstacle2D (thesis Fig. 3.2): reach the top of a square arena around a central obstacle.

use rand::rngs::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::detour::{Detour, DetourConfig};
use crate::env::uniform;
use crate::error::{ensure, ensure_positive};
use crate::geometry::Aabb;
use crate::{
    ActionKind, Demonstrator, DemonstratorConfig, Env, EnvError, EnvSpec, EpisodeRules, Event,
    Expert, Rewards, Side, Transition,
};

/// The constants of [`Obstacle2D`]; `Default` gives the SPEC values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Obstacle2DConfig {
    /// The arena is `[0, arena_size]^2` (SPEC: 1).
    pub arena_size: f64,
    /// Starts have `x` uniform in `[start_x[0], start_x[1]]` (SPEC: `[0.4, 0.6]`)...
    pub start_x: [f64; 2],
    /// ...and `y = start_y` (SPEC: 0.05).
    pub start_y: f64,
    /// Centre of the square obstacle (SPEC: `(0.5, 0.5)`).
    pub obstacle_centre: [f64; 2],
    /// Half the obstacle's side (SPEC: 0.1).
    pub obstacle_half_width: f64,
    /// Success once `y >= goal_y`, anywhere along the top (SPEC: 0.95).
    pub goal_y: f64,
    /// `position += step_length * a` (SPEC: 0.02).
    pub step_length: f64,
    /// Steps before a time-out (SPEC: 200).
    pub max_steps: usize,
    /// Continuous or discrete actions.
    pub action_kind: ActionKind,
    /// What an episode pays.
    pub rewards: Rewards,
}

impl Default for Obstacle2DConfig {
    fn default() -> Self {
        Self {
            arena_size: 1.0,
            start_x: [0.4, 0.6],
            start_y: 0.05,
            obstacle_centre: [0.5, 0.5],
            obstacle_half_width: 0.1,
            goal_y: 0.95,
            step_length: 0.02,
            max_steps: 200,
            action_kind: ActionKind::Continuous,
            rewards: Rewards::default(),
        }
    }
}

/// The two-dimensional obstacle-avoidance world: state `(x, y)`, actions `(a_x, a_y)`.
///
/// The agent starts below a square obstacle and must reach the top border. Touching the
/// obstacle (its closed square, anywhere along the move, so a move cannot cut a corner) or
/// leaving the arena is a collision. Passing left or right is the equivalent choice.
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle2D {
    config: Obstacle2DConfig,
    spec: EnvSpec,
    arena: Aabb<2>,
    obstacle: Aabb<2>,
}

impl Obstacle2D {
    const NAME: &'static str = "Obstacle2D";

    /// The environment; the obstacle must lie inside the arena, between the start line and
    /// the goal line, and the starts inside the arena.
    pub fn new(config: Obstacle2DConfig) -> Result<Self, EnvError> {
        let rules = EpisodeRules::checked(
            Self::NAME,
            config.action_kind,
            config.step_length,
            config.max_steps,
            config.rewards,
        )?;
        let size = config.arena_size;
        ensure_positive(size, Self::NAME, "arena_size")?;
        let arena = Aabb::new([0.0, 0.0], [size, size]);
        let hw = config.obstacle_half_width;
        ensure_positive(hw, Self::NAME, "obstacle_half_width")?;
        let obstacle = Aabb::around(config.obstacle_centre, [hw, hw]);
        ensure(
            arena.contains_box(&obstacle),
            Self::NAME,
            "obstacle_centre",
            || {
                format!(
                    "{:?} puts the obstacle outside the arena",
                    config.obstacle_centre
                )
            },
        )?;
        let [x0, x1] = config.start_x;
        ensure(
            0.0 <= x0 && x0 <= x1 && x1 <= size,
            Self::NAME,
            "start_x",
            || format!("[{x0}, {x1}] must be an interval inside [0, {size}]"),
        )?;
        let y0 = config.start_y;
        ensure(
            y0 >= 0.0 && y0 < obstacle.low()[1],
            Self::NAME,
            "start_y",
            || {
                format!(
                    "must be in [0, {}) (below the obstacle), got {y0}",
                    obstacle.low()[1]
                )
            },
        )?;
        let goal = config.goal_y;
        ensure(
            goal > obstacle.high()[1] && goal <= size,
            Self::NAME,
            "goal_y",
            || format!("must be above the obstacle and at most {size}, got {goal}"),
        )?;
        let spec = EnvSpec::cartesian(Self::NAME, &["x", "y"], 0.0, size, rules)?;
        Ok(Self {
            config,
            spec,
            arena,
            obstacle,
        })
    }

    /// The constants.
    pub fn config(&self) -> &Obstacle2DConfig {
        &self.config
    }

    /// A demonstrator with the sidestep for this variant's actions:
    /// [`DetourConfig::obstacle2d`], or [`DetourConfig::obstacle2d_discrete`] for discrete
    /// actions.
    pub fn demonstrator(
        &self,
        config: DemonstratorConfig,
    ) -> Result<Demonstrator<ObstacleExpert>, EnvError> {
        let detour = match self.config.action_kind {
            ActionKind::Continuous => DetourConfig::obstacle2d(),
            ActionKind::Discrete => DetourConfig::obstacle2d_discrete(),
        };
        Demonstrator::new(ObstacleExpert::new(self, detour)?, config)
    }
}

impl Env for Obstacle2D {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn sample_start(&self, rng: &mut ChaCha8Rng) -> Vec<f64> {
        let [x0, x1] = self.config.start_x;
        vec![uniform(rng, x0, x1), self.config.start_y]
    }

    fn transition(&self, state: &[f64], action: &[f64]) -> Transition {
        let step = self.config.step_length;
        let from = [state[0], state[1]];
        let to = [from[0] + step * action[0], from[1] + step * action[1]];
        let event = if self.obstacle.touches_segment(&from, &to) || !self.arena.contains(&to) {
            Event::Collided
        } else if to[1] >= self.config.goal_y {
            Event::Reached
        } else {
            Event::Moved
        };
        Transition {
            state: to.to_vec(),
            event,
        }
    }
}

impl DetourConfig {
    /// The Obstacle2D sidestep: begins 0.18 before the obstacle, keeps 0.06 from its side,
    /// and steers diagonally (forward speed 0.4), so that left and right demonstrations
    /// averaged together head straight for the obstacle.
    pub fn obstacle2d() -> Self {
        Self {
            clearance: 0.06,
            lookahead: 0.18,
            sidestep_forward: 0.4,
        }
    }

    /// The sidestep of the discrete variant: diagonal from the start (forward speed 1,
    /// beginning 0.35 before the obstacle, so the whole sidestep fits in front of it).
    ///
    /// With [`DetourConfig::obstacle2d`] the discrete sidestep rounds to purely sideways,
    /// so the demonstrator switches from `(0, 1)` to `(±1, 0)` and back: two coordinates
    /// at once. A clone that rounds its outputs passes through about `(±0.5, 0.5)` there
    /// and can round it to `(0, 0)`, where a memoryless agent stands still until the
    /// time-out, even on conflict-free data (HG-DAgger novices of a fixed-side teacher, seeds
    /// 1-5, timed out in 3 of their 125 rollouts). Here every change of action flips one coordinate, so
    /// rounding never stops the agent; averaged left and right sidesteps still give
    /// `(0, 1)`, straight into the obstacle.
    pub fn obstacle2d_discrete() -> Self {
        Self {
            clearance: 0.06,
            lookahead: 0.35,
            sidestep_forward: 1.0,
        }
    }
}

/// The Obstacle2D expert: up; sidestep to its side when the obstacle is ahead; up again.
#[derive(Clone, Debug, PartialEq)]
pub struct ObstacleExpert {
    spec: EnvSpec,
    detour: Detour,
}

impl ObstacleExpert {
    /// The expert for `env` with the sidestep `detour`.
    pub fn new(env: &Obstacle2D, detour: DetourConfig) -> Result<Self, EnvError> {
        detour.validate("ObstacleExpert")?;
        let (low, high) = (env.obstacle.low(), env.obstacle.high());
        Ok(Self {
            spec: env.spec.clone(),
            detour: Detour {
                centre: env.config.obstacle_centre[0],
                half_width: env.config.obstacle_half_width,
                near: low[1],
                far: high[1],
                config: detour,
            },
        })
    }
}

impl Expert for ObstacleExpert {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn action(&self, state: &[f64], side: Side) -> Vec<f64> {
        self.detour
            .steer(state[0], state[1], side)
            .unwrap_or([0.0, 1.0])
            .to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::one_step;

    fn env() -> Obstacle2D {
        Obstacle2D::new(Obstacle2DConfig::default()).unwrap()
    }

    #[test]
    fn moves_by_the_step_length() {
        let step = one_step(&env(), [0.2, 0.2], [1.0, -0.5]);
        assert!((step.state[0] - 0.22).abs() < 1e-12 && (step.state[1] - 0.19).abs() < 1e-12);
        assert!(!step.done);
        assert_eq!(step.reward, -1.0);
    }

    #[test]
    fn touching_the_obstacle_collides() {
        let env = env();
        let head_on = one_step(&env, [0.5, 0.385], [0.0, 1.0]);
        assert!(head_on.done && head_on.info.collision);
        assert_eq!(head_on.reward, -101.0);
        let short = one_step(&env, [0.5, 0.37], [0.0, 1.0]);
        assert!(!short.done, "0.39 is still below the face at 0.4");
        // From left of the corner to above its edge: the move cuts the corner.
        let corner = one_step(&env, [0.39, 0.585], [1.0, 1.0]);
        assert!(corner.info.collision);
        let beside = one_step(&env, [0.38, 0.5], [0.0, 1.0]);
        assert!(!beside.done);
    }

    #[test]
    fn leaving_the_arena_collides() {
        let env = env();
        for (from, action) in [
            ([0.01, 0.5], [-1.0, 0.0]),
            ([0.99, 0.5], [1.0, 0.0]),
            ([0.3, 0.01], [0.0, -1.0]),
        ] {
            let step = one_step(&env, from, action);
            assert!(step.info.collision, "{from:?} + {action:?}");
        }
    }

    #[test]
    fn reaching_the_top_succeeds() {
        let step = one_step(&env(), [0.2, 0.94], [0.0, 1.0]);
        assert!(step.done && step.info.success);
        assert_eq!(step.reward, 99.0);
    }

    #[test]
    fn starts_follow_the_spec() {
        let env = env();
        for seed in 0..100 {
            let s = env.reset(seed).state().to_vec();
            assert!((0.4..=0.6).contains(&s[0]) && s[1] == 0.05, "{s:?}");
        }
    }

    #[test]
    fn expert_answers_in_any_state() {
        let env = env();
        let expert = ObstacleExpert::new(&env, DetourConfig::obstacle2d()).unwrap();
        assert_eq!(expert.action(&[0.5, 0.1], Side::Left), vec![0.0, 1.0]);
        assert_eq!(expert.action(&[0.5, 0.25], Side::Left), vec![-1.0, 0.4]);
        assert_eq!(expert.action(&[0.5, 0.25], Side::Right), vec![1.0, 0.4]);
        assert_eq!(expert.action(&[0.7, 0.5], Side::Left), vec![0.0, 1.0]);
        assert_eq!(expert.action(&[0.5, 0.8], Side::Right), vec![0.0, 1.0]);
    }

    #[test]
    fn bad_configs_are_rejected() {
        let inside = Obstacle2DConfig {
            start_y: 0.45,
            ..Obstacle2DConfig::default()
        };
        assert!(
            Obstacle2D::new(inside)
                .unwrap_err()
                .to_string()
                .contains("start_y")
        );
        let outside = Obstacle2DConfig {
            obstacle_centre: [0.95, 0.5],
            ..Obstacle2DConfig::default()
        };
        assert!(Obstacle2D::new(outside).is_err());
        let noisy_side = DetourConfig {
            sidestep_forward: 1.5,
            ..DetourConfig::obstacle2d()
        };
        assert!(ObstacleExpert::new(&env(), noisy_side).is_err());
    }
}
