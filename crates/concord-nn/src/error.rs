//! The error type of this crate.

use thiserror::Error;

/// What can go wrong building, training or loading a network.
#[derive(Debug, Error)]
pub enum NnError {
    /// An architecture that cannot be built (zero units, no heads, a bad dropout rate).
    #[error("invalid architecture: {0}")]
    Architecture(String),
    /// Inputs, targets or parameters whose shape does not fit the network or loss.
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// A training setting out of range (zero batch size, a negative learning rate).
    #[error("invalid training configuration: {0}")]
    Config(String),
    /// Non-finite values in data, or a loss that diverged during training.
    #[error("non-finite value: {0}")]
    NonFinite(String),
    /// A model file that is not valid JSON for a network.
    #[error("cannot read network: {0}")]
    Json(#[from] serde_json::Error),
    /// A model file that could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
}
