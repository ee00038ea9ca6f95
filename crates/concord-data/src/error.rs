//! The one error type of this crate.

use std::fmt;
use std::path::PathBuf;

use thiserror::Error;

/// Where a bad value sits: in a file (1-based line and column, like an editor shows them) or
/// in an in-memory matrix (0-based row and column, like the code indexes them).
#[derive(Clone, Debug, PartialEq)]
pub enum CellRef {
    /// A cell of a file.
    File {
        /// The file.
        path: PathBuf,
        /// 1-based line number in the file (the header is line 1 of a CSV file).
        line: u64,
        /// 1-based column (field) number.
        column: usize,
        /// The column's name.
        name: String,
    },
    /// A cell of an in-memory matrix.
    Memory {
        /// Which matrix: `"states"` or `"actions"`.
        matrix: &'static str,
        /// 0-based row.
        row: usize,
        /// 0-based column.
        column: usize,
        /// The column's name.
        name: String,
    },
}

impl fmt::Display for CellRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CellRef::File {
                path,
                line,
                column,
                name,
            } => write!(f, "{}:{line}:{column}: column '{name}'", path.display()),
            CellRef::Memory {
                matrix,
                row,
                column,
                name,
            } => write!(f, "{matrix} row {row}, column {column} ('{name}')"),
        }
    }
}

/// What is wrong with one cell.
#[derive(Clone, Debug, PartialEq)]
pub enum CellProblem {
    /// The text does not parse as a number.
    NotNumeric(String),
    /// NaN or an infinity.
    NotFinite(f64),
    /// A discrete action that is not one of its dimension's levels.
    NotALevel {
        /// The value found.
        value: f64,
        /// The allowed levels.
        levels: Vec<f64>,
    },
    /// A trajectory id or step that is not a non-negative integer.
    NotAnIndex(String),
}

impl fmt::Display for CellProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CellProblem::NotNumeric(text) => write!(f, "{} is not a number", excerpt(text)),
            CellProblem::NotFinite(v) => write!(f, "{v} is not a finite number"),
            CellProblem::NotALevel { value, levels } => {
                let levels: Vec<String> = levels.iter().map(|&l| show_number(l)).collect();
                write!(
                    f,
                    "action {} is not one of the levels [{}]",
                    show_number(*value),
                    levels.join(", ")
                )
            }
            CellProblem::NotAnIndex(text) => {
                write!(f, "{} is not a non-negative integer", excerpt(text))
            }
        }
    }
}

/// A number as a message shows it: as written in the usual range, else in scientific
/// notation with the shortest digits that identify it (never 309 digits for `1.7e308`).
pub fn show_number(v: f64) -> String {
    let magnitude = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-4..1e9).contains(&magnitude) {
        let plain = format!("{v}");
        if plain.len() <= 16 {
            return plain;
        }
        return format!("{v:.6}").trim_end_matches('0').to_owned();
    }
    format!("{v:e}")
}

/// A size in bytes as a message shows it: `512 bytes`, `1.5 KiB`, `64.0 MiB`, `4.0 GiB`.
pub fn show_bytes(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["KiB", "MiB", "GiB", "TiB", "PiB"];
    if bytes < 1024 {
        return format!("{bytes} bytes");
    }
    let mut value = bytes as f64 / 1024.0;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    format!("{value:.1} {}", UNITS[unit])
}

/// Text from a file as a message quotes it: in quotes, control characters escaped, at most
/// 40 characters (then `...` and the full length), so one bad cell never floods a terminal.
pub fn excerpt(text: &str) -> String {
    const MAX: usize = 40;
    let chars = text.chars().count();
    let shown: String = text
        .chars()
        .take(MAX)
        .flat_map(char::escape_default)
        .collect();
    if chars > MAX {
        let hint = if text.contains('"') || text.contains('\n') {
            "; an unclosed quote?"
        } else {
            ""
        };
        format!("'{shown}...' ({} bytes{hint})", text.len())
    } else {
        format!("'{shown}'")
    }
}

/// Every way reading, building or writing a dataset can fail.
#[derive(Debug, Error)]
pub enum DataError {
    /// The file cannot be opened or read.
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },
    /// The file cannot be written.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },
    /// The file has no content at all.
    #[error("{}:1: the file is empty", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// A CSV file with a header line and nothing after it.
    #[error("{}:2: the file has a header but no data rows", path.display())]
    HeaderOnly {
        /// The file.
        path: PathBuf,
    },
    /// Fewer rows than any conflict needs (a pair).
    #[error("{}: {rows} data row(s); a dataset needs at least 2", path.display())]
    TooFewRows {
        /// The file.
        path: PathBuf,
        /// Rows found.
        rows: usize,
    },
    /// One bad cell.
    #[error("{at}: {problem}")]
    Cell {
        /// Where.
        at: CellRef,
        /// What.
        problem: CellProblem,
    },
    /// A CSV row with a different number of fields than the header.
    #[error("{}:{line}: {found} field(s), but the header has {expected}", path.display())]
    Ragged {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Fields in the header.
        expected: usize,
        /// Fields in this row.
        found: usize,
    },
    /// A column asked for by name that the file does not have.
    #[error("{}:1: unknown column '{name}'; available: {}", path.display(), available.join(", "))]
    UnknownColumn {
        /// The file.
        path: PathBuf,
        /// The name asked for.
        name: String,
        /// The columns the file has.
        available: Vec<String>,
    },
    /// An action kind declared for a column that is not an action.
    #[error("{}: no action column '{name}' to declare (action columns: {})", path.display(), actions.join(", "))]
    UnknownAction {
        /// The file.
        path: PathBuf,
        /// The name or `prefix*` pattern declared.
        name: String,
        /// The action columns the file has.
        actions: Vec<String>,
    },
    /// Arrays (of an `.npz`/JSON file) whose lengths disagree.
    #[error("{}: '{array}' has {found} rows, but '{reference}' has {expected}", path.display())]
    LengthMismatch {
        /// The file.
        path: PathBuf,
        /// The array with the odd length.
        array: String,
        /// Its length.
        found: usize,
        /// The array it is compared with.
        reference: String,
        /// That array's length.
        expected: usize,
    },
    /// A file whose structure is not what its format requires.
    #[error("{}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, with line and column where the parser knows them.
        message: String,
    },
    /// An extension this crate cannot read or write.
    #[error("{}: unsupported file type (use .csv, .json, .npy, .npz, .hdf5/.h5, or a LeRobot dataset directory)", path.display())]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
    },
    /// Writing would replace one of the inputs.
    #[error("{}: refusing to overwrite an input file (pass --force to allow it)", path.display())]
    WouldOverwriteInput {
        /// The output path.
        path: PathBuf,
    },
    /// A file that would need more memory than the caller allows
    /// ([`crate::io::Limits::max_memory`]).
    #[error(
        "{}: needs {} of memory, more than the limit of {} (raise it with --max-memory)",
        path.display(),
        show_bytes(*needed),
        show_bytes(*limit)
    )]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Bytes the data would take.
        needed: u64,
        /// The limit, in bytes.
        limit: u64,
    },
    /// In-memory parts that do not fit together (lengths, dimensions, names).
    #[error("invalid dataset: {0}")]
    Shape(String),
}
