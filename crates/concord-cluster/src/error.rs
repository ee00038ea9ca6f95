//! The one error type of this crate.

use thiserror::Error;

/// Everything that can go wrong in `concord-cluster`: invalid parameters and invalid input
/// values. Every message names the offending parameter, row, column or index.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ClusterError {
    /// A state value is NaN or infinite.
    #[error("state row {row}, column {column} is not finite ({value})")]
    NonFiniteState {
        /// Row of the offending value.
        row: usize,
        /// Column of the offending value.
        column: usize,
        /// The value itself.
        value: f64,
    },
    /// A query point has a different number of coordinates than the indexed states.
    #[error("query point has {got} coordinates, the index holds {expected}-dimensional states")]
    DimensionMismatch {
        /// Number of columns of the indexed states.
        expected: usize,
        /// Number of coordinates of the query.
        got: usize,
    },
    /// A query point has a NaN or infinite coordinate.
    #[error("query coordinate {index} is not finite ({value})")]
    NonFiniteQuery {
        /// Coordinate index.
        index: usize,
        /// The value itself.
        value: f64,
    },
    /// A search radius or DBSCAN `eps` is negative, NaN or infinite.
    #[error("{name} must be finite and >= 0, got {value}")]
    InvalidRadius {
        /// Which parameter (`eps` or `radius`).
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// DBSCAN `min_pts` is zero.
    #[error("min_pts must be at least 1 (the point itself counts), got 0")]
    InvalidMinPts,
    /// A partition's `max_core_rows` is zero.
    #[error("max_core_rows must be at least 1, got 0")]
    InvalidPartSize,
    /// The group keys of a partition do not match the rows.
    #[error("{rows} state rows but {groups} group keys")]
    GroupCount {
        /// Number of state rows.
        rows: usize,
        /// Number of group keys given.
        groups: usize,
    },
    /// The mean nearest-neighbour distance needs at least two rows.
    #[error("mean nearest-neighbour distance needs at least 2 rows, got {rows}")]
    TooFewRows {
        /// Number of rows given.
        rows: usize,
    },
    /// A kernel density was asked for without samples.
    #[error("kernel density needs at least one sample")]
    NoSamples,
    /// A density sample is NaN or infinite.
    #[error("sample {index} is not finite ({value})")]
    NonFiniteSample {
        /// Index of the sample.
        index: usize,
        /// The value itself.
        value: f64,
    },
    /// Samples and weights differ in length.
    #[error("{samples} samples but {weights} weights")]
    WeightCount {
        /// Number of samples.
        samples: usize,
        /// Number of weights.
        weights: usize,
    },
    /// A weight is negative, NaN or infinite.
    #[error("weight {index} must be finite and >= 0, got {value}")]
    InvalidWeight {
        /// Index of the weight.
        index: usize,
        /// The value itself.
        value: f64,
    },
    /// All weights are zero.
    #[error("the weights sum to zero")]
    ZeroTotalWeight,
    /// An explicit bandwidth is not finite and positive.
    #[error("bandwidth must be finite and > 0, got {0}")]
    InvalidBandwidth(f64),
    /// A bandwidth rule (Scott, Silverman) met samples without spread.
    #[error(
        "the {rule} bandwidth rule needs samples with positive spread \
         (effective sample size {effective_n}, standard deviation {std_dev})"
    )]
    DegenerateSamples {
        /// The rule (`Scott` or `Silverman`).
        rule: &'static str,
        /// Kish's effective sample size `(sum w)^2 / sum w^2`.
        effective_n: f64,
        /// Weighted standard deviation of the samples.
        std_dev: f64,
    },
    /// A grid with non-finite or out-of-order endpoints, or fewer than two points.
    #[error("invalid grid from {low} to {high} with {n} points: {reason}")]
    InvalidGrid {
        /// Lower endpoint.
        low: f64,
        /// Upper endpoint.
        high: f64,
        /// Number of points.
        n: usize,
        /// What is wrong.
        reason: &'static str,
    },
    /// A curve value handed to peak detection is NaN or infinite.
    #[error("curve value {index} is not finite ({value})")]
    NonFiniteCurve {
        /// Index of the value.
        index: usize,
        /// The value itself.
        value: f64,
    },
    /// A peak threshold is NaN.
    #[error("{name} threshold is invalid: {value}")]
    InvalidThreshold {
        /// Which threshold (`min_height` or `min_prominence`).
        name: &'static str,
        /// The value given.
        value: f64,
    },
}
