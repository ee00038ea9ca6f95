//! Concord's one entry point: find and resolve conflicting demonstrations in a
//! Learning-from-Demonstration dataset. This crate is the **API boundary**: its types and
//! the published output schemas in [`schema`] change only on purpose, versioned; the crates
//! below it (`concord-data`, `concord-options`, ...) may change freely.
//!
//! Clean a file in ten lines:
//!
//! ```
//! use concord::{CleanParams, DetectorKind, ReadOptions};
//!
//! # let dir = tempfile::tempdir()?;
//! # let out = dir.path().join("cleaned.csv");
//! let data = concord::read("../../fixtures/obstacle2d_demos.csv", &ReadOptions::default())?;
//! let cleaner = CleanParams { detector: DetectorKind::Cva, seed: 1, ..CleanParams::default() }.check()?;
//! let cleaning = cleaner.clean(&data)?;
//! println!("{} option classes, {} values changed", cleaning.report.classes.len(), cleaning.report.changes.len());
//! concord::write(&out, &cleaning.data)?;
//! // Every report records the parameters that reproduce it.
//! let report = cleaning.report_view();
//! assert_eq!(report.config.seed, 1);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The pipeline starts from [`CleanParams`], checked once into a [`Cleaner`]
//! (`Params -> check() -> Valid`); a bad setting is a typed [`ConfigError`]. On a cleaner:
//! - [`Cleaner::clean`] (or [`Cleaner::clean_reporting`] with a [`Progress`] sink): one
//!   pass, returning a [`Cleaning`] — the corrected [`Dataset`], the report, per-row scores;
//! - [`Cleaner::find_conflicts`]: the same pass seen per row ([`RowConflicts`]: score per
//!   action column, `is_conflict`, option class);
//! - [`Cleaner::clean_iteratively`]: one pass after each trajectory, results in the input's
//!   row order; [`Cleaner::session`] for an interactive loop ([`Session::add_trajectory`]);
//! - [`Cleaner::audit`]: conflicts, uncertainty and the classes `clean` would form, with the
//!   network trained once.
//!
//! [`find_pairwise_conflicts`] runs the Conflict Value Algorithm alone ([`ConflictParams`]).
//! Every failure is one [`Error`], which says what step failed ("while finding the option
//! classes: ...") and whether the input is at fault ([`Error::is_input`]).
//!
//! Row identity: a [`Dataset`] carries a row id per row (`original_row`, the input file's
//! 0-based data row); results name rows by it, and a [`Session`] numbers the rows it is
//! given by arrival so ids stay unique.

mod audit;
mod clean;
mod conflict;
mod error;
mod params;
mod plane;
pub mod schema;
mod table;

pub use audit::{Audit, fit_predict};
pub use clean::{Cleaning, Pass, RowConflicts, Session};
pub use conflict::{
    ConflictParams, ConflictSettings, find_episode_conflicts, find_pairwise_conflicts, pair_radius,
};
pub use error::{ConfigError, Error};
pub use params::{
    CONSENSUS_SEEDS, CleanParams, Cleaner, DetectorKind, ReplacementKind, ResolutionKind,
    Selection, training,
};
pub use plane::{ConflictPlane, conflict_plane};
pub use table::Table;

/// The library types a [`Cleaning`] and an [`Audit`] hold.
pub use concord_conflict::ConflictReport;
/// Reading and writing files: every format `concord-data` knows, and its column options.
pub use concord_data::io::{
    ColumnRole, ColumnUse, Columns, OptionalColumn, ReadOptions, read, table_roles, write,
};
/// Progress sinks: implement [`Progress`] for a bar; [`Silent`] reports nothing.
pub use concord_data::progress::{Progress, Silent};
/// The dataset model and its pieces.
pub use concord_data::{
    ActionDim, ActionSpace, DataError, Dataset, DatasetBuilder, Inference, Matrix,
};
pub use concord_options::{CorrectionReport, RowScores};
pub use concord_uncertainty::{Method, Prediction, Training};
