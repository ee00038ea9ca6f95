//! The one error type of this crate.

use concord_data::DataError;
use thiserror::Error;

/// Every way computing conflicts can fail. None of them is a panic: bad parameters and
/// mismatched inputs come back as values.
#[derive(Debug, Error)]
pub enum ConflictError {
    /// A kernel width that is not a positive finite number.
    #[error("sigma must be a positive finite number, got {0}")]
    InvalidSigma(f64),
    /// A pruning tolerance outside `(0, 1)`.
    #[error("the pruning tolerance must lie strictly between 0 and 1, got {0}")]
    InvalidTolerance(f64),
    /// A caller-supplied normaliser with the wrong number of columns.
    #[error("the {matrix} normaliser has {found} column(s), but the data has {expected}")]
    NormaliserColumns {
        /// `"states"` or `"actions"`.
        matrix: &'static str,
        /// Columns of the normaliser.
        found: usize,
        /// Columns of the data.
        expected: usize,
    },
    /// The full matrix was asked for but would be larger than the caller allowed.
    #[error(
        "the full conflict matrix for {rows} rows and {dimensions} dimension(s) has {entries} \
         entries ({megabytes} MB), above the limit of {limit}; use the streamed report, or \
         raise ConflictConfig::max_matrix_entries"
    )]
    MatrixTooLarge {
        /// Rows of the dataset.
        rows: usize,
        /// Matrices asked for (action dimensions, plus the joint one).
        dimensions: usize,
        /// `rows^2 * dimensions`.
        entries: u128,
        /// Memory those entries would take.
        megabytes: u128,
        /// The configured limit.
        limit: usize,
    },
    /// Appended rows whose columns do not match the tracked dataset.
    #[error("cannot append: the new rows have columns {found:?}, the tracked data {expected:?}")]
    AppendColumns {
        /// State then action column names of the tracked data.
        expected: Vec<String>,
        /// State then action column names of the new rows.
        found: Vec<String>,
    },
    /// An error from the dataset layer (normalisation, shapes).
    #[error(transparent)]
    Data(#[from] DataError),
}
