//! Reach3D: a stand-in for the thesis' 6-DoF arm experiment (Fig. 4.10, Section 4.3.5).
//!
//! The thesis moved an arm's end-effector to a red goal sphere around an obstacle placed
//! between the arm and the goal, with Cartesian velocity actions in three dimensions, and
//! *constrained the arm from moving vertically*: its vertical actions "do not hold any
//! information" (Fig. 4.11 shows only the lateral and forward dimensions). Reach3D keeps
//! exactly that: three state coordinates and three velocity actions, with the vertical one
//! scaled by `vertical_gain = 0` by default, so the end-effector must pass the box to its
//! left or right — the equivalent choice — and then home in on the goal.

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

/// The constants of [`Reach3D`]; `Default` gives the SPEC values and, where the SPEC leaves
/// them open, this crate's choices (documented in `docs/envs.md`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reach3DConfig {
    /// The workspace is `[-w, w]^3` (SPEC: 1); leaving it is a collision.
    pub workspace_half_extent: f64,
    /// Centre of the start region (SPEC: `(0, -0.8, 0)`).
    pub start_centre: [f64; 3],
    /// Starts are uniform in `start_centre ± start_half_extent` per coordinate
    /// (default `(0.1, 0.05, 0)`: near the centre, at the goal's height).
    pub start_half_extent: [f64; 3],
    /// Centre of the goal sphere (SPEC: `(0, 0.8, 0)`).
    pub goal_centre: [f64; 3],
    /// Success once the end-effector is within this distance of the goal centre (SPEC:
    /// 0.08).
    pub goal_radius: f64,
    /// Centre of the box obstacle (default: the origin, halfway between start and goal).
    pub box_centre: [f64; 3],
    /// Half extents of the box (default `(0.25, 0.1, 0.5)`: wider than the start region,
    /// so every start must go around it).
    pub box_half_extent: [f64; 3],
    /// `position += step_length * (a_x, a_y, vertical_gain * a_z)` (default 0.04: the arena
    /// is twice Obstacle2D's, and so is the step).
    pub step_length: f64,
    /// Fraction of the commanded vertical velocity the end-effector follows: `0` is the
    /// thesis' constrained arm (default), `1` a free one.
    pub vertical_gain: f64,
    /// Steps before a time-out (default 200).
    pub max_steps: usize,
    /// Continuous or discrete actions.
    pub action_kind: ActionKind,
    /// What an episode pays.
    pub rewards: Rewards,
}

impl Default for Reach3DConfig {
    fn default() -> Self {
        Self {
            workspace_half_extent: 1.0,
            start_centre: [0.0, -0.8, 0.0],
            start_half_extent: [0.1, 0.05, 0.0],
            goal_centre: [0.0, 0.8, 0.0],
            goal_radius: 0.08,
            box_centre: [0.0, 0.0, 0.0],
            box_half_extent: [0.25, 0.1, 0.5],
            step_length: 0.04,
            vertical_gain: 0.0,
            max_steps: 200,
            action_kind: ActionKind::Continuous,
            rewards: Rewards::default(),
        }
    }
}

/// The reaching world: state `(x, y, z)` (end-effector position; `x` lateral, `y` towards
/// the goal, `z` vertical), actions `(a_x, a_y, a_z)`.
///
/// Touching the box (anywhere along a move) or leaving the workspace is a collision;
/// entering the goal sphere is a success.
#[derive(Clone, Debug, PartialEq)]
pub struct Reach3D {
    config: Reach3DConfig,
    spec: EnvSpec,
    workspace: Aabb<3>,
    obstacle: Aabb<3>,
    start: Aabb<3>,
}

impl Reach3D {
    const NAME: &'static str = "Reach3D";

    /// The environment; the start region and the goal must lie inside the workspace, on
    /// either side of the box (starts before its near face, the goal beyond its far face).
    pub fn new(config: Reach3DConfig) -> Result<Self, EnvError> {
        let rules = EpisodeRules::checked(
            Self::NAME,
            config.action_kind,
            config.step_length,
            config.max_steps,
            config.rewards,
        )?;
        let w = config.workspace_half_extent;
        ensure_positive(w, Self::NAME, "workspace_half_extent")?;
        let workspace = Aabb::around([0.0; 3], [w; 3]);
        let half = config.box_half_extent;
        ensure(
            half.iter().all(|&h| h > 0.0),
            Self::NAME,
            "box_half_extent",
            || format!("must be positive, got {half:?}"),
        )?;
        let obstacle = Aabb::around(config.box_centre, half);
        let spread = config.start_half_extent;
        ensure(
            spread.iter().all(|&h| h >= 0.0),
            Self::NAME,
            "start_half_extent",
            || format!("must be non-negative, got {spread:?}"),
        )?;
        let start = Aabb::around(config.start_centre, spread);
        ensure(
            workspace.contains_box(&start) && start.high()[1] < obstacle.low()[1],
            Self::NAME,
            "start_centre",
            || "the start region must lie inside the workspace, before the box".into(),
        )?;
        let r = config.goal_radius;
        ensure_positive(r, Self::NAME, "goal_radius")?;
        ensure(
            workspace.contains(&config.goal_centre)
                && config.goal_centre[1] - r > obstacle.high()[1],
            Self::NAME,
            "goal_centre",
            || "the goal must lie inside the workspace, beyond the box".into(),
        )?;
        let gain = config.vertical_gain;
        ensure(
            (0.0..=1.0).contains(&gain),
            Self::NAME,
            "vertical_gain",
            || format!("must be in [0, 1], got {gain}"),
        )?;
        let spec = EnvSpec::cartesian(Self::NAME, &["x", "y", "z"], -w, w, rules)?;
        Ok(Self {
            config,
            spec,
            workspace,
            obstacle,
            start,
        })
    }

    /// The constants.
    pub fn config(&self) -> &Reach3DConfig {
        &self.config
    }

    /// A demonstrator with the expert for this variant's actions:
    /// [`ReachExpertConfig::default`], or [`ReachExpertConfig::discrete`] for discrete
    /// actions.
    pub fn demonstrator(
        &self,
        config: DemonstratorConfig,
    ) -> Result<Demonstrator<ReachExpert>, EnvError> {
        let expert = match self.config.action_kind {
            ActionKind::Continuous => ReachExpertConfig::default(),
            ActionKind::Discrete => ReachExpertConfig::discrete(),
        };
        Demonstrator::new(ReachExpert::new(self, expert)?, config)
    }
}

impl Env for Reach3D {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn sample_start(&self, rng: &mut ChaCha8Rng) -> Vec<f64> {
        let (low, high) = (self.start.low(), self.start.high());
        (0..3).map(|i| uniform(rng, low[i], high[i])).collect()
    }

    fn transition(&self, state: &[f64], action: &[f64]) -> Transition {
        let step = self.config.step_length;
        let velocity = [action[0], action[1], self.config.vertical_gain * action[2]];
        let from = [state[0], state[1], state[2]];
        let to: [f64; 3] = std::array::from_fn(|i| from[i] + step * velocity[i]);
        let event = if self.obstacle.touches_segment(&from, &to) || !self.workspace.contains(&to) {
            Event::Collided
        } else if distance(&to, &self.config.goal_centre) <= self.config.goal_radius {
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

fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q) * (p - q))
        .sum::<f64>()
        .sqrt()
}

impl DetourConfig {
    /// The Reach3D sidestep: begins 0.15 before the box, keeps 0.1 from its side, and is
    /// purely lateral, as in the thesis' arm data (Fig. 4.11b: forward actions of `+1`
    /// against `0` where some demonstrations still advance and others sidestep).
    pub fn reach3d() -> Self {
        Self {
            clearance: 0.1,
            lookahead: 0.15,
            sidestep_forward: 0.0,
        }
    }

    /// The sidestep of the discrete variant: diagonal from the start (forward speed 1,
    /// beginning 0.8 before the box, which is before every start), 0.15 from its side. For
    /// why diagonal, see [`DetourConfig::obstacle2d_discrete`]; the wider clearance leaves
    /// room for a clone that ends its sidestep one step early (with 0.1, HG-DAgger novices
    /// of a fixed-side teacher, seeds 1-5, hit the box's corner in 2 of their 125 rollouts).
    pub fn reach3d_discrete() -> Self {
        Self {
            clearance: 0.15,
            lookahead: 0.8,
            sidestep_forward: 1.0,
        }
    }
}

/// The Reach3D expert's constants.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReachExpertConfig {
    /// How the box is passed (default [`DetourConfig::reach3d`]).
    pub detour: DetourConfig,
    /// Within this distance of the goal (per coordinate) the velocity towards it falls
    /// off linearly, so the end-effector homes in instead of overshooting (default 0.1).
    pub homing_distance: f64,
}

impl Default for ReachExpertConfig {
    fn default() -> Self {
        Self {
            detour: DetourConfig::reach3d(),
            homing_distance: 0.1,
        }
    }
}

impl ReachExpertConfig {
    /// The expert of the discrete variant: [`DetourConfig::reach3d_discrete`], and a
    /// homing distance of 0.01, so that it runs at full speed into the goal sphere. With
    /// 0.1 the rounded homing velocity is 0 within 0.05 of the goal per coordinate, and
    /// clones stopped short of the sphere.
    pub fn discrete() -> Self {
        Self {
            detour: DetourConfig::reach3d_discrete(),
            homing_distance: 0.01,
        }
    }
}

/// The Reach3D expert: forward; sidestep to its side when the box is ahead; forward past
/// the box; then straight for the goal, holding the goal's height throughout.
#[derive(Clone, Debug, PartialEq)]
pub struct ReachExpert {
    spec: EnvSpec,
    detour: Detour,
    goal: [f64; 3],
    homing_distance: f64,
}

impl ReachExpert {
    /// The expert for `env`.
    pub fn new(env: &Reach3D, config: ReachExpertConfig) -> Result<Self, EnvError> {
        const OWNER: &str = "ReachExpert";
        config.detour.validate(OWNER)?;
        let d = config.homing_distance;
        ensure_positive(d, OWNER, "homing_distance")?;
        let (low, high) = (env.obstacle.low(), env.obstacle.high());
        Ok(Self {
            spec: env.spec.clone(),
            detour: Detour {
                centre: env.config.box_centre[0],
                half_width: env.config.box_half_extent[0],
                near: low[1],
                far: high[1],
                config: config.detour,
            },
            goal: env.config.goal_centre,
            homing_distance: d,
        })
    }

    fn towards_goal(&self, state: &[f64], i: usize) -> f64 {
        ((self.goal[i] - state[i]) / self.homing_distance).clamp(-1.0, 1.0)
    }
}

impl Expert for ReachExpert {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn action(&self, state: &[f64], side: Side) -> Vec<f64> {
        let vz = self.towards_goal(state, 2);
        if let Some([vx, vy]) = self.detour.steer(state[0], state[1], side) {
            vec![vx, vy, vz]
        } else if state[1] >= self.detour.far {
            vec![self.towards_goal(state, 0), self.towards_goal(state, 1), vz]
        } else {
            vec![0.0, 1.0, vz]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::one_step;

    fn env() -> Reach3D {
        Reach3D::new(Reach3DConfig::default()).unwrap()
    }

    #[test]
    fn vertical_motion_is_locked_by_default() {
        let env = env();
        let step = one_step(&env, [0.0, -0.8, 0.0], [0.5, 1.0, 1.0]);
        assert!((step.state[0] - 0.02).abs() < 1e-12);
        assert!((step.state[1] + 0.76).abs() < 1e-12);
        assert_eq!(step.state[2], 0.0);
        let free = Reach3D::new(Reach3DConfig {
            vertical_gain: 1.0,
            ..Reach3DConfig::default()
        })
        .unwrap();
        let step = one_step(&free, [0.0, -0.8, 0.0], [0.0, 0.0, 1.0]);
        assert!((step.state[2] - 0.04).abs() < 1e-12);
    }

    #[test]
    fn the_box_and_the_workspace_collide() {
        let env = env();
        let hit = one_step(&env, [0.0, -0.12, 0.0], [0.0, 1.0, 0.0]);
        assert!(hit.info.collision && hit.done);
        let beside = one_step(&env, [0.3, -0.12, 0.0], [0.0, 1.0, 0.0]);
        assert!(!beside.done);
        let wall = one_step(&env, [0.99, 0.5, 0.0], [1.0, 0.0, 0.0]);
        assert!(wall.info.collision);
    }

    #[test]
    fn entering_the_goal_sphere_succeeds() {
        let env = env();
        let step = one_step(&env, [0.05, 0.7, 0.0], [0.0, 1.0, 0.0]);
        assert!(step.info.success && step.reward == 99.0);
        let miss = one_step(&env, [0.1, 0.7, 0.0], [0.0, 1.0, 0.0]);
        assert!(!miss.done, "0.1 to the side is outside the 0.08 sphere");
    }

    #[test]
    fn starts_are_near_the_start_centre() {
        let env = env();
        for seed in 0..100 {
            let s = env.reset(seed).state().to_vec();
            assert!(
                s[0].abs() <= 0.1 && (s[1] + 0.8).abs() <= 0.05 && s[2] == 0.0,
                "{s:?}"
            );
        }
    }

    #[test]
    fn expert_goes_around_then_homes_in() {
        let expert = ReachExpert::new(&env(), ReachExpertConfig::default()).unwrap();
        assert_eq!(
            expert.action(&[0.0, -0.6, 0.0], Side::Left),
            vec![0.0, 1.0, 0.0]
        );
        assert_eq!(
            expert.action(&[0.0, -0.2, 0.0], Side::Left),
            vec![-1.0, 0.0, 0.0]
        );
        assert_eq!(
            expert.action(&[0.0, -0.2, 0.0], Side::Right),
            vec![1.0, 0.0, 0.0]
        );
        assert_eq!(
            expert.action(&[0.36, 0.0, 0.0], Side::Left),
            vec![0.0, 1.0, 0.0]
        );
        let home = expert.action(&[0.36, 0.2, 0.0], Side::Left);
        assert_eq!(home, vec![-1.0, 1.0, 0.0]);
        let near = expert.action(&[0.02, 0.75, 0.0], Side::Left);
        assert!((near[0] + 0.2).abs() < 1e-12 && (near[1] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn bad_configs_are_rejected() {
        let behind = Reach3DConfig {
            start_centre: [0.0, 0.0, 0.0],
            ..Reach3DConfig::default()
        };
        assert!(
            Reach3D::new(behind)
                .unwrap_err()
                .to_string()
                .contains("start_centre")
        );
        let gain = Reach3DConfig {
            vertical_gain: 2.0,
            ..Reach3DConfig::default()
        };
        assert!(Reach3D::new(gain).is_err());
    }
}
