//! `cargo xtask`: Concord's project automation (benchmarks, the thesis reproduction, every
//! test, fuzzing), as a Rust binary instead of scattered scripts.
//!
//! ```text
//! cargo xtask bench [NAME...] [--out DIR] [--quick]
//! cargo xtask reproduce [--quick] [--out DIR] [--only NAME...] [--sensitivity]
//! cargo xtask test
//! cargo xtask fuzz [READER...] [--seconds S] [--runs N] [--seed S] [--out DIR]
//! ```
//!
//! `cargo xtask test` runs every test, Rust and Python (see `test.rs`).
//!
//! The `xtask` alias (`.cargo/config.toml`) builds this binary in the dev profile, so that
//! `cargo xtask test` shares its compiled crates with the `cargo test --workspace` it runs
//! (a release build of the workspace beside the test build took CI several minutes for
//! nothing). Benchmarks, the reproduction and fuzzing measure optimised code: started from a
//! dev build, they run `cargo run --release --package xtask` with the same arguments
//! (unless `CONCORD_XTASK_IN_PLACE` is set, as the tests that run this binary do).
//!
//! Each benchmark writes `DIR/<name>.json` (default `target/concord-bench/`) and prints a
//! short summary. Figures are ratios measured within one run where a comparison is the
//! point (tiled vs naive, parallel vs serial), plus absolute wall times for the record.

mod bench;
mod fuzz;
mod reproduce;
mod test;

use std::path::PathBuf;
use std::process::{self, ExitCode};

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "xtask", about = "Concord project automation")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run benchmarks and write their figures as JSON.
    Bench {
        /// Benchmarks to run (default: all). One of: the names `cargo xtask bench --list` shows.
        names: Vec<String>,
        /// Directory for the JSON results.
        #[arg(long, default_value = "target/concord-bench")]
        out: PathBuf,
        /// Smaller sizes, for a smoke run.
        #[arg(long)]
        quick: bool,
        /// Only this case of a benchmark with named cases (repeatable; `pipeline`: 1k, 30k,
        /// 300k, 30k-38x24, 100k-38x24, 300k-38x24, 3M, iterative).
        #[arg(long = "case", value_name = "CASE")]
        cases: Vec<String>,
        /// List the benchmarks and exit.
        #[arg(long)]
        list: bool,
    },
    /// Regenerate the thesis' tables from fixed seeds and check its claims (exit non-zero
    /// when a check fails).
    Reproduce {
        /// Fewer datasets and seeds: a smoke run well under a minute.
        #[arg(long)]
        quick: bool,
        /// Directory for the JSON results.
        #[arg(long, default_value = "target/concord-reproduce")]
        out: PathBuf,
        /// Only these reproductions (e.g. table4_3); default: all.
        #[arg(long, num_args = 1..)]
        only: Vec<String>,
        /// Instead of judging the checks, run every reproduction also on data drawn with
        /// shifted seeds and fail when a check's measured value does not depend on the data
        /// (writes DIR/sensitivity.json).
        #[arg(long)]
        sensitivity: bool,
    },
    /// Every test: `cargo test --workspace`, then the Python package built with maturin
    /// into a cached virtual environment and its pytest suite.
    Test,
    /// Mutation-fuzz the dataset readers (csv, json, npy, npz); fails on any crash or hang.
    Fuzz {
        /// Readers to fuzz (default: all).
        readers: Vec<String>,
        /// Seconds per reader.
        #[arg(long, default_value_t = 60.0)]
        seconds: f64,
        /// At most this many inputs per reader.
        #[arg(long, default_value_t = u64::MAX)]
        runs: u64,
        /// Seed of the mutations.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Directory for fuzz.json and crashing inputs.
        #[arg(long, default_value = "target/concord-fuzz")]
        out: PathBuf,
    },
}

impl Command {
    /// Whether the command measures or exercises the code at speed: every command but
    /// `test` (whose tests run in the dev profile anyway) and `bench --list`.
    fn wants_release(&self) -> bool {
        !matches!(self, Command::Test | Command::Bench { list: true, .. })
    }
}

/// Set: run in this build whatever its profile. The release build [`in_release`] starts
/// gets it (a release profile with debug assertions would otherwise start itself again and
/// again), and so do the tests that run this binary (they test the build they made).
const IN_PLACE: &str = "CONCORD_XTASK_IN_PLACE";

fn main() -> ExitCode {
    let cli = Cli::parse();
    if cfg!(debug_assertions) && cli.command.wants_release() && std::env::var_os(IN_PLACE).is_none()
    {
        return in_release();
    }
    let result = match cli.command {
        Command::Bench {
            names,
            out,
            quick,
            cases,
            list,
        } => bench::run(&names, &out, bench::Options { quick, cases }, list),
        Command::Reproduce {
            quick,
            out,
            only,
            sensitivity,
        } => {
            if sensitivity {
                reproduce::sensitivity::run(&only, &out, quick)
            } else {
                reproduce::run(&only, &out, quick)
            }
        }
        Command::Test => test::run(),
        Command::Fuzz {
            readers,
            seconds,
            runs,
            seed,
            out,
        } => fuzz_budget(seconds, runs, seed)
            .and_then(|budget| fuzz::run(&readers, &out, &budget, std::path::Path::new("."))),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Runs this invocation again as a release build (`cargo run --release --package xtask`,
/// same arguments, same working directory and environment) and exits as it does. Flags
/// given to cargo itself (`cargo --offline xtask ...`) do not reach that build; their
/// environment variables (`CARGO_NET_OFFLINE=true`) do.
fn in_release() -> ExitCode {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let status = process::Command::new(cargo)
        .args(["run", "--release", "--package", "xtask", "--"])
        .args(std::env::args_os().skip(1))
        .env(IN_PLACE, "1")
        .status();
    match status {
        Ok(status) if status.success() => ExitCode::SUCCESS,
        Ok(status) => {
            // Killed by a signal: 128 + its number, as a shell reports it.
            #[cfg(unix)]
            let signal = std::os::unix::process::ExitStatusExt::signal(&status).map(|s| 128 + s);
            #[cfg(not(unix))]
            let signal = None;
            let code = status.code().or(signal).and_then(|c| u8::try_from(c).ok());
            ExitCode::from(code.unwrap_or(1).max(1))
        }
        Err(e) => {
            eprintln!("xtask: cargo run --release --package xtask: cannot start: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The entries of `all` named in `names`, in that order (every entry when `names` is empty);
/// an unknown name is an error that lists the known ones.
fn select<'a, T>(
    all: &'a [T],
    names: &[String],
    name: fn(&T) -> &'static str,
    what: &str,
) -> Result<Vec<&'a T>, String> {
    if names.is_empty() {
        return Ok(all.iter().collect());
    }
    names
        .iter()
        .map(|n| {
            all.iter().find(|t| name(t) == n).ok_or_else(|| {
                let known: Vec<_> = all.iter().map(name).collect();
                format!("unknown {what} '{n}'; known: {}", known.join(", "))
            })
        })
        .collect()
}

fn fuzz_budget(seconds: f64, max_runs: u64, seed: u64) -> Result<fuzz::Budget, String> {
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(format!("--seconds {seconds}: expected a positive number"));
    }
    Ok(fuzz::Budget {
        per_reader: std::time::Duration::from_secs_f64(seconds),
        max_runs,
        seed,
    })
}
