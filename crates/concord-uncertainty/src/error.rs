//! The error type of this crate.

use concord_nn::NnError;
use thiserror::Error;

/// What can go wrong fitting or querying an estimator.
#[derive(Debug, Error)]
pub enum UncertaintyError {
    /// Inputs and targets that do not fit together or the fitted model.
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// A NaN or infinity in the data.
    #[error("{matrix} row {row}, column {col} is not finite")]
    NonFinite {
        /// `"inputs"` or `"targets"`.
        matrix: &'static str,
        /// Row of the bad value.
        row: usize,
        /// Column of the bad value.
        col: usize,
    },
    /// `predict` before `fit`.
    #[error("the estimator has not been fitted")]
    NotFitted,
    /// A setting out of range.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// The network engine failed (for example training diverged).
    #[error(transparent)]
    Nn(#[from] NnError),
}
