//! `concord inspect`: what is in a dataset file.

use clap::Args;
use concord_data::{ActionDim, ColumnSummary, Dataset};
use serde::Serialize;

use crate::args::DataArgs;
use crate::{CliError, print_report};

/// Arguments of `concord inspect`.
#[derive(Args, Debug)]
pub struct InspectArgs {
    #[command(flatten)]
    data: DataArgs,
    /// Print one JSON object instead of text (schema in the crate docs).
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Report<'a> {
    file: String,
    rows: usize,
    trajectories: usize,
    trajectory_lengths: Lengths,
    state_columns: &'a [String],
    action_columns: &'a [String],
    columns: Vec<ColumnSummary>,
    action_space: Vec<NamedDim<'a>>,
    problems: Vec<String>,
}

#[derive(Serialize)]
struct Lengths {
    min: usize,
    max: usize,
    mean: f64,
}

#[derive(Serialize)]
struct NamedDim<'a> {
    name: &'a str,
    #[serde(flatten)]
    dim: &'a ActionDim,
}

/// Runs the command.
pub fn run(args: &InspectArgs) -> Result<(), CliError> {
    let data = args.data.read()?;
    let report = report(&args.data.file.display().to_string(), &data);
    print_report(args.json, &report, print_text)
}

fn report<'a>(file: &str, data: &'a Dataset) -> Report<'a> {
    let lengths: Vec<usize> = data
        .trajectory_rows()
        .iter()
        .map(|(_, rows)| rows.len())
        .collect();
    Report {
        file: file.to_owned(),
        rows: data.len(),
        trajectories: lengths.len(),
        trajectory_lengths: Lengths {
            min: lengths.iter().copied().min().unwrap_or(0),
            max: lengths.iter().copied().max().unwrap_or(0),
            mean: data.len() as f64 / lengths.len().max(1) as f64,
        },
        state_columns: data.state_names(),
        action_columns: data.action_names(),
        columns: data.summary(),
        action_space: data
            .action_names()
            .iter()
            .zip(data.action_space().dims())
            .map(|(name, dim)| NamedDim { name, dim })
            .collect(),
        problems: data.problems(),
    }
}

fn print_text(r: &Report<'_>) {
    println!("{}", r.file);
    println!(
        "  {} rows in {} trajectories ({}..{} rows each, mean {:.1})",
        r.rows,
        r.trajectories,
        r.trajectory_lengths.min,
        r.trajectory_lengths.max,
        r.trajectory_lengths.mean
    );
    println!();
    println!(
        "  {:<16} {:<7} {:>12} {:>12} {:>12} {:>12}",
        "column", "role", "min", "max", "mean", "std"
    );
    for c in &r.columns {
        let role = match c.role {
            concord_data::Role::State => "state",
            concord_data::Role::Action => "action",
        };
        println!(
            "  {:<16} {:<7} {:>12.6} {:>12.6} {:>12.6} {:>12.6}",
            c.name, role, c.min, c.max, c.mean, c.std
        );
    }
    println!();
    println!("  action space:");
    for d in &r.action_space {
        match d.dim {
            ActionDim::Continuous { low, high } => {
                println!("    {:<16} continuous [{low}, {high}]", d.name);
            }
            ActionDim::Discrete { levels } => {
                let levels: Vec<String> = levels.iter().map(f64::to_string).collect();
                println!("    {:<16} discrete {{{}}}", d.name, levels.join(", "));
            }
        }
    }
    println!();
    if r.problems.is_empty() {
        println!("  no problems found");
    } else {
        println!("  problems:");
        for p in &r.problems {
            println!("    - {p}");
        }
    }
}
