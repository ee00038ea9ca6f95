//! Reading and writing datasets: CSV, JSON, `.npy` and `.npz`.
//!
//! The format follows the file extension. [`read`] turns a file into a validated
//! [`Dataset`]; [`write`] writes one atomically (a temporary file in the same directory,
//! renamed over the target only when complete), and [`ensure_not_input`] is the guard that
//! keeps a command from overwriting the file it read.
//!
//! # Formats
//!
//! **CSV** (`.csv`): a header line, then one row per state-action pair. Which columns are
//! what is chosen by [`ReadOptions`]; with the defaults:
//! - the trajectory column is the first one named `trajectory`, `traj`, `episode` or `demo`
//!   (case-insensitive), the step column the first named `step`, `t` or `timestep`; both are
//!   optional (without them every row is in trajectory 0, and steps count rows within their
//!   trajectory);
//! - action columns are those whose names start with `action` or `a_`; if there are none,
//!   the last remaining column is the single action;
//! - state columns are all remaining columns.
//!
//! Cells are parsed as `f64` (the trajectory and step as non-negative integers). The file is
//! read as a stream, one record at a time, straight into the dataset's storage; unselected
//! columns are skipped unparsed. Values are written in Rust's shortest round-trip form, so
//! a CSV written and read back is bit-for-bit identical.
//!
//! **JSON** (`.json`): Concord's own schema, which keeps the action space:
//! ```json
//! {
//!   "format": "concord-dataset",
//!   "version": 1,
//!   "state_names": ["x", "y"],
//!   "action_names": ["vx"],
//!   "action_space": [{ "kind": "discrete", "levels": [-1.0, 0.0, 1.0] }],
//!   "states": [[0.1, 0.2], [0.3, 0.4]],
//!   "actions": [[1.0], [-1.0]],
//!   "trajectory": [0, 0],
//!   "step": [0, 1],
//!   "original_row": [0, 1]
//! }
//! ```
//! `action_space` (each entry `{"kind": "continuous", "low": .., "high": ..}` or
//! `{"kind": "discrete", "levels": [..]}`), `trajectory`, `step` and `original_row` are
//! optional on input. Floats round-trip exactly.
//!
//! **NumPy `.npz`**: arrays `states` (M x N), `actions` (M x K, or M for K = 1), and
//! optionally `trajectory` and `step` (length M, integer). Floats of 4 or 8 bytes and
//! integers are accepted, in C or Fortran order. Column names are not stored; they read as
//! `state_0..` and `action_0..`. Written as little-endian `f8` / `i8`, deflate-compressed.
//!
//! **NumPy `.npy`**: one 2-D array read as a table with columns `col_0..`, selected like a
//! CSV file's. Written as `[trajectory, step, states.., actions..]`, so it reads back with
//! `--states`/`--actions` naming those `col_` columns.
//!
//! For `.json` and `.npz`, [`Columns::Auto`] keeps the file's own split into states and
//! actions; names or prefixes select among all of the file's columns instead.

mod atomic;
mod csv;
mod dropin;
mod hdf5;
mod json;
pub mod lerobot;
mod lerobot_drop;
mod lerobot_stats;
mod npy;
mod select;

use std::path::{Path, PathBuf};

pub use self::atomic::{create_with, ensure_not_input, replace_with, write_with};
pub use self::dropin::{create_like_input, write_like_input};
pub use self::select::{ColumnRole, ColumnUse, steps_within};
use crate::{ActionDim, DataError, Dataset, Inference};

/// Which columns play a role.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Columns {
    /// The documented default for the format.
    #[default]
    Auto,
    /// Exactly these columns, in this order.
    Names(Vec<String>),
    /// Every column whose name starts with this prefix, in file order.
    Prefix(String),
}

impl Columns {
    /// The names chosen among `available` (in the order asked for, a prefix's in the order
    /// of `available`), `auto` for [`Columns::Auto`]; a name or prefix that matches nothing
    /// is an [`DataError::UnknownColumn`] of `source` listing what exists.
    pub(crate) fn choose(
        &self,
        source: &Path,
        available: &[String],
        auto: impl FnOnce() -> Vec<String>,
    ) -> Result<Vec<String>, DataError> {
        let unknown = |name: String| unknown_column(source, &name, available);
        let known = |names: Vec<String>| match names.iter().find(|n| !available.contains(n)) {
            Some(n) => Err(unknown(n.clone())),
            None => Ok(names),
        };
        match self {
            Columns::Auto => known(auto()),
            Columns::Names(names) => known(names.clone()),
            Columns::Prefix(prefix) => {
                let found: Vec<String> = available
                    .iter()
                    .filter(|a| a.starts_with(prefix.as_str()))
                    .cloned()
                    .collect();
                if found.is_empty() {
                    Err(unknown(format!("{prefix}*")))
                } else {
                    Ok(found)
                }
            }
        }
    }
}

/// An optional column (trajectory id, step).
#[derive(Clone, Debug, Default, PartialEq)]
pub enum OptionalColumn {
    /// Use the first column with one of the conventional names, if there is one.
    #[default]
    Auto,
    /// There is no such column.
    Absent,
    /// This column.
    Named(String),
}

/// The array names of an `.npz` archive (each stored as `NAME.npy`).
#[derive(Clone, Debug, PartialEq)]
pub struct ArrayNames {
    /// The `M x N` states (default `states`).
    pub states: String,
    /// The `M x K` (or `M`) actions (default `actions`).
    pub actions: String,
    /// Optional trajectory ids (default `trajectory`).
    pub trajectory: String,
    /// Optional steps (default `step`).
    pub step: String,
    /// Optional group (task) ids (default `group`).
    pub group: String,
}

impl Default for ArrayNames {
    fn default() -> Self {
        Self {
            states: "states".into(),
            actions: "actions".into(),
            trajectory: "trajectory".into(),
            step: "step".into(),
            group: "group".into(),
        }
    }
}

/// How [`read`] interprets a file.
#[derive(Clone, Debug, Default)]
pub struct ReadOptions {
    /// State columns.
    pub states: Columns,
    /// Action columns.
    pub actions: Columns,
    /// Trajectory id column.
    pub trajectory: OptionalColumn,
    /// Step column.
    pub step: OptionalColumn,
    /// Group (task) column.
    pub group: OptionalColumn,
    /// Array names of an `.npz` archive.
    pub arrays: ArrayNames,
    /// How action kinds are inferred where the file does not say.
    pub inference: Inference,
    /// Action kinds fixed by the caller, by column name; they win over the file and over
    /// inference. Discrete levels given here are checked on every row.
    pub action_dims: Vec<(String, ActionDim)>,
    /// Resource limits every reader checks before it allocates.
    pub limits: Limits,
}

/// What a reader may allocate for one file, checked before allocating (a file that claims
/// more fails with [`DataError::TooLarge`] instead of exhausting memory).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Bytes of values (8 per cell read) and, for JSON, of file text.
    pub max_memory: u64,
}

impl Limits {
    /// 4 GiB: 500 million values, e.g. 5 million frames of 100 columns.
    pub const DEFAULT_MAX_MEMORY: u64 = 4 << 30;

    /// Fails when `bytes` are more than the limit allows.
    pub fn check(&self, path: &Path, bytes: u64) -> Result<(), DataError> {
        if bytes > self.max_memory {
            return Err(DataError::TooLarge {
                path: path.to_path_buf(),
                needed: bytes,
                limit: self.max_memory,
            });
        }
        Ok(())
    }
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_memory: Self::DEFAULT_MAX_MEMORY,
        }
    }
}

/// The file formats, by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// `.csv`
    Csv,
    /// `.json`
    Json,
    /// `.npy`
    Npy,
    /// `.npz`
    Npz,
    /// A LeRobot dataset directory (`meta/info.json` and parquet files under `data/`).
    LeRobot,
    /// `.hdf5` / `.h5`: a robomimic or Minari file.
    Hdf5,
}

impl Format {
    /// The format of a path: a LeRobot dataset directory, or the format its extension names.
    pub fn of(path: &Path) -> Result<Self, DataError> {
        if lerobot::is_dataset(path) {
            return Ok(Format::LeRobot);
        }
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("csv") => Ok(Format::Csv),
            Some("json") => Ok(Format::Json),
            Some("npy") => Ok(Format::Npy),
            Some("npz") => Ok(Format::Npz),
            Some("hdf5" | "h5") => Ok(Format::Hdf5),
            _ => Err(DataError::UnsupportedFormat {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// A dataset as read, with the role of every column of the input and how it was decided.
#[derive(Clone, Debug)]
pub struct Loaded {
    /// The dataset.
    pub data: Dataset,
    /// Every column (or array) of the input, in input order, with its role.
    pub columns: Vec<ColumnRole>,
    /// Decisions the reader had to guess; a command shows them to the user.
    pub warnings: Vec<String>,
}

/// Reads a dataset; the extension picks the format.
///
/// A dataset read from a file must have at least 2 rows (a single row has no pair to
/// compare).
pub fn read(path: impl AsRef<Path>, options: &ReadOptions) -> Result<Dataset, DataError> {
    load(path, options).map(|loaded| loaded.data)
}

/// Reads a dataset like [`read`], and says which column plays which role and why.
pub fn load(path: impl AsRef<Path>, options: &ReadOptions) -> Result<Loaded, DataError> {
    let path = path.as_ref();
    let read = match Format::of(path)? {
        Format::Csv => csv::read(path, options),
        Format::Json => json::read(path, options).map(|r| select::with_file_roles(r, options)),
        Format::Npy => npy::read_npy(path, options),
        Format::Npz => npy::read_npz(path, options).map(|r| select::with_file_roles(r, options)),
        Format::LeRobot => lerobot::read(path, options),
        Format::Hdf5 => hdf5::read(path, options),
    };
    // Every error of a file names it, also those of the checks shared with in-memory data.
    let loaded = read.map_err(|e| match e {
        DataError::Shape(message) => format_error(path, message),
        other => other,
    })?;
    if loaded.data.len() < 2 {
        return Err(DataError::TooFewRows {
            path: path.to_path_buf(),
            rows: loaded.data.len(),
        });
    }
    Ok(loaded)
}

/// The role of every column of an in-memory table (a DataFrame), decided exactly as a
/// file's are: `header` holds the column names, `numeric` whether each holds numbers, and
/// `source` names the table in errors. Returns the roles in column order and the decisions
/// that had to be guessed.
pub fn table_roles(
    source: &Path,
    header: &[String],
    numeric: &[bool],
    options: &ReadOptions,
) -> Result<(Vec<ColumnRole>, Vec<String>), DataError> {
    let layout = select::resolve(source, header, numeric, options)?;
    Ok((layout.roles, layout.warnings))
}

/// Writes a dataset atomically; the extension picks the format.
pub fn write(path: impl AsRef<Path>, data: &Dataset) -> Result<(), DataError> {
    let path = path.as_ref();
    let format = Format::of(path)?;
    write_with(path, |out| encode(out, format, data))
}

/// Writes a dataset in `format` to `out` (`.npz` needs to seek back into what it wrote).
/// For callers that manage the file themselves, such as the CLI's output sets.
pub fn encode<W: std::io::Write + std::io::Seek>(
    out: &mut W,
    format: Format,
    data: &Dataset,
) -> std::io::Result<()> {
    match format {
        Format::Csv => csv::write(out, data),
        Format::Json => json::write(out, data),
        Format::Npy => npy::write_npy(out, data),
        Format::Npz => npy::write_npz(out, data),
        Format::LeRobot | Format::Hdf5 => Err(std::io::Error::other(
            "LeRobot datasets and HDF5 files are written back from the file they were read \
             from (same format in and out)",
        )),
    }
}

/// `source` has no column (array, key, dataset) `name`; `available` lists those it has.
pub(crate) fn unknown_column(source: &Path, name: &str, available: &[String]) -> DataError {
    DataError::UnknownColumn {
        path: source.to_path_buf(),
        name: name.to_owned(),
        available: available.to_vec(),
    }
}

fn read_error(path: &Path) -> impl FnOnce(std::io::Error) -> DataError + '_ {
    move |source| DataError::Read {
        path: path.to_path_buf(),
        source,
    }
}

/// Where `values`, laid out `width` to a row, first hold something that is not a finite
/// number: "row R, column C: V is not a finite number".
fn non_finite(values: &[f64], width: usize) -> Option<String> {
    let width = width.max(1);
    let pos = values.iter().position(|v| !v.is_finite())?;
    Some(format!(
        "row {}, column {}: {} is not a finite number",
        pos / width,
        pos % width,
        values[pos]
    ))
}

fn format_error(path: &Path, message: impl Into<String>) -> DataError {
    DataError::Format {
        path: PathBuf::from(path),
        message: message.into(),
    }
}

/// A library's message as one short line: its first line, at most 200 characters.
fn one_line(message: &str) -> String {
    let first = message.lines().next().unwrap_or_default().trim();
    let mut line: String = first.chars().take(200).collect();
    if line.len() < first.len() {
        line.push_str("...");
    }
    line
}
