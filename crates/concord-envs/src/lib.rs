//! Simulated worlds in which demonstrations conflict, the scripted demonstrators that
//! produce those conflicts, the datasets they record, and the evaluation of any policy.
//!
//! The thesis (Sections 3.3 and 4.3) shows that a policy cloned from demonstrations that
//! make *equivalent action choices* — pass an obstacle left or right, run to either goal —
//! learns their average and fails, and that resolving the conflicts first repairs it. This
//! crate supplies the three worlds of that argument (SPEC §8):
//!
//! - [`TwoGoal1D`] (thesis Fig. 3.1): a line with a goal at each end;
//! - [`Obstacle2D`] (Fig. 3.2): reach the top of a square arena around a central obstacle;
//! - [`Reach3D`] (Fig. 4.10): an end-effector reaching a goal sphere around a box, its
//!   vertical motion locked as the thesis' arm was.
//!
//! Each is an [`Env`]: an immutable model whose [`Env::reset`] starts an [`Episode`] that
//! steps gym-style ([`Episode::step`] returns a [`Step`] with `state`, `reward`, `done` and
//! `info.success`/`collision`/`timeout`). Actions are continuous in `[-1, 1]` or, in the
//! discrete variant, one of `{-1, 0, 1}` ([`ActionKind`]). Every episode pays -1 per step,
//! +100 on success and -100 on a collision ([`Rewards`]).
//!
//! A [`Demonstrator`] wraps an environment's [`Expert`] and picks a [`Side`] per trajectory
//! ([`SideChoice`]: random, or fixed for conflict-free ground truth) with Gaussian action
//! noise; it doubles as HG-DAgger's teacher ([`Demonstrator::choose_side`],
//! [`Demonstrator::action`]). [`generate_dataset`] records demonstrations as a
//! [`concord_data::Dataset`] (states `x`, `y`, `z`; actions `a_x`, `a_y`, `a_z`, the names
//! the CSV reader takes as actions by default); [`benchmark_suite`] makes the five
//! 20-trajectory datasets of the thesis' tables. [`evaluate`] runs any [`Policy`] — a
//! demonstrator, a cloned network, a closure — for 25 seeded rollouts in parallel, with
//! results that do not depend on the thread count.
//!
//! Learners: [`behavioural_cloning`] fits a [`BcPolicy`] (an MLP from `concord-nn`, two
//! hidden layers of 64 leaky-relu units, MSE, Adam; discrete outputs rounded to the nearest
//! level). [`hg_dagger`] runs HG-DAgger (Kelly et al. 2018) with the demonstrator as a
//! simulated teacher that takes over when the novice would collide within a few steps or
//! stalls, with a fresh side per intervention; a [`Corrector`] (the Option Class step
//! [`OptionClassStep`] from `concord-options`, or [`NoCorrection`]) cleans the aggregate
//! before every retraining. [`conflict_rule`] is the opposing-pair rule of the thesis'
//! Table 4.4 (radius 1.5 step lengths, converging pairs) for an environment's data. The
//! crate depends on no third-party crate beyond the workspace's rand, rand_distr, rayon,
//! serde and thiserror.
//!
//! ```
//! use concord_envs::{
//!     behavioural_cloning, evaluate, generate_dataset, BcConfig, DemonstratorConfig, Env,
//!     Obstacle2D, Obstacle2DConfig, Side,
//! };
//!
//! let env = Obstacle2D::new(Obstacle2DConfig::default())?;
//! let mixed = env.demonstrator(DemonstratorConfig::default())?;
//! let data = generate_dataset(&env, &mixed, 20, 1)?;
//! assert_eq!(data.state_names(), ["x", "y"]);
//! assert_eq!(data.trajectory_ids().len(), 20);
//!
//! // A demonstrator that always passes on the left never fails.
//! let left = env.demonstrator(DemonstratorConfig::fixed(Side::Left))?;
//! let report = evaluate(&left, &env, 25, 7)?;
//! assert_eq!(report.successes, 25);
//!
//! // Flying straight up averages "left" and "right": it hits the obstacle.
//! let straight_up = |_: &[f64]| vec![0.0, 1.0];
//! assert_eq!(evaluate(&straight_up, &env, 25, 7)?.collisions, 25);
//!
//! // A clone of 20 left-passing demonstrations succeeds too.
//! let clean = generate_dataset(&env, &left, 20, 1)?;
//! let policy = behavioural_cloning(&clean, &BcConfig::default(), 1)?;
//! assert!(evaluate(&policy, &env, 25, 7)?.successes >= 24);
//! # Ok::<(), concord_envs::EnvError>(())
//! ```
//!
//! # Measured: the thesis' premise
//!
//! `cargo run -p concord-envs --example bc_premise` (default [`BcConfig`], 30 epochs),
//! successes of 25 rollouts (evaluation seed 100) for BC on each benchmark dataset (seeds
//! 1..5, 20 demonstrations) with a random side per trajectory ("dirty") against the same
//! seeds all passing left ("clean"):
//!
//! | environment | set 1 | set 2 | set 3 | set 4 | set 5 |
//! |---|---|---|---|---|---|
//! | Obstacle2D dirty / clean | 21 / 25 | 19 / 25 | 23 / 25 | 22 / 25 | 20 / 25 |
//! | mean reward dirty / clean | 19.0 / 47.9 | 4.6 / 47.0 | 33.8 / 47.0 | 26.5 / 47.3 | 13.2 / 47.9 |
//! | Obstacle2D discrete | 10 / 25 | 5 / 25 | 8 / 25 | 5 / 25 | 10 / 25 |
//! | Reach3D | 20 / 25 | 25 / 20 | 18 / 20 | 23 / 25 | 24 / 25 |
//! | TwoGoal1D | 25 / 25 | 25 / 25 | 25 / 25 | 25 / 25 | 25 / 25 |
//!
//! Continuous Obstacle2D reproduces the thesis' Table 4.3 pattern (every dirty agent fails
//! at least once, at most 6 of 25; every clean agent 25/25); dirty failures are collisions
//! with the obstacle. Discrete dirty agents round the averaged sidestep to a lateral 0 and
//! fail in 15-20 of 25 (the discrete demonstrators sidestep diagonally, so that rounding
//! alone never stops a clone: [`DetourConfig::obstacle2d_discrete`]). TwoGoal1D
//! dirty agents all reach a goal, only more slowly (mean reward 73.5-76.5 against 79.4).
//! The premise depends on the fit: with `epochs: 150` every continuous Obstacle2D and
//! Reach3D agent, dirty or clean, succeeds 25/25 — a network that fits 20 demonstrations
//! closely learns which start went which way instead of averaging them. At 30 epochs
//! Reach3D's clean agents are still under-trained on two sets (20/25).
//!
//! HG-DAgger without a correction step (default [`HgDaggerConfig`]: 3 demonstrations, 5
//! rounds of 5 episodes, 150 epochs), interventions per round for seeds 1..5: Obstacle2D
//! `[2,0,0,0,0]`, `[0,0,0,0,0]`, `[0,0,1,1,1]`, `[0,1,0,0,0]`, `[0,0,0,0,0]` (final novices
//! 23, 25, 25, 25, 25 of 25); Reach3D `[0,0,0,0,0]`, `[2,1,0,0,0]`, `[1,1,1,0,0]`,
//! `[0,0,0,1,0]`, `[0,0,0,2,3]` (all final novices 25/25). With discrete agents and 10
//! initial demonstrations the conflicting corrections matter: the final novices succeed in
//! 12-20 of 25 without correction and in 25 with [`OptionClassStep::for_actions`] (`cargo
//! xtask reproduce --only hgdagger`).
//!
//! Main types: [`Env`], [`Episode`], [`Step`], [`EnvSpec`]; [`TwoGoal1D`], [`Obstacle2D`],
//! [`Reach3D`] and their configs; [`Demonstrator`], [`Expert`], [`Side`]; [`Policy`];
//! [`BcConfig`], [`BcPolicy`]; [`HgDaggerConfig`], [`HgDaggerRun`], [`Corrector`],
//! [`OptionClassStep`];
//! [`Trajectory`], [`Evaluation`]; [`EnvError`].

mod bc;
mod demonstrator;
mod detour;
mod env;
mod error;
mod generate;
mod geometry;
mod hgdagger;
mod obstacle;
mod options;
mod policy;
mod reach;
mod rollout;
mod spec;
mod twogoal;

pub use bc::{BcConfig, BcPolicy, behavioural_cloning};
pub use demonstrator::{Demonstrator, DemonstratorConfig, Expert, Side, SideChoice};
pub use detour::DetourConfig;
pub use env::{Env, Episode, Event, Outcome, Step, StepInfo, Transition};
pub use error::EnvError;
pub use generate::{
    BENCHMARK_SEEDS, BENCHMARK_TRAJECTORIES, Demonstration, benchmark_suite, generate_dataset,
    record_demonstrations, trajectories_to_dataset,
};
pub use hgdagger::{
    CorrectionError, Corrector, HgDaggerConfig, HgDaggerRound, HgDaggerRun, Intervention,
    NoCorrection, Trigger, hg_dagger,
};
pub use obstacle::{Obstacle2D, Obstacle2DConfig, ObstacleExpert};
pub use options::{OptionClassStep, conflict_rule};
pub use policy::Policy;
pub use reach::{Reach3D, Reach3DConfig, ReachExpert, ReachExpertConfig};
pub use rollout::{DEFAULT_ROLLOUTS, Evaluation, Trajectory, evaluate, rollout};
pub use spec::{
    ACTION_LEVELS, ACTION_LIMIT, ActionAxis, ActionKind, EnvSpec, EpisodeRules, Rewards, StateAxis,
};
pub use twogoal::{TwoGoal1D, TwoGoal1DConfig, TwoGoalExpert};
