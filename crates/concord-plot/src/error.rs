//! The crate's one error type.

use thiserror::Error;

/// Why a figure could not be rendered. Every message names the figure and, where
/// it applies, the panel (1-based, with its title) and the layer (1-based, with its kind and
/// legend label), so a reproduction author can find the offending series.
#[derive(Debug, Error)]
pub enum PlotError {
    /// The figure has no panels.
    #[error("figure `{figure}` has no panels")]
    NoPanels {
        /// The figure's name.
        figure: String,
    },
    /// `columns` is 0.
    #[error("figure `{figure}` has 0 columns (need at least 1)")]
    NoColumns {
        /// The figure's name.
        figure: String,
    },
    /// Two series of one layer that must be equally long are not.
    #[error("{at}: `{field}` has {found} entries but `{reference}` has {expected}")]
    LengthMismatch {
        /// Figure, panel and layer.
        at: String,
        /// The shorter or longer series.
        field: &'static str,
        /// The series it is measured against.
        reference: &'static str,
        /// Length of `reference`.
        expected: usize,
        /// Length of `field`.
        found: usize,
    },
    /// A fixed axis or colour-scale range that is not finite or not increasing.
    #[error("{at}: range ({low}, {high}) must be finite with low < high")]
    InvalidRange {
        /// Figure, panel and the axis or layer the range belongs to.
        at: String,
        /// Lower end as given.
        low: f64,
        /// Upper end as given.
        high: f64,
    },
    /// A bar width that is not finite and positive.
    #[error("{at}: bar width {width} must be finite and positive")]
    InvalidWidth {
        /// Figure, panel and layer.
        at: String,
        /// The width as given.
        width: f64,
    },
    /// The drawing backend failed (it writes into memory, so this is not expected).
    #[error("figure `{figure}`: drawing failed: {message}")]
    Draw {
        /// The figure's name.
        figure: String,
        /// The backend's message.
        message: String,
    },
}
