//! The one error type of this crate.

use concord_data::DataError;
use concord_nn::NnError;
use thiserror::Error;

/// Every way building an environment, stepping it, or recording from it can fail.
#[derive(Debug, Error)]
pub enum EnvError {
    /// A configuration value that no environment, demonstrator or spec can work with.
    #[error("{owner} config: '{field}' {reason}")]
    InvalidConfig {
        /// The type whose configuration is wrong (`Obstacle2D`, `Demonstrator`, ...).
        owner: &'static str,
        /// The field.
        field: &'static str,
        /// What is wrong with it, including the value.
        reason: String,
    },
    /// An action with the wrong number of values.
    #[error("{env}: an action needs {expected} value(s), got {found}")]
    ActionDimension {
        /// The environment's name.
        env: String,
        /// Action dimensions of the environment.
        expected: usize,
        /// Values given.
        found: usize,
    },
    /// A NaN or infinite action value.
    #[error("{env}: action dimension {dimension} ('{name}') is {value}, not a finite number")]
    NonFiniteAction {
        /// The environment's name.
        env: String,
        /// 0-based action dimension.
        dimension: usize,
        /// Its name.
        name: String,
        /// The value given.
        value: f64,
    },
    /// A state with the wrong number of values.
    #[error("{env}: a state needs {expected} value(s), got {found}")]
    StateDimension {
        /// The environment's name.
        env: String,
        /// State dimensions of the environment.
        expected: usize,
        /// Values given.
        found: usize,
    },
    /// A state coordinate outside the environment's bounds (or not finite).
    #[error("{env}: state coordinate {dimension} ('{name}') = {value} is outside [{low}, {high}]")]
    StateOutOfBounds {
        /// The environment's name.
        env: String,
        /// 0-based state dimension.
        dimension: usize,
        /// Its name.
        name: String,
        /// The value given.
        value: f64,
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// `step` called on an episode that has already ended.
    #[error("the episode ended after {steps} step(s); reset the environment to start another")]
    EpisodeOver {
        /// Steps the episode took.
        steps: usize,
    },
    /// A demonstrator or policy used with an environment it was not made for.
    #[error(
        "made for environment '{expected}' ({expected_detail}), used with '{found}' ({found_detail})"
    )]
    Mismatch {
        /// The environment it was made for.
        expected: String,
        /// Its state, action and action-kind summary.
        expected_detail: String,
        /// The environment it was used with.
        found: String,
        /// Its summary.
        found_detail: String,
    },
    /// A policy could not produce an action (its own message).
    #[error("the policy failed: {0}")]
    Policy(String),
    /// An argument outside what the function can work with (for example zero rollouts).
    #[error("{0}")]
    InvalidArgument(String),
    /// Building the dataset of recorded demonstrations failed.
    #[error(transparent)]
    Data(#[from] DataError),
    /// Training or running a cloned policy's network failed.
    #[error(transparent)]
    Nn(#[from] NnError),
    /// HG-DAgger's correction step (the Option Class algorithm, say) failed.
    #[error("the correction step failed after {rounds} HG-DAgger round(s): {source}")]
    Correction {
        /// Rounds completed when it ran (0: before the first novice was trained).
        rounds: usize,
        /// The corrector's own error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// Returns an [`EnvError::InvalidConfig`] unless `value` is a finite positive number.
pub(crate) fn ensure_positive(
    value: f64,
    owner: &'static str,
    field: &'static str,
) -> Result<(), EnvError> {
    ensure(value.is_finite() && value > 0.0, owner, field, || {
        format!("must be positive, got {value}")
    })
}

/// Returns an [`EnvError::InvalidConfig`] unless `ok`.
pub(crate) fn ensure(
    ok: bool,
    owner: &'static str,
    field: &'static str,
    reason: impl FnOnce() -> String,
) -> Result<(), EnvError> {
    if ok {
        Ok(())
    } else {
        Err(EnvError::InvalidConfig {
            owner,
            field,
            reason: reason(),
        })
    }
}
