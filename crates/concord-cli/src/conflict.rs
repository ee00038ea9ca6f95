//! `concord conflict`: which demonstrations contradict each other, by the Conflict Value
//! Algorithm (Ledesma et al. 2018; `docs/conflict.md`).
//!
//! Two rows conflict when their states are close (RMS distance on `[0, 1]`-normalised
//! columns, weighed by `exp(-delta^2 / (2 sigma^2))`) and their actions differ. The text
//! output lists, per action column, the matrix mean (the thesis' dataset-level figure), the
//! largest per-row conflict, and the most conflicting pairs with their rows (0-based data
//! rows of the input file) and trajectories, then which episodes conflict with which and how
//! strongly (opposing actions at nearby states, as `concord clean` reports them).
//!
//! # `concord conflict --json`
//!
//! One JSON object: `file`, then `concord::schema::Conflicts` (versioned by its
//! `schema_version`, pinned by `fixtures/schema/conflict-v1.json`; keys may be added within
//! a version, never removed or renamed).
//! Row indices `i`, `j` and `point_partner` are 0-based positions in the dataset as read;
//! `original_i`/`original_j` are the rows of the input file they came from.
//!
//! | key | type | meaning |
//! |---|---|---|
//! | `file` | string | the path as given |
//! | `schema_version` | integer | `1` |
//! | `sigma` | number | the kernel width used |
//! | `rows` | integer | number of state-action pairs `M` |
//! | `mode` | string | `exact` or `pruned` |
//! | `tolerance` | number or null | the pruning tolerance (`null` when exact) |
//! | `evaluated_pairs` | integer | unordered pairs computed: `M (M - 1) / 2` when exact |
//! | `dimensions` | array | one object per action column, in column order (below) |
//! | `joint` | object or null | the same object for the joint measure (`--joint`), else `null` |
//! | `episode_conflicts` | array | which episodes conflict with which: per pair of trajectories with opposing actions (opposite signs, both of magnitude >= 0.5) at states within 1.5 mean step lengths, of one task, `episode`, `other`, `pairs`, `rows`, `other_rows`, `share`, `dimensions`, most pairs first (the library's `episode_conflicts`, as in `concord clean`) |
//!
//! Each dimension object:
//!
//! | key | type | meaning |
//! |---|---|---|
//! | `name` | string | the action column, or `joint` |
//! | `matrix_mean` | number | mean of all `M x M` conflicts, diagonal zeros included |
//! | `max` | number | the largest `point_max` |
//! | `point_max` | array of numbers | per row, the largest conflict with any other row |
//! | `point_partner` | array of integers or nulls | per row, the row attaining `point_max` (`null` if none was evaluated) |
//! | `point_mean` | array of numbers | per row, the mean conflict with the `M - 1` other rows |
//! | `top_pairs` | array | the `--top` most conflicting pairs, highest first: `i`, `j` (`i < j`), `conflict`, `original_i`, `original_j`, `trajectory_i`, `trajectory_j` |
//! | `error_bound` | object | how far each output may lie below its exact value: `point_max`, `point_mean`, `matrix_mean`, and `exact_above` (top pairs at or above it are exactly the true ones); all 0 when exact |

use clap::Args;
use concord::schema::{DimensionConflicts, Pair};
use concord_conflict::{
    ConflictConfig, ConflictError, Mode, Normalisation, Sigma, Tolerance, conflict_report,
};
use serde::Serialize;

use crate::args::DataArgs;
use crate::clean::print_episode_conflicts;
use crate::{CliError, print_report, progress};

/// Arguments of `concord conflict`.
#[derive(Args, Debug)]
pub struct ConflictArgs {
    #[command(flatten)]
    data: DataArgs,
    /// Width of the state weight exp(-delta^2 / (2 sigma^2)), in normalised RMS state
    /// distance (the thesis uses 0.1).
    #[arg(long, value_name = "S", default_value_t = Sigma::DEFAULT.get())]
    sigma: f64,
    /// Also measure the joint conflict over all action columns, ||y_i - y_j|| / sqrt(K).
    #[arg(long)]
    joint: bool,
    /// How many of the most conflicting pairs to list per dimension.
    #[arg(long, value_name = "K", default_value_t = 5)]
    top: usize,
    /// Print one JSON object instead of text (schema: the docs of src/conflict.rs).
    #[arg(long)]
    json: bool,
    /// Skip pairs whose state weight is below TOL (0 < TOL < 1), found by a spatial index:
    /// faster on large files; every output then states its error bound.
    #[arg(long, value_name = "TOL")]
    pruned: Option<f64>,
}

/// `conflict --json`: the file, then the published [`concord::schema::Conflicts`].
#[derive(Serialize)]
struct Output {
    file: String,
    #[serde(flatten)]
    conflicts: concord::schema::Conflicts,
}

/// Runs the command; `when` says whether to report progress.
pub fn run(args: &ConflictArgs, when: progress::When) -> Result<(), CliError> {
    let data = args.data.read()?;
    // The per-episode summary keeps tasks apart; the CVA's matrices do not.
    args.data
        .warn_groups_compared(&data, "the Conflict Value Algorithm");
    let config = config(args, &data).map_err(usage)?;
    if when != progress::When::Never
        && let Some(note) = work_note(&data, &config)
    {
        eprintln!("concord: note: {note}");
    }
    let progress = progress::reporter(when);
    let report = conflict_report(&data, &config, progress.as_ref()).map_err(usage)?;
    let episodes = concord::find_episode_conflicts(&data)?;
    let output = Output {
        file: args.data.file.display().to_string(),
        conflicts: concord::schema::Conflicts::new(&report, &episodes),
    };
    print_report(args.json, &output, print_text)
}

/// The settings; actions are normalised on their action space (declared with
/// `--continuous`/`--discrete`, else the data's range), as `audit` and `clean` do.
fn config(
    args: &ConflictArgs,
    data: &concord_data::Dataset,
) -> Result<ConflictConfig, ConflictError> {
    let mode = match args.pruned {
        None => Mode::Exact,
        Some(tolerance) => Mode::Pruned {
            tolerance: Tolerance::new(tolerance)?,
        },
    };
    Ok(ConflictConfig {
        sigma: Sigma::new(args.sigma)?,
        top_k: args.top,
        joint: args.joint,
        mode,
        normalisation: Normalisation::action_space(data)?,
        ..ConflictConfig::default()
    })
}

/// Above this many pair-dimensions, exact mode says how much work it is about to do.
const LARGE_WORK: f64 = 1e10;

/// A warning for exact runs over very many pairs, with the scalable alternative.
fn work_note(data: &concord_data::Dataset, config: &ConflictConfig) -> Option<String> {
    if config.mode != Mode::Exact {
        return None;
    }
    let rows = data.len() as f64;
    let pairs = rows * (rows - 1.0) / 2.0;
    let dims = data.action_dim() + usize::from(config.joint);
    let work = pairs * dims as f64;
    (work > LARGE_WORK).then(|| {
        format!(
            "exact mode compares all {pairs:.2e} pairs of {} rows in {dims} action \
             dimension(s) ({work:.1e} pair-dimensions, quadratic in the rows): this can take \
             a long time; --pruned 1e-3 compares only pairs whose state weight is at least \
             1e-3, with error bounds",
            data.len()
        )
    })
}

/// Bad data is an input error, anything else a bad setting; both exit with code 2.
pub(crate) fn usage(e: ConflictError) -> CliError {
    match e {
        ConflictError::Data(e) => CliError::Data(e),
        other => CliError::Usage(other.to_string()),
    }
}

fn print_text(output: &Output) {
    let out = &output.conflicts;
    let all_pairs = (out.rows as u64) * (out.rows as u64).saturating_sub(1) / 2;
    println!("{}", output.file);
    println!(
        "  {} rows, sigma {}, {} of {} pairs evaluated ({})",
        out.rows,
        out.sigma,
        out.evaluated_pairs,
        all_pairs,
        match out.tolerance {
            None => "exact".to_owned(),
            Some(t) => format!("pruned at weight < {t}: values may be low by the bounds shown"),
        }
    );
    println!();
    let pruned = out.tolerance.is_some();
    let bound_header = if pruned { "max error" } else { "" };
    println!(
        "  {:<16} {:>12} {:>12} {:>12}",
        "dimension", "matrix mean", "max", bound_header
    );
    let dims: Vec<&DimensionConflicts> = out.dimensions.iter().chain(&out.joint).collect();
    for d in &dims {
        let bound = if pruned {
            number(d.error_bound.point_max)
        } else {
            String::new()
        };
        println!(
            "  {:<16} {:>12} {:>12} {:>12}",
            d.name,
            number(d.matrix_mean),
            number(d.max),
            bound
        );
    }
    for d in &dims {
        println!();
        print_pairs(&d.name, &d.top_pairs);
    }
    println!();
    print_episode_conflicts(&out.episode_conflicts);
}

fn print_pairs(name: &str, pairs: &[Pair]) {
    if pairs.is_empty() {
        println!("  {name}: no conflicting pairs");
        return;
    }
    println!("  {name}: most conflicting pairs (input rows, 0-based)");
    println!(
        "    {:>12} {:>10} {:>10} {:>10} {:>10}",
        "conflict", "row", "trajectory", "row", "trajectory"
    );
    for p in pairs {
        println!(
            "    {:>12} {:>10} {:>10} {:>10} {:>10}",
            number(p.conflict),
            p.original_i,
            p.trajectory_i,
            p.original_j,
            p.trajectory_j
        );
    }
}

/// Six decimals, or three significant digits for values too small to show that way.
pub(crate) fn number(v: f64) -> String {
    if v != 0.0 && v.abs() < 1e-3 {
        format!("{v:.3e}")
    } else {
        format!("{v:.6}")
    }
}
