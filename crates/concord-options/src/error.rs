//! The crate's one error type.

use thiserror::Error;

/// Why the Option Class step could not run.
#[derive(Debug, Error)]
pub enum OptionsError {
    /// A setting is out of its domain.
    #[error("invalid option class setting: {0}")]
    Config(String),
    /// The dataset does not fit the chosen settings (e.g. a classifier on continuous actions).
    #[error("{0}")]
    Unsupported(String),
    /// Building or changing a dataset failed.
    #[error(transparent)]
    Data(#[from] concord_data::DataError),
    /// The conflict measure failed.
    #[error(transparent)]
    Conflict(#[from] concord_conflict::ConflictError),
    /// Nearest neighbours, DBSCAN or the kernel density failed.
    #[error(transparent)]
    Cluster(#[from] concord_cluster::ClusterError),
    /// An uncertainty network failed.
    #[error(transparent)]
    Uncertainty(#[from] concord_uncertainty::UncertaintyError),
}
