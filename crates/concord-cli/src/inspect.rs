//! `concord inspect`: what is in a dataset file.

use clap::Args;
use concord_data::io::{ColumnRole, Loaded};
use concord_data::{ActionDim, ColumnSummary};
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
    groups: usize,
    trajectory_lengths: Lengths,
    roles: &'a [ColumnRole],
    warnings: &'a [String],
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
    let loaded = args.data.load()?;
    let report = report(&args.data.file.display().to_string(), &loaded);
    print_report(args.json, &report, print_text)
}

fn report<'a>(file: &str, loaded: &'a Loaded) -> Report<'a> {
    let data = &loaded.data;
    let groups: std::collections::HashSet<u32> = data.group().iter().copied().collect();
    let lengths: Vec<usize> = data
        .trajectory_rows()
        .iter()
        .map(|(_, rows)| rows.len())
        .collect();
    Report {
        file: file.to_owned(),
        rows: data.len(),
        trajectories: lengths.len(),
        groups: groups.len(),
        roles: &loaded.columns,
        warnings: &loaded.warnings,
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
    if r.groups > 1 {
        println!("  {} groups (tasks)", r.groups);
    }
    println!();
    let w = r
        .roles
        .iter()
        .map(|c| c.name.len())
        .max()
        .unwrap_or(0)
        .max(16);
    println!("  {:<w$} {:<10} how it was decided", "input column", "role");
    for c in r.roles {
        let role = serde_json::to_value(c.used_as).map_or_else(
            |_| String::new(),
            |v| v.as_str().unwrap_or_default().to_owned(),
        );
        println!("  {:<w$} {:<10} {}", c.name, role, c.reason);
    }
    println!();
    let w = r
        .columns
        .iter()
        .map(|c| c.name.len())
        .max()
        .unwrap_or(0)
        .max(16);
    println!(
        "  {:<w$} {:<7} {:>12} {:>12} {:>12} {:>12}",
        "column", "role", "min", "max", "mean", "std"
    );
    for c in &r.columns {
        let role = match c.role {
            concord_data::Role::State => "state",
            concord_data::Role::Action => "action",
        };
        println!(
            "  {:<w$} {:<7} {:>12.6} {:>12.6} {:>12.6} {:>12.6}",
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
    for w in r.warnings {
        println!("  guessed: {w}");
    }
    if r.problems.is_empty() {
        println!("  no problems found");
    } else {
        println!("  problems:");
        for p in &r.problems {
            println!("    - {p}");
        }
    }
}
