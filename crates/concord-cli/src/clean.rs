//! `concord clean`: find the option classes of a dataset and write a corrected copy.
//!
//! Writes `OUT` (format from its extension), `<stem>.changes.csv` (header
//! `row,trajectory,dimension,old,new,cluster`; `row` is the input's 0-based data row) and
//! `<stem>.report.json` (`concord::schema::Report`, versioned by its `schema_version`:
//! `rows`, `detector`, `mean_nn_distance`, `eps`, `channels`, `classes`, `changes`,
//! `stretches` and the whole `config` that reproduces it, plus `resolve` and
//! `episode_conflicts` as below, and `output_set`: the size and SHA-256 of the data and the
//! change log, which `concord verify OUT` checks). The three are one output set
//! (`output.rs`): every path is checked before any work, none of them is replaced without
//! `--force`, and a reader never sees data next to another run's change log.
//!
//! `--resolve` chooses what happens to the losing side of each conflict (the library's
//! `Strategy`): `relabel` (default) rewrites it to the winning option; `drop-segments`
//! removes the losing stretches' rows (a stretch in the middle of a trajectory splits it, the
//! part after the gap getting a new trajectory id); `drop-episodes` removes every episode with
//! a losing stretch and prints the list as LeRobot's `lerobot-edit-dataset --operation.type
//! delete_episodes --operation.episode_indices "[...]"` takes it. The changes CSV always lists
//! the relabel's changes; under a drop, OUT holds the kept rows only.
//!
//! When `OUT` has the input's format it is a drop-in replacement of the input: every column
//! (or `.npz` array) in the input's order, with its names, text columns and columns that
//! are neither state nor action carried through, and only changed action cells rewritten.
//! A LeRobot dataset is always cleaned into a dataset directory `OUT`, and a robomimic or
//! Minari file into an HDF5 file or a converted one. Another extension converts (a `.csv`
//! input cleaned to `.json`, say). Under a drop, a CSV drop-in leaves the dropped rows out
//! and, with `drop-episodes`, a LeRobot v3.0 dataset without videos is written without the
//! dropped episodes, its indices, tasks, episode metadata, totals and statistics renumbered
//! and recomputed as LeRobot's own `delete_episodes` does (concord-data's
//! `lerobot_drop`). The other drop-ins keep every row, and LeRobot cannot express
//! `drop-segments` (an episode with a stretch cut out): those are refused before any work,
//! as are LeRobot v2.1 and video datasets under `drop-episodes`.
//!
//! # `concord clean --json`
//!
//! One JSON object, stable across releases (keys may be added, never removed or renamed):
//!
//! | key | type | meaning |
//! |---|---|---|
//! | `input`, `output`, `changes_csv`, `report_json` | string | the files read and written |
//! | `rows` | integer | rows of the input |
//! | `classes` | integer | option classes found |
//! | `changed_per_dimension` | array of `[name, count]` | values changed per action column |
//! | `metric_radius` | number | radius of the opposing-pair metric on normalised states |
//! | `before_after` | object | `dimensions` (per action column: `name`, `pairs_before`, `conflict_set`, `remaining`, `diverging_left`, `changed`, `overcorrected`), `conflict_set`, `remaining`, `diverging_left`, `overcorrected`, `invented`, `stalled`, `invented_rows`, `stalled_rows`, `scales` (`near`, `tolerance`, `still_below`), `success` (the library's `correction_outcome`, or `dropping_outcome` under a drop) |
//! | `resolve` | object | `strategy`, `rows_kept`, `dropped_rows`, `dropped_episodes` (trajectory ids), `lerobot_episode_indices` (e.g. `"[3, 8]"`), `splits` (`trajectory`, `new_trajectory`, `first_step`) |
//! | `episode_conflicts` | array | per pair of conflicting episodes of the input: `episode`, `other`, `pairs`, `rows`, `other_rows`, `share`, `dimensions` (the library's `episode_conflicts`) |
//! | `passes` | array of numbers | seconds per pass with `--iterative` (else empty) |

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use concord::schema::EpisodeConflicts;
use concord::{CleanParams, Cleaner, DetectorKind, ReplacementKind, ResolutionKind, Selection};
use concord_data::Dataset;
use concord_data::io::{Format, create_like_input, encode};
use concord_options::{
    CorrectionReport, OptionsError, Outcome, PairRule, Split, Strategy, correction_outcome,
    dropping_outcome, episode_conflicts, lerobot_episode_indices, resolve,
};
use serde::Serialize;

use crate::args::DataArgs;
use crate::output::{OutputSet, sealed, sibling};
use crate::{CliError, print_report, progress};

/// The detector, by command-line name.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum DetectorArg {
    /// Split-network variance (aleatoric uncertainty).
    Ue,
    /// Conflict Value Algorithm, per-point maximum.
    Cva,
    /// Mean split-network score of five seeds.
    Consensus,
    /// Softmax classifier confidence (discrete actions).
    Classifier,
}

/// What a class's label replaces, by command-line name.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ReplacementArg {
    /// Cut the class across the state its action moves; each part points away from the cut.
    Split,
    /// One label for the whole class (the thesis' rule).
    Single,
}

/// What happens to the losing side of a conflict, by command-line name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ResolveArg {
    /// Rewrite it to the winning option.
    Relabel,
    /// Remove its stretches' rows (trajectories truncated or split).
    DropSegments,
    /// Remove its whole episodes (a LeRobot v3.0 dataset is written without them,
    /// renumbered as LeRobot's delete_episodes does).
    DropEpisodes,
}

/// The resolution algorithm, by command-line name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ResolutionArg {
    /// Joint, trajectory-coherent, range-free: one demonstrated behaviour per conflict
    /// region (docs/options.md). Ignores the thesis-only flags.
    Joint,
    /// The thesis' rule (SPEC §7): --detector, --threshold, --mf, --select, --replacement.
    Thesis,
}

/// The label selector, by command-line name.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SelectArg {
    /// Most frequent value.
    Greedy,
    /// Random by frequency.
    Proportional,
    /// Highest kernel-density peak.
    Kde,
}

/// Arguments of `concord clean`.
#[derive(Args, Debug)]
pub struct CleanArgs {
    #[command(flatten)]
    data: DataArgs,
    /// The corrected dataset (format from its extension). Also writes
    /// `<OUT stem>.changes.csv` and `<OUT stem>.report.json` beside it.
    #[arg(short, long, value_name = "OUT")]
    output: PathBuf,
    /// The resolution algorithm.
    #[arg(long, value_enum, default_value = "joint")]
    resolution: ResolutionArg,
    /// How rows are scored (--resolution thesis).
    #[arg(long, value_enum, default_value = "ue")]
    detector: DetectorArg,
    /// Threshold on normalised scores in [0, 1], or 'auto' (Otsu).
    #[arg(long, default_value = "auto")]
    threshold: String,
    /// DBSCAN radius multiplier: eps = mean nearest-neighbour distance * mf.
    #[arg(long, default_value_t = CleanParams::default().mf)]
    mf: f64,
    /// How each class's label is chosen.
    #[arg(long, value_enum, default_value = "kde")]
    select: SelectArg,
    /// What the label replaces. 'single' suits agents that round their outputs to discrete
    /// actions: a split class's cut is a band where the rounded action is 0.
    #[arg(long, value_enum, default_value = "split")]
    replacement: ReplacementArg,
    /// What happens to the losing side of each conflict.
    #[arg(long, value_enum, default_value = "relabel")]
    resolve: ResolveArg,
    /// Seed of every random draw.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Epochs of the detector network (per stage); default: 500, at least 4,000 and at most 20,000 steps; given, exactly that many epochs.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    epochs: Option<u32>,
    /// Feed the trajectories one at a time, re-running on the aggregate after each (as the
    /// interactive loop does); prints the time of every pass.
    #[arg(long)]
    iterative: bool,
    /// For the before/after metric: which state column each action moves, e.g.
    /// 'a_x=x,a_y=y' (actions not listed are not velocities).
    #[arg(long, value_name = "ACTION=STATE,...")]
    velocity: Option<String>,
    /// Radius of the before/after metric on normalised states (default: 1.5 x the data's
    /// mean step length).
    #[arg(long)]
    radius: Option<f64>,
    /// Overwrite existing output files, even the input itself.
    #[arg(long)]
    force: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Summary<'a> {
    input: String,
    output: String,
    changes_csv: String,
    report_json: String,
    rows: usize,
    classes: usize,
    changed_per_dimension: Vec<(String, usize)>,
    metric_radius: f64,
    before_after: &'a Outcome,
    passes: Vec<f64>,
    resolve: ResolveSummary<'a>,
    episode_conflicts: &'a [EpisodeConflicts],
}

#[derive(Serialize)]
struct ResolveSummary<'a> {
    strategy: Strategy,
    rows_kept: usize,
    dropped_rows: usize,
    dropped_episodes: &'a [u32],
    lerobot_episode_indices: String,
    splits: &'a [Split],
    /// The output is the LeRobot dataset without the dropped episodes, already renumbered
    /// (`lerobot_episode_indices` then name the input's episodes, not the output's); else
    /// the printed `lerobot-edit-dataset` command deletes them.
    episodes_deleted_in_output: bool,
}

/// Runs the command.
pub fn run(args: &CleanArgs, when: progress::When) -> Result<(), CliError> {
    let cleaner = cleaner(args)?;
    let output = Output::of(args)?;
    let changes_path = sibling(&args.output, "changes.csv");
    let report_path = sibling(&args.output, "report.json");
    let mut pending = OutputSet::new(args.force)
        .file(&args.output)
        .file(&changes_path)
        .seal(&report_path)
        .prepare(&[&args.data.file])?;
    let data = args.data.read()?;
    if args.resolution == ResolutionArg::Thesis {
        args.data.warn_groups_compared(&data, "--resolution thesis");
    }
    let rule = metric_rule(args, &data)?;
    let bar = progress::reporter(when);
    let cleaned = if args.iterative {
        cleaner.clean_iteratively(&data, bar.as_ref())?
    } else {
        cleaner.clean_reporting(&data, bar.as_ref())?
    };
    let strategy = match args.resolve {
        ResolveArg::Relabel => Strategy::Relabel,
        ResolveArg::DropSegments => Strategy::DropSegments,
        ResolveArg::DropEpisodes => Strategy::DropEpisodes,
    };
    let resolved = resolve(&data, &cleaned, strategy).map_err(options_error)?;
    let outcome = match strategy {
        Strategy::Relabel => correction_outcome(&data, &cleaned.data, &rule),
        _ => dropping_outcome(&data, &resolved.dropped_rows, &rule),
    }
    .map_err(options_error)?;
    let episodes: Vec<EpisodeConflicts> = episode_conflicts(&data, &rule)
        .map_err(options_error)?
        .iter()
        .map(Into::into)
        .collect();
    let resolve_summary = ResolveSummary {
        strategy,
        rows_kept: resolved.data.len(),
        dropped_rows: resolved.dropped_rows.len(),
        dropped_episodes: &resolved.dropped_episodes,
        lerobot_episode_indices: lerobot_episode_indices(&resolved.dropped_episodes),
        splits: &resolved.splits,
        episodes_deleted_in_output: output == Output::LikeInput
            && Format::of(&args.data.file).is_ok_and(|f| f == Format::LeRobot),
    };
    let report_json = report_with(&cleaned.report_view(), &resolve_summary, &episodes)?;

    pending.stage_path(&args.output, |target| {
        write_cleaned(args, &output, target, &resolved.data)
    })?;
    pending.stage_file(&changes_path, |out| cleaned.write_changes_csv(out))?;
    pending.commit(|manifest| sealed(report_json, manifest))?;

    let summary = Summary {
        input: args.data.file.display().to_string(),
        output: args.output.display().to_string(),
        changes_csv: changes_path.display().to_string(),
        report_json: report_path.display().to_string(),
        rows: data.len(),
        classes: cleaned.report.classes.len(),
        changed_per_dimension: changed_per_dimension(&data, &cleaned.report),
        metric_radius: rule.radius,
        before_after: &outcome,
        passes: cleaned.passes.iter().map(|d| d.as_secs_f64()).collect(),
        resolve: resolve_summary,
        episode_conflicts: &episodes,
    };
    print_report(args.json, &summary, print_text)
}

/// What `clean -o OUT` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Output {
    /// A drop-in replacement of the input in its own layout (every input column kept, only
    /// action cells changed, dropped rows or episodes left out): when `OUT` has the input's
    /// format, and always for a LeRobot dataset (cleaned into a new dataset directory).
    LikeInput,
    /// The dataset converted to `OUT`'s format.
    Convert(Format),
}

impl Output {
    /// Decided before any work, so that an output Concord cannot write fails at once.
    fn of(args: &CleanArgs) -> Result<Self, CliError> {
        let input = Format::of(&args.data.file)?;
        let output = match (input, Format::of(&args.output)) {
            // A LeRobot dataset is cleaned into a new dataset directory, unless `-o` names
            // a file format to convert to.
            (Format::LeRobot, Ok(f @ (Format::Csv | Format::Json | Format::Npy | Format::Npz))) => {
                Self::Convert(f)
            }
            (Format::LeRobot, _) => Self::LikeInput,
            (_, Ok(f)) if f == input => Self::LikeInput,
            (_, Ok(f @ (Format::LeRobot | Format::Hdf5))) => {
                return Err(CliError::Usage(format!(
                    "-o {}: a {f:?} output is written back from an input of the same format; \
                     clean to .csv, .json, .npy or .npz instead",
                    args.output.display()
                )));
            }
            (_, Ok(f)) => Self::Convert(f),
            (_, Err(e)) => return Err(e.into()),
        };
        if output != Self::LikeInput || matches!(input, Format::Csv | Format::Json) {
            return Ok(output);
        }
        // A CSV drop-in leaves any row out, a LeRobot dataset whole episodes; the other
        // layouts keep every input row.
        let refusal = match (input, args.resolve) {
            (_, ResolveArg::Relabel) => None,
            (Format::LeRobot, ResolveArg::DropEpisodes) => {
                concord_data::io::lerobot::can_drop_episodes(&args.data.file)?;
                None
            }
            (Format::LeRobot, _) => Some(
                "cuts stretches out of episodes, which a LeRobot dataset cannot express \
                 (--resolve drop-episodes deletes whole episodes from it)"
                    .to_owned(),
            ),
            _ => Some(format!(
                "removes rows, and a {input:?} output in the input's own layout keeps every row"
            )),
        };
        if let Some(why) = refusal {
            return Err(CliError::Usage(format!(
                "-o {}: --resolve {} {why}; write the kept rows to a .csv or .json file instead",
                args.output.display(),
                args.resolve
                    .to_possible_value()
                    .map_or_else(String::new, |v| v.get_name().to_owned())
            )));
        }
        Ok(output)
    }
}

/// Creates the cleaned dataset at `target` (the output set's temporary for `-o`).
fn write_cleaned(
    args: &CleanArgs,
    output: &Output,
    target: &std::path::Path,
    cleaned: &Dataset,
) -> Result<(), CliError> {
    match *output {
        Output::LikeInput => {
            create_like_input(&args.data.file, &args.data.read_options()?, target, cleaned)
        }
        Output::Convert(format) => {
            concord_data::io::create_with(target, |out| encode(out, format, cleaned))
        }
    }
    .map_err(CliError::from)
}

fn cleaner(args: &CleanArgs) -> Result<Cleaner, CliError> {
    let threshold = match args.threshold.as_str() {
        "auto" => None,
        t => Some(t.parse().map_err(|_| {
            CliError::Usage(format!(
                "--threshold {t}: expected a number in [0, 1] or 'auto'"
            ))
        })?),
    };
    let params = CleanParams {
        resolution: match args.resolution {
            ResolutionArg::Joint => ResolutionKind::Joint,
            ResolutionArg::Thesis => ResolutionKind::Thesis,
        },
        detector: match args.detector {
            DetectorArg::Ue => DetectorKind::Ue,
            DetectorArg::Cva => DetectorKind::Cva,
            DetectorArg::Consensus => DetectorKind::Consensus,
            DetectorArg::Classifier => DetectorKind::Classifier,
        },
        threshold,
        mf: args.mf,
        select: match args.select {
            SelectArg::Greedy => Selection::Greedy,
            SelectArg::Proportional => Selection::Proportional,
            SelectArg::Kde => Selection::Kde,
        },
        replacement: match args.replacement {
            ReplacementArg::Split => ReplacementKind::Split,
            ReplacementArg::Single => ReplacementKind::Single,
        },
        seed: args.seed,
        epochs: args.epochs,
        ..CleanParams::default()
    };
    Ok(params.check().map_err(concord::Error::from)?)
}

fn metric_rule(args: &CleanArgs, data: &Dataset) -> Result<PairRule, CliError> {
    let mut velocity = vec![None; data.action_dim()];
    if let Some(spec) = &args.velocity {
        for pair in spec.split(',') {
            let (action, state) = pair.split_once('=').ok_or_else(|| {
                CliError::Usage(format!("--velocity {pair}: expected ACTION=STATE"))
            })?;
            let find = |names: &[String], name: &str, role: &str| {
                names.iter().position(|n| n == name.trim()).ok_or_else(|| {
                    CliError::Usage(format!(
                        "--velocity: no {role} column '{name}' (available: {})",
                        names.join(", ")
                    ))
                })
            };
            let k = find(data.action_names(), action, "action")?;
            velocity[k] = Some(find(data.state_names(), state, "state")?);
        }
    }
    let radius = match args.radius {
        Some(r) if !(r.is_finite() && r > 0.0) => {
            return Err(CliError::Usage(format!(
                "--radius {r}: expected a positive number"
            )));
        }
        Some(r) => r,
        None => concord::pair_radius(data)?,
    };
    Ok(PairRule::new(radius, velocity))
}

/// The library's report JSON with the strategy's result and the episode table added.
fn report_with(
    report: &concord::schema::Report,
    resolve: &ResolveSummary<'_>,
    episodes: &[EpisodeConflicts],
) -> Result<serde_json::Value, CliError> {
    let failed = |e: serde_json::Error| CliError::Output(format!("report JSON: {e}"));
    let mut value = serde_json::to_value(report).map_err(failed)?;
    if let Some(object) = value.as_object_mut() {
        object.insert(
            "resolve".into(),
            serde_json::to_value(resolve).map_err(failed)?,
        );
        object.insert(
            "episode_conflicts".into(),
            serde_json::to_value(episodes).map_err(failed)?,
        );
    }
    Ok(value)
}

fn changed_per_dimension(data: &Dataset, report: &CorrectionReport) -> Vec<(String, usize)> {
    data.action_names()
        .iter()
        .enumerate()
        .map(|(k, name)| (name.clone(), report.changed_in(k)))
        .collect()
}

pub(crate) fn options_error(e: OptionsError) -> CliError {
    match e {
        OptionsError::Data(d) => CliError::Data(d),
        OptionsError::Config(_) | OptionsError::Unsupported(_) => CliError::Usage(e.to_string()),
        other => CliError::Output(other.to_string()),
    }
}

fn print_text(s: &Summary<'_>) {
    println!("{}: {} rows, {} option classes", s.input, s.rows, s.classes);
    for (name, n) in &s.changed_per_dimension {
        println!("  {name}: {n} values changed");
    }
    println!(
        "opposing pairs within {:.4} (normalised states), before -> after:",
        s.metric_radius
    );
    for d in &s.before_after.dimensions {
        println!(
            "  {}: {} -> {} (conflict set {} rows, {} changes outside it)",
            d.name, d.pairs_before, d.remaining, d.conflict_set, d.overcorrected
        );
    }
    let o = s.before_after;
    println!(
        "rewritten rows: {} invented (no demonstrator did that near the state), {} stalled; {}",
        o.invented,
        o.stalled,
        if o.success {
            "resolved"
        } else {
            "NOT resolved"
        }
    );
    print_resolve(&s.resolve);
    print_episode_conflicts(s.episode_conflicts);
    if !s.passes.is_empty() {
        let total: f64 = s.passes.iter().sum();
        println!(
            "{} passes, {:.2} s in all, last {:.2} s",
            s.passes.len(),
            total,
            s.passes[s.passes.len() - 1]
        );
    }
    println!("wrote {}, {}, {}", s.output, s.changes_csv, s.report_json);
}

fn print_resolve(r: &ResolveSummary<'_>) {
    match r.strategy {
        Strategy::Relabel => {}
        Strategy::DropSegments => println!(
            "drop-segments: {} rows dropped, {} kept, {} trajectories split",
            r.dropped_rows,
            r.rows_kept,
            r.splits.len()
        ),
        Strategy::DropEpisodes if r.episodes_deleted_in_output => println!(
            "drop-episodes: {} episodes ({} rows) dropped, {} rows kept; the output dataset \
             holds the rest, renumbered as LeRobot's delete_episodes renumbers them",
            r.dropped_episodes.len(),
            r.dropped_rows,
            r.rows_kept
        ),
        Strategy::DropEpisodes => {
            println!(
                "drop-episodes: {} episodes ({} rows) dropped, {} rows kept; in LeRobot:",
                r.dropped_episodes.len(),
                r.dropped_rows,
                r.rows_kept
            );
            println!(
                "  lerobot-edit-dataset --repo-id REPO_ID --operation.type delete_episodes --operation.episode_indices \"{}\"",
                r.lerobot_episode_indices
            );
        }
    }
}

/// The most conflicting pairs of episodes (all of them are in the JSON).
pub(crate) fn print_episode_conflicts(table: &[EpisodeConflicts]) {
    const SHOWN: usize = 10;
    if table.is_empty() {
        println!("no two episodes conflict");
        return;
    }
    println!("episodes in conflict (opposing pairs; share of the two episodes' rows):");
    for c in table.iter().take(SHOWN) {
        println!(
            "  {:>6} vs {:<6} {:>6} pairs  {:>5.1}%  {}",
            c.episode,
            c.other,
            c.pairs,
            100.0 * c.share,
            c.dimensions.join(",")
        );
    }
    if table.len() > SHOWN {
        println!("  ... and {} more pairs of episodes", table.len() - SHOWN);
    }
}
