//! The dataset model of Concord: states, actions, action spaces, normalisation, and the
//! file formats demonstrations arrive in.
//!
//! Every other Concord crate takes its input from here. A [`Dataset`] holds `M` state-action
//! pairs (`M x N` states, `M x K` actions, both `f64`), the trajectory and step of every row,
//! the row's index in its source file, column names, and an [`ActionSpace`] with one
//! [`ActionDim`] per action column. Construction validates everything once, so code that
//! holds a `Dataset` never re-checks for NaN, ragged rows or out-of-level actions.
//!
//! ```
//! use concord_data::{ActionDim, ActionSpace, Dataset, Matrix, Normaliser};
//!
//! let states = Matrix::from_rows(&[[0.0, 1.0], [0.5, 1.0], [1.0, 3.0]])?;
//! let actions = Matrix::from_rows(&[[-1.0], [1.0], [1.0]])?;
//! let data = Dataset::builder(states, actions)
//!     .state_names(vec!["x".into(), "y".into()])
//!     .action_names(vec!["steer".into()])
//!     .action_space(ActionSpace::new(vec![ActionDim::discrete([-1.0, 0.0, 1.0])?])?)
//!     .build()?;
//! assert_eq!((data.len(), data.state_dim(), data.action_dim()), (3, 2, 1));
//!
//! let norm = Normaliser::fit(data.states())?;
//! let unit = norm.apply(data.states())?;
//! assert_eq!(unit.row(2), &[1.0, 1.0]);
//! assert_eq!(norm.invert(&unit)?, *data.states());
//! # Ok::<(), concord_data::DataError>(())
//! ```
//!
//! Files are read and written by [`io::read`] and [`io::write`]; the formats (CSV, JSON,
//! `.npy`, `.npz`), the default column roles and the JSON schema are documented in [`io`].
//!
//! # Performance
//!
//! CSV is read as a stream straight into the dataset's buffers, which are sized from the
//! file length up front. Measured with `cargo xtask bench data` (release build, this
//! project's 2-core machine): a 1,000,000-row, 8-column CSV (76 MB) reads in 1.36 s
//! (0.73 M rows/s), and the process' peak resident memory grows by 80.3 MB for a dataset of
//! 80.0 MB (64 MB of values plus trajectory, step and row indices): 1.00x the data.
//!
//! Main types: [`Dataset`] (and [`DatasetBuilder`]), [`Matrix`], [`ActionSpace`] /
//! [`ActionDim`], [`Normaliser`], [`ColumnSummary`], [`DataError`], and the
//! [`progress::Progress`] trait through which long-running code in every crate reports.

mod action;
mod dataset;
mod error;
pub mod io;
mod matrix;
mod normalise;
pub mod progress;
mod summary;

pub use action::{ActionDim, ActionSpace, Inference};
pub use dataset::{Dataset, DatasetBuilder};
pub use error::{CellProblem, CellRef, DataError, excerpt, show_number};
pub use matrix::Matrix;
pub use normalise::Normaliser;
pub use summary::{ColumnSummary, Role};
