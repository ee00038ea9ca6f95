//! `concord`: find and resolve conflicting demonstrations in Learning-from-Demonstration
//! datasets.
//!
//! ```text
//! concord inspect FILE [--states COLS] [--actions COLS] [--json]
//! concord conflict FILE [--states COLS] [--actions COLS] [--sigma S] [--joint] [--top K] [--json] [--pruned TOL]
//! concord uncertainty FILE --method split|anchored|dropout|ensemble [--epochs E] [--seed S] [--top K] [--json]
//! concord demo [--out DIR]
//! concord audit FILE --report DIR [--sigma S] [--top K] [--epochs E] [--seed S]
//! concord verify OUT [--json]
//! concord clean FILE -o OUT [--detector ue|cva|consensus|classifier] [--threshold T|auto] [--mf F]
//!               [--select greedy|proportional|kde] [--seed S] [--iterative] [--velocity A=S,...] [--json]
//! ```
//!
//! Every command that reads a dataset takes the same input options (see
//! `concord inspect --help`): `--states`/`--actions` as comma-separated column names or a
//! prefix ending in `*`, `--trajectory`/`--step` to name those columns (or `none`), and
//! `--discrete COL=LEVELS` / `--continuous COL=LOW,HIGH` to fix an action column's kind.
//!
//! Exit codes: 0 on success; 2 on a usage or input error, with one line on stderr that names
//! the file, and the line and column where there is one; 1 on any other failure.
//!
//! # `concord inspect --json`
//!
//! One JSON object, stable across releases (keys may be added, never removed or renamed):
//!
//! | key | type | meaning |
//! |---|---|---|
//! | `file` | string | the path as given |
//! | `rows` | integer | number of state-action pairs |
//! | `trajectories` | integer | number of distinct trajectory ids |
//! | `groups` | integer | number of distinct groups (tasks) |
//! | `roles` | array | every input column in input order: `name`, `role` (`state`/`action`/`trajectory`/`step`/`group`/`unused`), `reason` (how the role was decided) |
//! | `warnings` | array of strings | roles the reader had to guess (also printed on stderr by every command) |
//! | `trajectory_lengths` | object | `min`, `max`, `mean` rows per trajectory |
//! | `state_columns`, `action_columns` | array of strings | the column names of each role |
//! | `columns` | array | per column: `name`, `role` (`state`/`action`), `min`, `max`, `mean`, `std` (population) |
//! | `action_space` | array | per action column: `name`, `kind` (`continuous` with `low`, `high`; or `discrete` with `levels`) |
//! | `problems` | array of strings | validation problems that do not stop reading (empty when none) |

mod args;
mod audit;
mod clean;
mod conflict;
mod demo;
mod inspect;
mod output;
mod progress;
mod uncertainty;

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use thiserror::Error;

/// Why a command failed, and so which exit code it gets.
#[derive(Debug, Error)]
pub enum CliError {
    /// Bad input data (exit code 2).
    #[error(transparent)]
    Data(#[from] concord_data::DataError),
    /// A bad combination of arguments (exit code 2).
    #[error("{0}")]
    Usage(String),
    /// Output that could not be produced (exit code 1).
    #[error("{0}")]
    Output(String),
}

impl From<concord::Error> for CliError {
    /// Bad data stays a data error; bad settings are usage errors; the rest failed output.
    fn from(e: concord::Error) -> Self {
        match e {
            concord::Error::Data(d) => CliError::Data(d),
            e if e.is_input() => CliError::Usage(e.to_string()),
            e => CliError::Output(e.to_string()),
        }
    }
}

impl CliError {
    fn exit_code(&self) -> u8 {
        match self {
            CliError::Data(concord_data::DataError::Write { .. }) | CliError::Output(_) => 1,
            CliError::Data(_) | CliError::Usage(_) => 2,
        }
    }
}

#[derive(Parser)]
#[command(
    name = "concord",
    version,
    about = "Find and resolve conflicting demonstrations"
)]
struct Cli {
    /// No progress output (the same as --progress never).
    #[arg(long, global = true)]
    quiet: bool,
    /// Progress on stderr: 'auto' draws a bar on a terminal and, elsewhere (a pipe, CI, a
    /// notebook), prints a plain line every 10 s once work runs longer than that; 'always'
    /// also prints plain lines from the start; 'never' prints none.
    #[arg(long, global = true, value_enum, default_value = "auto")]
    progress: progress::When,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Rows, columns, trajectories, per-column statistics, action space and problems.
    #[command(allow_negative_numbers = true)]
    Inspect(inspect::InspectArgs),
    /// Conflicting demonstrations: per action dimension the matrix mean, per-row maxima and
    /// means, and the most conflicting pairs (Conflict Value Algorithm).
    #[command(allow_negative_numbers = true)]
    Conflict(conflict::ConflictArgs),
    /// Per row and action dimension, a network's predicted mean and variance (split network:
    /// high variance marks conflicting demonstrations; JSON schema in `uncertainty.rs`).
    #[command(allow_negative_numbers = true)]
    Uncertainty(uncertainty::UncertaintyArgs),
    /// Find the option classes (clusters of conflicting demonstrations), give each one
    /// label, and write the corrected dataset, its changes (CSV) and a report (JSON).
    #[command(allow_negative_numbers = true)]
    Clean(clean::CleanArgs),
    /// The whole pipeline on built-in Obstacle2D data: conflicts, cleaning, and behavioural
    /// cloning on the dirty and the cleaned demonstrations, evaluated side by side.
    #[command(allow_negative_numbers = true)]
    Demo(demo::DemoArgs),
    /// Conflicts, uncertainty and the option classes `clean` would form, without changing
    /// the file: `audit.json`, per row `points.csv`, and an HTML page with SVG plots in
    /// `--report DIR`.
    #[command(allow_negative_numbers = true)]
    Audit(audit::AuditArgs),
    /// Check that an output set is whole (`clean`'s data and change log, or an audit's
    /// directory): its members match the sizes and SHA-256 hashes its report carries (exit 2
    /// naming the file that differs).
    #[command(allow_negative_numbers = true)]
    Verify(output::VerifyArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let when = if cli.quiet {
        progress::When::Never
    } else {
        cli.progress
    };
    let result = match &cli.command {
        Command::Inspect(args) => inspect::run(args),
        Command::Conflict(args) => conflict::run(args, when),
        Command::Uncertainty(args) => uncertainty::run(args, when),
        Command::Clean(args) => clean::run(args, when),
        Command::Demo(args) => demo::run(args, when),
        Command::Audit(args) => audit::run(args, when),
        Command::Verify(args) => output::run_verify(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("concord: error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// Prints a value as pretty JSON on stdout.
/// Prints `value` as pretty JSON with `--json`, otherwise as `text` renders it.
fn print_report<T: serde::Serialize>(
    json: bool,
    value: &T,
    text: impl FnOnce(&T),
) -> Result<(), CliError> {
    if json {
        let text =
            serde_json::to_string_pretty(value).map_err(|e| CliError::Output(e.to_string()))?;
        println!("{text}");
    } else {
        text(value);
    }
    Ok(())
}
