//! The published output schemas: types of their own, converted from the library types, so
//! a refactor inside a library crate can never rename a key of a published file. Each JSON
//! document carries `schema_version`; keys may be added within a version, never removed or
//! renamed (that takes a new version). Pinned by golden-file tests
//! (`crates/concord/tests/schemas.rs`).
//!
//! | file | type | version |
//! |---|---|---|
//! | `<out>.report.json` of `concord clean` | [`Report`] | [`REPORT_VERSION`] |
//! | `<out>.changes.csv` of `concord clean` | [`write_changes_csv`] | header `row,trajectory,dimension,old,new,cluster` |
//! | `concord conflict --json` | [`Conflicts`] (with `file` first) | [`CONFLICT_VERSION`] |
//! | `audit.json` of `concord audit` | the CLI's `Audit`, of this module's parts | [`AUDIT_VERSION`] |
//! | `points.csv` of `concord audit` | [`write_audit_points_csv`] of [`AuditPoint`]s | header `row,trajectory,step,max_conflict.<action>,...` (since audit version 3) |

use std::io::Write;

use concord_conflict::{ConflictPair, ConflictReport, DimensionConflict, Mode};
use concord_options::{
    ChannelSummary, CorrectionReport, EpisodeConflict, LabelReason, OptionClass,
};
use serde::Serialize;

use crate::CleanParams;

/// Version of [`Report`].
pub const REPORT_VERSION: u32 = 1;

/// The version of [`Conflicts`] (`concord conflict --json`).
pub const CONFLICT_VERSION: u32 = 1;

/// The version of `concord audit`'s `audit.json` (its document is built by the CLI from
/// this module's types: [`Pair`], [`Channel`], [`Bin`], [`Reason`], [`Stats`]). Version 3
/// moved the per-row `points` out of it, into `points.csv` ([`write_audit_points_csv`]).
pub const AUDIT_VERSION: u32 = 3;

/// `report.json`: what one cleaning found and changed, and the parameters that reproduce it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    /// [`REPORT_VERSION`].
    pub schema_version: u32,
    /// Rows of the dataset.
    pub rows: usize,
    /// The detector that scored the rows.
    pub detector: String,
    /// Mean nearest-neighbour distance of the normalised states.
    pub mean_nn_distance: f64,
    /// DBSCAN's radius.
    pub eps: f64,
    /// One entry per channel (an action column, or a joint action).
    pub channels: Vec<Channel>,
    /// The option classes, numbered from 0.
    pub classes: Vec<Class>,
    /// Every changed value.
    pub changes: Vec<Change>,
    /// The relabelled stretches of trajectories (joint resolution; empty otherwise).
    pub stretches: Vec<Stretch>,
    /// The parameters, whole: `CleanParams` read from here reproduce this report.
    pub config: CleanParams,
}

/// One channel of [`Report::channels`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Channel {
    /// Its action columns.
    pub dimensions: Vec<String>,
    /// The threshold on normalised scores (`null` when nothing stood out).
    pub threshold: Option<f64>,
    /// Rows at or above the threshold.
    pub selected: usize,
    /// Rows added by hysteresis.
    pub hysteresis_added: usize,
    /// DBSCAN clusters.
    pub clusters: usize,
    /// Clusters that are option classes.
    pub classes: usize,
    /// Values changed.
    pub changed: usize,
}

/// One option class of [`Report::classes`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Class {
    /// Its number.
    pub id: usize,
    /// The action columns it labels.
    pub dimensions: Vec<String>,
    /// Positions of its rows in the dataset.
    pub rows: Vec<usize>,
    /// Row ids (input file rows) of the same rows.
    pub original_rows: Vec<usize>,
    /// Its trajectories, ascending.
    pub trajectories: Vec<u32>,
    /// Rows that joined by fringe growth.
    pub fringe_rows: usize,
    /// Per dimension, the histogram of the actions before correction.
    pub histogram: Vec<Vec<Bin>>,
    /// The label, one value per dimension.
    pub label: Vec<f64>,
    /// The alternative the label replaced.
    pub rejected: Option<Vec<f64>>,
    /// Why this label.
    pub reason: Reason,
    /// Minimum, mean and maximum normalised score of the cluster's rows.
    pub scores: Stats,
    /// The behaviours demonstrated in the class (joint resolution; empty otherwise).
    pub options: Vec<Behaviour>,
    /// The option every stretch of the class now follows (joint resolution).
    pub winner: Option<usize>,
}

/// One behaviour demonstrated inside an option class.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Behaviour {
    /// Its number in [`Class::options`].
    pub id: usize,
    /// The trajectories whose stretch in the class shows it.
    pub trajectories: Vec<u32>,
    /// Class rows of those stretches.
    pub rows: usize,
    /// The mean joint action of those rows.
    pub mean_action: Vec<f64>,
    /// Trajectories in and around the class that move this way.
    pub support: usize,
}

/// One contiguous stretch of a trajectory inside an option class, relabelled from one
/// option to another.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stretch {
    /// The option class.
    pub class: usize,
    /// The trajectory.
    pub trajectory: u32,
    /// Its first step.
    pub first_step: u32,
    /// Its last step.
    pub last_step: u32,
    /// Positions of its rows in the dataset, in step order.
    pub rows: Vec<usize>,
    /// The option the trajectory showed here.
    pub from_option: usize,
    /// The option it now follows.
    pub to_option: usize,
    /// Rows whose action was rewritten.
    pub rewritten: usize,
}

/// A histogram bin `[low, high)`; `low == high` for a discrete level.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Bin {
    /// Lower edge (or the level).
    pub low: f64,
    /// Upper edge (or the level).
    pub high: f64,
    /// Values in the bin.
    pub count: usize,
}

/// Minimum, mean and maximum.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stats {
    /// Lowest.
    pub min: f64,
    /// Mean.
    pub mean: f64,
    /// Highest.
    pub max: f64,
}

/// Why a class got its label, tagged by `rule`.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "rule", rename_all = "snake_case")]
pub enum Reason {
    /// The most frequent value.
    Frequency {
        /// Rows with the label.
        count: usize,
        /// Rows in the class.
        total: usize,
    },
    /// Drawn by frequency.
    Proportional {
        /// Its chance.
        probability: f64,
    },
    /// The highest kernel-density peak.
    KdePeak {
        /// The label's density.
        height: f64,
        /// Bandwidth in action units.
        bandwidth: f64,
        /// Every peak `(location, height)`, highest first.
        peaks: Vec<(f64, f64)>,
    },
    /// The least uncertain candidate action row.
    LeastUncertain {
        /// Its mean normalised score.
        uncertainty: f64,
        /// Rows carrying it.
        count: usize,
    },
    /// The behaviour most trajectories in the class showed (joint resolution).
    Vote {
        /// Trajectories that voted for the winner.
        support: usize,
        /// Trajectories whose stretch in the class shows the winner.
        trajectories: usize,
        /// Options the class has.
        options: usize,
    },
}

/// One changed value.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Change {
    /// Position in the dataset.
    pub row: usize,
    /// Row id (input file row).
    pub original_row: usize,
    /// Trajectory.
    pub trajectory: u32,
    /// Action column index.
    pub dimension: usize,
    /// Action column name.
    pub name: String,
    /// Value before.
    pub old: f64,
    /// Value after.
    pub new: f64,
    /// The option class that changed it.
    pub class: usize,
}

impl Report {
    /// The view of `report`, recording `params`.
    pub fn new(report: &CorrectionReport, params: &CleanParams) -> Self {
        Self {
            schema_version: REPORT_VERSION,
            rows: report.rows,
            detector: report.detector.clone(),
            mean_nn_distance: report.mean_nn_distance,
            eps: report.eps,
            channels: report.channels.iter().map(Channel::from).collect(),
            classes: report.classes.iter().map(Class::from).collect(),
            changes: report.changes.iter().map(Change::from).collect(),
            stretches: report.stretches.iter().map(Stretch::from).collect(),
            config: params.clone(),
        }
    }

    /// Pretty JSON (what `concord clean` writes, without a final newline).
    pub fn to_json(&self) -> String {
        // Only finite numbers, strings and plain containers.
        serde_json::to_string_pretty(self).expect("a report serialises")
    }
}

impl From<&ChannelSummary> for Channel {
    fn from(c: &ChannelSummary) -> Self {
        Self {
            dimensions: c.dimensions.clone(),
            threshold: c.threshold,
            selected: c.selected,
            hysteresis_added: c.hysteresis_added,
            clusters: c.clusters,
            classes: c.classes,
            changed: c.changed,
        }
    }
}

impl From<&OptionClass> for Class {
    fn from(c: &OptionClass) -> Self {
        Self {
            id: c.id,
            dimensions: c.dimensions.clone(),
            rows: c.rows.clone(),
            original_rows: c.original_rows.clone(),
            trajectories: c.trajectories.clone(),
            fringe_rows: c.fringe_rows,
            histogram: c
                .histogram
                .iter()
                .map(|bins| {
                    bins.iter()
                        .map(|b| Bin {
                            low: b.low,
                            high: b.high,
                            count: b.count,
                        })
                        .collect()
                })
                .collect(),
            label: c.label.clone(),
            rejected: c.rejected.clone(),
            reason: Reason::from(&c.reason),
            scores: Stats {
                min: c.scores.min,
                mean: c.scores.mean,
                max: c.scores.max,
            },
            options: c
                .options
                .iter()
                .map(|o| Behaviour {
                    id: o.id,
                    trajectories: o.trajectories.clone(),
                    rows: o.rows,
                    mean_action: o.mean_action.clone(),
                    support: o.support,
                })
                .collect(),
            winner: c.winner,
        }
    }
}

impl From<&concord_options::Stretch> for Stretch {
    fn from(s: &concord_options::Stretch) -> Self {
        Self {
            class: s.class,
            trajectory: s.trajectory,
            first_step: s.first_step,
            last_step: s.last_step,
            rows: s.rows.clone(),
            from_option: s.from_option,
            to_option: s.to_option,
            rewritten: s.rewritten,
        }
    }
}

impl From<&LabelReason> for Reason {
    fn from(r: &LabelReason) -> Self {
        match r {
            LabelReason::Frequency { count, total } => Reason::Frequency {
                count: *count,
                total: *total,
            },
            LabelReason::Proportional { probability } => Reason::Proportional {
                probability: *probability,
            },
            LabelReason::KdePeak {
                height,
                bandwidth,
                peaks,
            } => Reason::KdePeak {
                height: *height,
                bandwidth: *bandwidth,
                peaks: peaks.clone(),
            },
            LabelReason::LeastUncertain { uncertainty, count } => Reason::LeastUncertain {
                uncertainty: *uncertainty,
                count: *count,
            },
            LabelReason::Vote {
                support,
                trajectories,
                options,
            } => Reason::Vote {
                support: *support,
                trajectories: *trajectories,
                options: *options,
            },
        }
    }
}

impl From<&concord_options::Change> for Change {
    fn from(c: &concord_options::Change) -> Self {
        Self {
            row: c.row,
            original_row: c.original_row,
            trajectory: c.trajectory,
            dimension: c.dimension,
            name: c.name.clone(),
            old: c.old,
            new: c.new,
            class: c.class,
        }
    }
}

/// `changes.csv`: header `row,trajectory,dimension,old,new,cluster`, one line per changed
/// value; `row` is the row id (the input file's 0-based data row), `dimension` the action
/// column's name, `cluster` the option class.
pub fn write_changes_csv(report: &CorrectionReport, out: &mut impl Write) -> std::io::Result<()> {
    writeln!(out, "row,trajectory,dimension,old,new,cluster")?;
    for c in &report.changes {
        writeln!(
            out,
            "{},{},{},{},{},{}",
            c.original_row,
            c.trajectory,
            csv_field(&c.name),
            c.old,
            c.new,
            c.class
        )?;
    }
    Ok(())
}

/// One row of `concord audit`'s `points.csv`: what the audit found at that row, per action
/// column (in the dataset's action order).
#[derive(Clone, Debug, PartialEq)]
pub struct AuditPoint {
    /// The row id (the input file's 0-based data row).
    pub row: usize,
    /// Its trajectory id.
    pub trajectory: u32,
    /// Its step in the trajectory.
    pub step: u32,
    /// Per action column, the row's largest conflict with any other row.
    pub max_conflict: Vec<f64>,
    /// Per action column, the row id attaining `max_conflict` (`None`: no other row).
    pub conflict_partner: Vec<Option<usize>>,
    /// Per action column, the split network's predicted mean, in the action's units.
    pub mean: Vec<f64>,
    /// Per action column, its predicted variance, in the action's units squared.
    pub variance: Vec<f64>,
    /// Per action column, the option class the row belongs to.
    pub class: Vec<Option<usize>>,
}

/// The per-row fields of `points.csv`, each one column per action column, in this order.
const POINT_FIELDS: [&str; 5] = [
    "max_conflict",
    "conflict_partner",
    "mean",
    "variance",
    "class",
];

/// `points.csv` of `concord audit`: header `row,trajectory,step`, then for each of
/// `max_conflict`, `conflict_partner`, `mean`, `variance`, `class` one column per action
/// column `a`, named `<field>.<a>` (`max_conflict.a_x,max_conflict.a_y,conflict_partner.a_x,
/// ...`); one line per point, a missing partner or class an empty field. Numbers are written
/// as Rust's `{:?}` does: the fewest digits that read back to the same `f64`, with an
/// exponent when very small or large (`1e-12`), `NaN`, `inf` and `-inf` for the non-finite.
pub fn write_audit_points_csv(
    actions: &[String],
    points: &[AuditPoint],
    out: &mut impl Write,
) -> std::io::Result<()> {
    let mut header = vec!["row".to_owned(), "trajectory".to_owned(), "step".to_owned()];
    for field in POINT_FIELDS {
        header.extend(actions.iter().map(|a| csv_field(&format!("{field}.{a}"))));
    }
    writeln!(out, "{}", header.join(","))?;
    for p in points {
        write!(out, "{},{},{}", p.row, p.trajectory, p.step)?;
        for v in &p.max_conflict {
            write!(out, ",{v:?}")?;
        }
        write_optional(out, &p.conflict_partner)?;
        for v in p.mean.iter().chain(&p.variance) {
            write!(out, ",{v:?}")?;
        }
        write_optional(out, &p.class)?;
        writeln!(out)?;
    }
    Ok(())
}

/// `,<value>` per entry, an empty field for `None`.
fn write_optional(out: &mut impl Write, values: &[Option<usize>]) -> std::io::Result<()> {
    for v in values {
        match v {
            Some(v) => write!(out, ",{v}")?,
            None => write!(out, ",")?,
        }
    }
    Ok(())
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}

/// `concord conflict --json` (and the Python package's `pairwise_conflicts`): the Conflict
/// Value Algorithm per action column (and joint), and which episodes conflict.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Conflicts {
    /// [`CONFLICT_VERSION`].
    pub schema_version: u32,
    /// The kernel width.
    pub sigma: f64,
    /// Rows of the dataset.
    pub rows: usize,
    /// `"exact"` or `"pruned"`.
    pub mode: String,
    /// The pruning tolerance (pruned mode only).
    pub tolerance: Option<f64>,
    /// Unordered pairs evaluated.
    pub evaluated_pairs: u64,
    /// One entry per action column, in column order.
    pub dimensions: Vec<DimensionConflicts>,
    /// The joint measure over all action columns, when asked for.
    pub joint: Option<DimensionConflicts>,
    /// Per pair of conflicting episodes, the most pairs first.
    pub episode_conflicts: Vec<EpisodeConflicts>,
}

/// The conflicts of one action column (or `"joint"`); rows are dataset positions.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DimensionConflicts {
    /// The column's name, or `"joint"`.
    pub name: String,
    /// Mean of the whole `M x M` matrix.
    pub matrix_mean: f64,
    /// Per row, its largest conflict.
    pub point_max: Vec<f64>,
    /// Per row, the row attaining it (`null`: none met).
    pub point_partner: Vec<Option<usize>>,
    /// Per row, its mean conflict.
    pub point_mean: Vec<f64>,
    /// The most conflicting pairs, highest first.
    pub top_pairs: Vec<Pair>,
    /// How far pruned outputs may fall short of the exact values (zeros in exact mode).
    pub error_bound: ErrorBound,
    /// The largest per-row conflict.
    pub max: f64,
}

/// One conflicting pair `i < j` (dataset positions), with the input rows and trajectories.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Pair {
    /// The first row.
    pub i: usize,
    /// The second row.
    pub j: usize,
    /// The pair's conflict value.
    pub conflict: f64,
    /// Row `i`'s index in the input.
    pub original_i: usize,
    /// Row `j`'s index in the input.
    pub original_j: usize,
    /// Row `i`'s trajectory.
    pub trajectory_i: u32,
    /// Row `j`'s trajectory.
    pub trajectory_j: u32,
}

/// Bounds on pruned mode's outputs (see `concord_conflict::ErrorBound`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ErrorBound {
    /// For every `point_max`.
    pub point_max: f64,
    /// For every `point_mean`.
    pub point_mean: f64,
    /// For `matrix_mean`.
    pub matrix_mean: f64,
    /// Every pair with a conflict at or above this was evaluated.
    pub exact_above: f64,
}

/// Two episodes that conflict, and how strongly.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EpisodeConflicts {
    /// The lower episode id.
    pub episode: u32,
    /// The other episode's id.
    pub other: u32,
    /// Opposing pairs between them.
    pub pairs: usize,
    /// Rows of `episode` in such a pair.
    pub rows: usize,
    /// Rows of `other` in such a pair.
    pub other_rows: usize,
    /// Those rows' share of the two episodes' rows.
    pub share: f64,
    /// Action columns with such pairs.
    pub dimensions: Vec<String>,
}

impl Conflicts {
    /// The published view of a conflict report and its episode table.
    pub fn new(report: &ConflictReport, episodes: &[EpisodeConflict]) -> Self {
        let (mode, tolerance) = match report.mode {
            Mode::Exact => ("exact", None),
            Mode::Pruned { tolerance } => ("pruned", Some(tolerance.get())),
        };
        Self {
            schema_version: CONFLICT_VERSION,
            sigma: report.sigma.get(),
            rows: report.rows,
            mode: mode.into(),
            tolerance,
            evaluated_pairs: report.evaluated_pairs,
            dimensions: report.dimensions.iter().map(Into::into).collect(),
            joint: report.joint.as_ref().map(Into::into),
            episode_conflicts: episodes.iter().map(Into::into).collect(),
        }
    }

    /// Pretty JSON ending in a newline.
    pub fn to_json(&self) -> String {
        // Finite numbers, names and indices: always serialisable.
        serde_json::to_string_pretty(self).expect("conflicts serialise") + "\n"
    }
}

impl From<&DimensionConflict> for DimensionConflicts {
    fn from(d: &DimensionConflict) -> Self {
        Self {
            name: d.name.clone(),
            matrix_mean: d.matrix_mean,
            point_max: d.point_max.clone(),
            point_partner: d.point_partner.clone(),
            point_mean: d.point_mean.clone(),
            top_pairs: d.top_pairs.iter().map(Into::into).collect(),
            error_bound: ErrorBound {
                point_max: d.error_bound.point_max,
                point_mean: d.error_bound.point_mean,
                matrix_mean: d.error_bound.matrix_mean,
                exact_above: d.error_bound.exact_above,
            },
            max: d.max(),
        }
    }
}

impl From<&ConflictPair> for Pair {
    fn from(p: &ConflictPair) -> Self {
        Self {
            i: p.i,
            j: p.j,
            conflict: p.conflict,
            original_i: p.original_i,
            original_j: p.original_j,
            trajectory_i: p.trajectory_i,
            trajectory_j: p.trajectory_j,
        }
    }
}

impl From<&EpisodeConflict> for EpisodeConflicts {
    fn from(e: &EpisodeConflict) -> Self {
        Self {
            episode: e.episode,
            other: e.other,
            pairs: e.pairs,
            rows: e.rows,
            other_rows: e.other_rows,
            share: e.share,
            dimensions: e.dimensions.clone(),
        }
    }
}
