//! The gym-like environment interface: an immutable world model ([`Env`]) and its running
//! instances ([`Episode`]).

use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::{EnvError, EnvSpec};

/// What a single move did.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Event {
    /// The agent moved and the episode goes on (unless it times out).
    Moved,
    /// The agent reached the goal.
    Reached,
    /// The agent touched an obstacle or left the workspace.
    Collided,
}

/// The result of one move of the world model.
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    /// The state after the move.
    pub state: Vec<f64>,
    /// What the move did.
    pub event: Event,
}

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    /// The goal was reached.
    Success,
    /// An obstacle or a wall was hit.
    Collision,
    /// The step limit ran out first (a failure).
    Timeout,
}

/// A simulated world: its description, its start distribution and its dynamics.
///
/// The world is immutable and can be shared between threads; [`Env::reset`] starts an
/// [`Episode`], the gym-like running instance whose [`Episode::step`] returns a [`Step`].
/// Implementors write the physics ([`Env::transition`]); action admission (clipping,
/// rounding), rewards and the time-out are the same for every environment and live in
/// [`Episode::step`].
pub trait Env {
    /// The fixed description: names, bounds, action kind, step length, limits, rewards.
    fn spec(&self) -> &EnvSpec;

    /// Draws a start state from the environment's start distribution.
    fn sample_start(&self, rng: &mut ChaCha8Rng) -> Vec<f64>;

    /// Moves the agent from `state` by `action`.
    ///
    /// `state` lies inside the spec's bounds and `action` has already been admitted (right
    /// length, finite, clipped to `[-1, 1]`, rounded in the discrete variant).
    fn transition(&self, state: &[f64], action: &[f64]) -> Transition;

    /// Starts an episode from a start state drawn with `seed`.
    fn reset(&self, seed: u64) -> Episode<'_, Self>
    where
        Self: Sized,
    {
        let start = self.sample_start(&mut ChaCha8Rng::seed_from_u64(seed));
        Episode::new(self, start)
    }

    /// Starts an episode from a given state (for tests, figures and look-ahead).
    fn reset_to(&self, state: &[f64]) -> Result<Episode<'_, Self>, EnvError>
    where
        Self: Sized,
    {
        self.spec().check_state(state)?;
        Ok(Episode::new(self, state.to_vec()))
    }
}

/// What happened in a step, beyond the reward.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepInfo {
    /// The goal was reached on this step.
    pub success: bool,
    /// An obstacle or a wall was hit on this step.
    pub collision: bool,
    /// The step limit ran out on this step without success or collision.
    pub timeout: bool,
    /// The action the environment executed (clipped, rounded in the discrete variant).
    pub action: Vec<f64>,
}

impl StepInfo {
    /// How the episode ended on this step, if it did.
    pub fn outcome(&self) -> Option<Outcome> {
        if self.success {
            Some(Outcome::Success)
        } else if self.collision {
            Some(Outcome::Collision)
        } else if self.timeout {
            Some(Outcome::Timeout)
        } else {
            None
        }
    }
}

/// The result of [`Episode::step`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Step {
    /// The state after the step.
    pub state: Vec<f64>,
    /// The reward of the step.
    pub reward: f64,
    /// Whether the episode has ended.
    pub done: bool,
    /// Why, and the executed action.
    pub info: StepInfo,
}

/// One running episode of an environment.
///
/// Cloning an episode copies its current state, so a copy can be stepped ahead to see what a
/// policy would do (the look-ahead HG-DAgger's simulated teacher uses) without touching the
/// original.
#[derive(Debug)]
pub struct Episode<'e, E> {
    env: &'e E,
    state: Vec<f64>,
    steps: usize,
    done: bool,
    total_reward: f64,
}

// Written out because a derive would demand `E: Clone`, and only the reference is copied.
impl<E> Clone for Episode<'_, E> {
    fn clone(&self) -> Self {
        Self {
            env: self.env,
            state: self.state.clone(),
            steps: self.steps,
            done: self.done,
            total_reward: self.total_reward,
        }
    }
}

impl<'e, E: Env> Episode<'e, E> {
    fn new(env: &'e E, state: Vec<f64>) -> Self {
        Self {
            env,
            state,
            steps: 0,
            done: false,
            total_reward: 0.0,
        }
    }

    /// The environment this episode runs in.
    pub fn env(&self) -> &'e E {
        self.env
    }

    /// The current state.
    pub fn state(&self) -> &[f64] {
        &self.state
    }

    /// Steps taken so far.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Whether the episode has ended.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// The sum of all rewards so far.
    pub fn total_reward(&self) -> f64 {
        self.total_reward
    }

    /// Executes `action`: admits it, moves the agent, and pays `per_step` plus `success` or
    /// `collision` when the move ends the episode. A move that neither succeeds nor collides
    /// on the last allowed step times out.
    pub fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        if self.done {
            return Err(EnvError::EpisodeOver { steps: self.steps });
        }
        let spec = self.env.spec();
        let action = spec.admit(action)?;
        let Transition { state, event } = self.env.transition(&self.state, &action);
        self.steps += 1;
        let rewards = spec.rewards();
        let reward = rewards.per_step
            + match event {
                Event::Moved => 0.0,
                Event::Reached => rewards.success,
                Event::Collided => rewards.collision,
            };
        let timeout = event == Event::Moved && self.steps >= spec.max_steps();
        self.done = event != Event::Moved || timeout;
        self.total_reward += reward;
        self.state.clone_from(&state);
        Ok(Step {
            state,
            reward,
            done: self.done,
            info: StepInfo {
                success: event == Event::Reached,
                collision: event == Event::Collided,
                timeout,
                action,
            },
        })
    }
}

/// A uniform draw from `[low, high]` (`low` itself when the interval is a point).
pub(crate) fn uniform(rng: &mut ChaCha8Rng, low: f64, high: f64) -> f64 {
    low + (high - low) * rng.random::<f64>()
}

/// One step of `action` from `from`, for the environments' unit tests.
#[cfg(test)]
pub(crate) fn one_step<E: Env, const N: usize>(env: &E, from: [f64; N], action: [f64; N]) -> Step {
    env.reset_to(&from).unwrap().step(&action).unwrap()
}
