//! Running policies: single rollouts, and the 25-rollout evaluation of thesis Table 4.3.

use rand::rngs::ChaCha8Rng;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{Env, EnvError, Outcome, Policy};

/// Rollouts per evaluation in the thesis (Table 4.3) and SPEC §8.
pub const DEFAULT_ROLLOUTS: usize = 25;

/// One finished episode: every state visited, every executed action and reward, and how it
/// ended.
///
/// `states` has one more entry than `actions`: `actions[t]` was taken in `states[t]` and led
/// to `states[t + 1]`; the last state is where the episode ended (inside the obstacle for a
/// collision).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    states: Vec<Vec<f64>>,
    actions: Vec<Vec<f64>>,
    rewards: Vec<f64>,
    outcome: Outcome,
}

impl Trajectory {
    /// States `s_0 ..= s_T`.
    pub fn states(&self) -> &[Vec<f64>] {
        &self.states
    }

    /// Executed actions `a_0 .. a_T` (clipped, rounded in the discrete variant).
    pub fn actions(&self) -> &[Vec<f64>] {
        &self.actions
    }

    /// Reward of every step.
    pub fn rewards(&self) -> &[f64] {
        &self.rewards
    }

    /// How the episode ended.
    pub fn outcome(&self) -> Outcome {
        self.outcome
    }

    /// Number of steps, `T` (at least 1).
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Always `false`: an episode ends only by taking a step.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The cumulative reward, summed in step order.
    pub fn total_reward(&self) -> f64 {
        self.rewards.iter().sum()
    }

    /// The state-action pairs `(s_t, a_t)`, the rows a dataset records.
    pub fn pairs(&self) -> impl ExactSizeIterator<Item = (&[f64], &[f64])> + '_ {
        self.states
            .iter()
            .zip(&self.actions)
            .map(|(s, a)| (s.as_slice(), a.as_slice()))
    }
}

/// Runs `policy` in `env` until the episode ends, from a start drawn with `seed`.
///
/// The same as rollout 0 of [`evaluate`] with that seed.
pub fn rollout<E: Env, P: Policy>(env: &E, policy: &P, seed: u64) -> Result<Trajectory, EnvError> {
    rollout_stream(env, policy, seed, 0).map(|(trajectory, _)| trajectory)
}

/// Rollout `stream` of `seed`: its start and the policy's randomness both come from
/// ChaCha8 stream `stream`, so rollouts are independent and each is reproducible alone.
/// The start is drawn first, so policies compared with the same seed face the same starts.
fn rollout_stream<E: Env, P: Policy>(
    env: &E,
    policy: &P,
    seed: u64,
    stream: u64,
) -> Result<(Trajectory, P::Memory), EnvError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    let mut episode = env.reset(rng.next_u64());
    let mut memory = policy.begin(&mut rng);
    let mut states = vec![episode.state().to_vec()];
    let mut actions = Vec::new();
    let mut rewards = Vec::new();
    loop {
        let action = policy.act(&mut memory, episode.state(), &mut rng)?;
        let step = episode.step(&action)?;
        let outcome = step.info.outcome();
        states.push(step.state);
        actions.push(step.info.action);
        rewards.push(step.reward);
        if let Some(outcome) = outcome {
            let trajectory = Trajectory {
                states,
                actions,
                rewards,
                outcome,
            };
            return Ok((trajectory, memory));
        }
    }
}

/// Rollouts `0..n` of `seed` in parallel; the results are in rollout order and do not
/// depend on the number of threads (each rollout owns its random stream).
pub(crate) fn rollouts<E, P>(
    env: &E,
    policy: &P,
    n: usize,
    seed: u64,
) -> Result<Vec<(Trajectory, P::Memory)>, EnvError>
where
    E: Env + Sync,
    P: Policy + Sync,
    P::Memory: Send,
{
    (0..n as u64)
        .into_par_iter()
        .map(|stream| rollout_stream(env, policy, seed, stream))
        .collect()
}

/// How a policy did over a set of rollouts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Rollouts run.
    pub rollouts: usize,
    /// Rollouts that reached the goal.
    pub successes: usize,
    /// Rollouts that hit an obstacle or a wall.
    pub collisions: usize,
    /// Rollouts that ran out of steps.
    pub timeouts: usize,
    /// Mean cumulative reward per rollout.
    pub mean_reward: f64,
    /// Every rollout, in order (for figures).
    pub trajectories: Vec<Trajectory>,
}

impl Evaluation {
    /// Successes as a fraction of rollouts.
    pub fn success_rate(&self) -> f64 {
        self.successes as f64 / self.rollouts as f64
    }

    /// Rollouts that did not succeed.
    pub fn failures(&self) -> usize {
        self.rollouts - self.successes
    }
}

/// Runs `rollouts` rollouts of `policy` in `env` (thesis: 25) and counts how they ended.
///
/// Rollout `i` uses ChaCha8 stream `i` of `seed` for its start and the policy's randomness,
/// so two policies evaluated with the same seed start from the same states, and the result
/// is identical for any number of rayon threads (the mean is summed serially in rollout
/// order).
pub fn evaluate<E, P>(
    policy: &P,
    env: &E,
    rollouts: usize,
    seed: u64,
) -> Result<Evaluation, EnvError>
where
    E: Env + Sync,
    P: Policy + Sync,
    P::Memory: Send,
{
    if rollouts == 0 {
        return Err(EnvError::InvalidArgument(
            "an evaluation needs at least one rollout".into(),
        ));
    }
    let trajectories: Vec<Trajectory> = self::rollouts(env, policy, rollouts, seed)?
        .into_iter()
        .map(|(trajectory, _)| trajectory)
        .collect();
    let count = |outcome| {
        trajectories
            .iter()
            .filter(|t| t.outcome() == outcome)
            .count()
    };
    let total: f64 = trajectories.iter().map(Trajectory::total_reward).sum();
    Ok(Evaluation {
        rollouts,
        successes: count(Outcome::Success),
        collisions: count(Outcome::Collision),
        timeouts: count(Outcome::Timeout),
        mean_reward: total / rollouts as f64,
        trajectories,
    })
}
