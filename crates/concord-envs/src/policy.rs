//! The [`Policy`] trait: anything that chooses actions in an environment.

use rand::rngs::ChaCha8Rng;

use crate::EnvError;

/// Chooses an action for a state: a scripted demonstrator, a cloned network, a closure.
///
/// A rollout calls [`Policy::begin`] once, then [`Policy::act`] once per step, with one
/// random stream per rollout, so a policy may keep per-rollout memory (a demonstrator's side
/// choice) and be stochastic (action noise) while every rollout stays reproducible from its
/// seed. Deterministic, memoryless policies use `Memory = ()` and ignore the stream; every
/// `Fn(&[f64]) -> Vec<f64>` closure is such a policy.
pub trait Policy {
    /// What the policy remembers during one rollout.
    type Memory;

    /// Starts a rollout.
    fn begin(&self, rng: &mut ChaCha8Rng) -> Self::Memory;

    /// The action for `state` (the environment clips and, in the discrete variant, rounds
    /// it).
    fn act(
        &self,
        memory: &mut Self::Memory,
        state: &[f64],
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<f64>, EnvError>;
}

impl<F> Policy for F
where
    F: Fn(&[f64]) -> Vec<f64>,
{
    type Memory = ();

    fn begin(&self, _rng: &mut ChaCha8Rng) {}

    fn act(&self, _: &mut (), state: &[f64], _rng: &mut ChaCha8Rng) -> Result<Vec<f64>, EnvError> {
        Ok(self(state))
    }
}
