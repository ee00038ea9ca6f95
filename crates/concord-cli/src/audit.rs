//! `concord audit`: everything Concord can tell about a demonstration file, without changing
//! it — the conflict report, the split network's uncertainty and the option classes the
//! Option Class step would form — as `audit.json` plus an HTML page with SVG plots.
//!
//! ```text
//! concord audit FILE --report DIR [--sigma S] [--top K] [--epochs E] [--seed S] [--progress never|auto|always]
//! ```
//!
//! The settings are the other commands' defaults: the Conflict Value Algorithm with `--sigma`
//! (0.1), per action column, on min-max normalised states and with actions measured on their
//! action space's range (`--continuous`/`--discrete`, else the data's own range, as the
//! Option Class step's CVA detector does); the split network of `concord uncertainty --method
//! split` (`--epochs`, `--seed`); and the Option Class step of `concord clean` (split-network
//! detector with the same schedule and seed, automatic threshold, kernel-density labels).
//! The network is trained once: the Option Class step's detector is that network, and the
//! uncertainty section reports its prediction. Only for a Concord JSON file whose
//! `original_row` is not ascending, or a file too small for the Option Class step to score,
//! is a second network trained for the uncertainty section.
//! Nothing is written outside `DIR`; a file in `DIR` that would replace the input is refused.
//! The files are one output set (`crate::output`): staged, then committed together with
//! `audit.json` last as its seal (`output_set`), so `concord verify DIR` checks them.
//! `DIR` receives:
//!
//! | file | content |
//! |---|---|
//! | `audit.json` | the numbers: summaries, classes, the plane (schema in `docs/audit.md`) |
//! | `points.csv` | per row: its largest conflict and partner, the split network's mean and variance, its class, per action column |
//! | `index.html` | the report page linking everything else (no scripts, no external files) |
//! | `conflict.svg` | the state plane, each row coloured by its largest conflict, one panel per action column (one colour scale for all, so columns compare) |
//! | `uncertainty.svg` | the state plane coloured by the split network's variance, one panel per action column |
//! | `clusters.svg` | the state plane with the rows of each option class coloured by class, one panel per action column |
//! | `histograms.svg` | per option class (the 12 largest), the histogram of its actions with the label it would get (only when there are classes) |
//!
//! The state plane is the two state columns; with a single state column it is that column
//! against the panel's action column; with more, `concord::conflict_plane`'s plane (across:
//! where two rows that conflict move apart; up: the conflicting rows' mean motion).
//! `plot_axes` in the JSON names the axes (and gives a projection's weights). A figure
//! draws at most [`MAX_POINTS_PER_FIGURE`] points (one row in `k` beyond that, said in each
//! panel's title); `points.csv` has every row.
//!
//! # `audit.json` and `points.csv`
//!
//! One JSON object, versioned (keys may be added within a version, never removed or
//! renamed): `file`, `rows`, `trajectories`, `state_columns`, `action_columns`, `plot_axes`,
//! `conflict`, `uncertainty`, `option_classes` and `files`. The per-row figures are in
//! `points.csv` (`concord::schema::write_audit_points_csv`), a table any data frame reads,
//! so the JSON stays a summary whatever the dataset's size (version 2 had them in the JSON
//! as `points`: 315 MB at 300,000 rows). Every key and column, with its type and meaning,
//! is documented in `docs/audit.md`.

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::Args;
use concord::schema::{self, AuditPoint};
use concord::{CleanParams, ConflictParams, ConflictPlane, ResolutionKind, conflict_plane};
use concord_conflict::{ConflictReport, Sigma};
use concord_data::Dataset;
use concord_options::{CorrectionReport, OptionClass};
use concord_plot::{
    Axis, Colour, Figure, Layer, Link, Page, Panel, Scale, Section, Table, render_svg,
};
use concord_uncertainty::{Method, Prediction};
use serde::Serialize;

use crate::args::DataArgs;
use crate::conflict::number;
use crate::output::{OutputSet, Pending, check_directory_outputs, sealed};
use crate::{CliError, progress};

/// Arguments of `concord audit`.
#[derive(Args, Debug)]
pub struct AuditArgs {
    #[command(flatten)]
    data: DataArgs,
    /// Directory for audit.json, points.csv, the SVG plots and index.html (created if missing; files
    /// of an earlier audit in it are replaced only with --force).
    #[arg(long, value_name = "DIR")]
    report: PathBuf,
    /// Replace the files of an earlier audit in --report.
    #[arg(long)]
    force: bool,
    /// Width of the conflict's state weight exp(-delta^2 / (2 sigma^2)), in normalised RMS
    /// state distance.
    #[arg(long, value_name = "S", default_value_t = Sigma::DEFAULT.get())]
    sigma: f64,
    /// Most conflicting pairs listed per action column.
    #[arg(long, value_name = "K", default_value_t = 5)]
    top: usize,
    /// Epochs of the split network (per stage), for the uncertainty and the option classes;
    /// default: 500, at least 4,000 and at most 20,000 steps; given, exactly that many epochs.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    epochs: Option<u32>,
    /// Seed of every random draw; the same seed gives the same report.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

const JSON: &str = crate::output::AUDIT_SEAL;
const POINTS: &str = "points.csv";
const HTML: &str = "index.html";
/// The figures' names; each is drawn to `<name>.svg` (see [`svg`]).
const CONFLICT: &str = "conflict";
const UNCERTAINTY: &str = "uncertainty";
const CLUSTERS: &str = "clusters";
const HISTOGRAMS: &str = "histograms";
const FIGURES: [&str; 4] = [CONFLICT, UNCERTAINTY, CLUSTERS, HISTOGRAMS];

/// The file a figure named `name` is drawn to.
fn svg(name: &str) -> String {
    format!("{name}.svg")
}

#[derive(Serialize)]
struct Audit<'a> {
    schema_version: u32,
    file: String,
    rows: usize,
    trajectories: usize,
    state_columns: &'a [String],
    action_columns: &'a [String],
    plot_axes: PlotAxes<'a>,
    conflict: ConflictSummary<'a>,
    uncertainty: UncertaintySummary<'a>,
    option_classes: ClassSummary<'a>,
    files: Files,
}

#[derive(Serialize)]
struct PlotAxes<'a> {
    x: &'a str,
    y: Option<&'a str>,
    /// A projection's axes: per axis, a weight per state column over the states min-max
    /// normalised to `[0, 1]` (`None`: `x` and `y` are state columns).
    weights: Option<AxisWeights<'a>>,
}

#[derive(Serialize)]
struct AxisWeights<'a> {
    x: &'a [f64],
    y: &'a [f64],
}

#[derive(Serialize)]
struct ConflictSummary<'a> {
    sigma: f64,
    dimensions: Vec<ConflictDimension<'a>>,
}

#[derive(Serialize)]
struct ConflictDimension<'a> {
    name: &'a str,
    action_range: (f64, f64),
    matrix_mean: f64,
    max: f64,
    mean_point_max: f64,
    top_pairs: Vec<schema::Pair>,
}

#[derive(Serialize)]
struct UncertaintySummary<'a> {
    method: &'static str,
    estimator: &'static str,
    seed: u64,
    epochs: Option<u32>,
    dimensions: Vec<VarianceDimension<'a>>,
}

#[derive(Serialize)]
struct VarianceDimension<'a> {
    name: &'a str,
    mean_variance: f64,
    max_variance: f64,
}

#[derive(Serialize)]
struct ClassSummary<'a> {
    detector: &'a str,
    mean_nn_distance: f64,
    eps: f64,
    channels: Vec<schema::Channel>,
    would_change: usize,
    classes: Vec<Class<'a>>,
}

/// An option class as the report has it, with file rows instead of dataset positions and
/// the values it would change.
#[derive(Serialize)]
struct Class<'a> {
    id: usize,
    dimensions: &'a [String],
    rows: &'a [usize],
    trajectories: &'a [u32],
    fringe_rows: usize,
    histogram: Vec<Vec<schema::Bin>>,
    label: &'a [f64],
    rejected: Option<&'a [f64]>,
    reason: schema::Reason,
    scores: schema::Stats,
    would_change: usize,
    changes: Vec<WouldChange<'a>>,
}

#[derive(Serialize)]
struct WouldChange<'a> {
    row: usize,
    trajectory: u32,
    dimension: &'a str,
    old: f64,
    new: f64,
}

#[derive(Serialize)]
struct Files {
    html: &'static str,
    points: &'static str,
    plots: Vec<String>,
}

/// Runs the command; `when` says whether to report progress.
pub fn run(args: &AuditArgs, when: progress::When) -> Result<(), CliError> {
    let data = args.data.read()?;
    args.data
        .warn_groups_compared(&data, "the audit (the thesis rule's classes)");
    let conflict_settings = ConflictParams {
        sigma: args.sigma,
        top_k: args.top,
        ..ConflictParams::default()
    }
    .check()
    .map_err(concord::Error::from)?;
    // The audit shows the thesis' detector pipeline, scores and selections included.
    let cleaner = CleanParams {
        resolution: ResolutionKind::Thesis,
        seed: args.seed,
        epochs: args.epochs,
        ..CleanParams::default()
    }
    .check()
    .map_err(concord::Error::from)?;
    let mut pending = prepare_dir(&args.report, &args.data.file, args.force)?;

    let bar = progress::reporter(when);
    let concord::Audit {
        conflicts,
        cleaning: classes,
        prediction,
        estimator,
    } = cleaner.audit(&data, &conflict_settings, bar.as_ref())?;
    let report = &classes.report;

    let plane = StatePlane::of(&data, &conflicts)?;
    let membership: Vec<Vec<Option<usize>>> = data
        .action_names()
        .iter()
        .map(|name| report.class_of(name))
        .collect();
    let figures = figures(&data, &plane, &conflicts, &prediction, report, &membership);
    let audit = Audit {
        schema_version: schema::AUDIT_VERSION,
        file: args.data.file.display().to_string(),
        rows: data.len(),
        trajectories: data.trajectory_ids().len(),
        state_columns: data.state_names(),
        action_columns: data.action_names(),
        plot_axes: {
            let (x, y) = plane.labels();
            PlotAxes {
                x,
                y,
                weights: plane.projection.as_ref().map(|p| AxisWeights {
                    x: &p.across,
                    y: &p.along,
                }),
            }
        },
        conflict: conflict_summary(&data, &conflicts),
        uncertainty: UncertaintySummary {
            method: Method::Split.as_str(),
            estimator,
            seed: args.seed,
            epochs: args.epochs,
            dimensions: variance_summary(&data, &prediction),
        },
        option_classes: class_summary(&data, report),
        files: Files {
            html: HTML,
            points: POINTS,
            plots: figures.iter().map(|f| svg(&f.name)).collect(),
        },
    };

    // Every file is staged first and the set lands at once, `audit.json` (its seal) last: an
    // audit that fails half-way leaves the earlier report whole, and an earlier audit's plot
    // that this one does not draw goes with it.
    for name in FIGURES {
        let path = args.report.join(svg(name));
        match figures.iter().find(|f| f.name == name) {
            Some(figure) => {
                let text = render_svg(figure).map_err(|e| CliError::Output(e.to_string()))?;
                pending.stage_file(&path, |out| out.write_all(text.as_bytes()))?;
            }
            None => pending.leave_out(&path)?,
        }
    }
    let points = points(&data, &conflicts, &prediction, &membership);
    pending.stage_file(&args.report.join(POINTS), |out| {
        schema::write_audit_points_csv(data.action_names(), &points, out)
    })?;
    let page = page(&audit, &plane, &data);
    // The page may only link what this commit writes (the set's seal and staged files).
    let unknown: Vec<&str> = page
        .local_files()
        .into_iter()
        .filter(|f| !pending.writes(&args.report.join(f)))
        .collect();
    if !unknown.is_empty() {
        return Err(CliError::Output(format!(
            "{}: the report would link files it does not write: {}",
            args.report.display(),
            unknown.join(", ")
        )));
    }
    let html = page.to_html();
    pending.stage_file(&args.report.join(HTML), |out| {
        out.write_all(html.as_bytes())
    })?;
    let json = serde_json::to_value(&audit).map_err(|e| CliError::Output(e.to_string()))?;
    pending.commit(|manifest| sealed(json, manifest))?;
    print_text(&audit, &args.report);
    Ok(())
}

/// Checks that the audit replaces nothing in `dir` without `--force` (nor the input),
/// creates `dir`, and prepares the audit's files as one output set sealed by `audit.json`
/// (its lock held from here on).
fn prepare_dir(dir: &Path, input: &Path, force: bool) -> Result<Pending, CliError> {
    let members = FIGURES
        .map(svg)
        .into_iter()
        .chain([POINTS.to_owned(), HTML.to_owned()]);
    check_directory_outputs(
        dir,
        std::iter::once(JSON.to_owned()).chain(members.clone()),
        "--report",
        &[input],
        force,
    )?;
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::Output(format!("{}: {e}", dir.display())))?;
    members
        .fold(OutputSet::new(force), |set, name| set.file(dir.join(name)))
        .seal(dir.join(JSON))
        .prepare(&[input])
}

/// Where the rows sit in the plots. Two state columns are drawn as they are (first across);
/// one state column is drawn against each panel's action; more, on [`conflict_plane`]'s
/// plane, which shows where the conflicting rows part whichever columns that happens in.
/// Labels and coordinates are worked out once, for every panel.
struct StatePlane {
    /// The label across and every row's coordinate.
    across: (String, Vec<f64>),
    /// The label up and every row's coordinate (`None`: each panel's action).
    up: Option<(String, Vec<f64>)>,
    /// The projection behind the axes (`None`: they are state columns).
    projection: Option<ConflictPlane>,
}

impl StatePlane {
    fn of(data: &Dataset, conflicts: &ConflictReport) -> Result<Self, CliError> {
        let names = data.state_names();
        let column = |j: usize| (names[j].clone(), data.states().column(j).collect());
        Ok(match data.state_dim() {
            1 => Self {
                across: column(0),
                up: None,
                projection: None,
            },
            2 => Self {
                across: column(0),
                up: Some(column(1)),
                projection: None,
            },
            _ => {
                let plane = conflict_plane(data, conflicts)?;
                let (x, y) = plane.project(data)?;
                Self {
                    across: (axis_label("across", &plane.across, names), x),
                    up: Some((axis_label("along", &plane.along, names), y)),
                    projection: Some(plane),
                }
            }
        })
    }

    /// The axes' labels (`y`: `None` when each panel's action is up).
    fn labels(&self) -> (&str, Option<&str>) {
        (&self.across.0, self.up.as_ref().map(|(l, _)| l.as_str()))
    }

    /// The axes and the points' coordinates for the panel of action column `k`.
    fn coordinates(&self, data: &Dataset, k: usize) -> ((Axis, Axis), (Vec<f64>, Vec<f64>)) {
        let (x_label, x) = &self.across;
        let (y_label, y) = match &self.up {
            Some((label, y)) => (label.clone(), y.clone()),
            None => (
                data.action_names()[k].clone(),
                data.actions().column(k).collect(),
            ),
        };
        (
            (Axis::new(x_label.clone()), Axis::new(y_label)),
            (x.clone(), y),
        )
    }

    fn describe(&self, data: &Dataset) -> String {
        let (x, y) = self.labels();
        match (&self.projection, y) {
            (_, None) => format!(
                "The data have one state column, so the plots show {x} across and each panel's action column up."
            ),
            (None, Some(y)) => format!("The plots show the state plane: {x} across, {y} up."),
            (Some(_), Some(y)) => format!(
                "The states have {} columns, so the plots show a plane built from how two rows that conflict move apart (each state column min-max normalised to [0, 1]; a row's motion over its next ten steps less that of the row it conflicts with most, weighted by the square of the conflict): across, where two options part ({x}); up, the conflicting rows' mean motion without that direction ({y}). The labels name the largest weights; audit.json has all of them (plot_axes.weights).",
                data.state_dim()
            ),
        }
    }
}

/// `"across: 0.71 x + 0.52 q3 - 0.33 y"`: the axis' largest weights, at most three, those
/// below 0.1 left out (all of them are in `audit.json`).
fn axis_label(name: &str, weights: &[f64], names: &[String]) -> String {
    let mut order: Vec<usize> = (0..weights.len()).collect();
    order.sort_by(|&a, &b| {
        weights[b]
            .abs()
            .total_cmp(&weights[a].abs())
            .then(a.cmp(&b))
    });
    let mut label = format!("{name}:");
    let shown = order
        .iter()
        .take(3)
        .enumerate()
        .filter(|&(i, &c)| i == 0 || weights[c].abs() >= 0.1);
    for (i, &c) in shown {
        let w = weights[c];
        let sign = if w < 0.0 {
            " -"
        } else if i == 0 {
            ""
        } else {
            " +"
        };
        label.push_str(&format!("{sign} {:.2} {}", w.abs(), names[c]));
    }
    label
}

fn conflict_summary<'a>(data: &Dataset, report: &'a ConflictReport) -> ConflictSummary<'a> {
    ConflictSummary {
        sigma: report.sigma.get(),
        dimensions: report
            .dimensions
            .iter()
            .zip(data.action_space().dims())
            .map(|(d, dim)| ConflictDimension {
                name: &d.name,
                action_range: dim.bounds(),
                matrix_mean: d.matrix_mean,
                max: d.max(),
                mean_point_max: d.point_max.iter().sum::<f64>() / d.point_max.len().max(1) as f64,
                top_pairs: d.top_pairs.iter().map(Into::into).collect(),
            })
            .collect(),
    }
}

fn variance_summary<'a>(data: &'a Dataset, p: &Prediction) -> Vec<VarianceDimension<'a>> {
    data.action_names()
        .iter()
        .enumerate()
        .map(|(k, name)| VarianceDimension {
            name,
            mean_variance: p.variance.column(k).sum::<f64>() / data.len() as f64,
            max_variance: p.variance.column(k).fold(0.0, f64::max),
        })
        .collect()
}

fn class_summary<'a>(data: &Dataset, report: &'a CorrectionReport) -> ClassSummary<'a> {
    let classes = report
        .classes
        .iter()
        .map(|c: &'a OptionClass| {
            let changes: Vec<WouldChange<'a>> = report
                .changes
                .iter()
                .filter(|ch| ch.class == c.id)
                .map(|ch| WouldChange {
                    row: data.original_row()[ch.row],
                    trajectory: ch.trajectory,
                    dimension: &ch.name,
                    old: ch.old,
                    new: ch.new,
                })
                .collect();
            let view = schema::Class::from(c);
            Class {
                id: c.id,
                dimensions: &c.dimensions,
                rows: &c.original_rows,
                trajectories: &c.trajectories,
                fringe_rows: c.fringe_rows,
                histogram: view.histogram,
                label: &c.label,
                rejected: c.rejected.as_deref(),
                reason: view.reason,
                scores: view.scores,
                would_change: changes.len(),
                changes,
            }
        })
        .collect();
    ClassSummary {
        detector: &report.detector,
        mean_nn_distance: report.mean_nn_distance,
        eps: report.eps,
        channels: report.channels.iter().map(Into::into).collect(),
        would_change: report.changes.len(),
        classes,
    }
}

fn points(
    data: &Dataset,
    conflicts: &ConflictReport,
    p: &Prediction,
    membership: &[Vec<Option<usize>>],
) -> Vec<AuditPoint> {
    let original = data.original_row();
    (0..data.len())
        .map(|i| AuditPoint {
            row: original[i],
            trajectory: data.trajectory()[i],
            step: data.step()[i],
            max_conflict: conflicts
                .dimensions
                .iter()
                .map(|d| d.point_max[i])
                .collect(),
            conflict_partner: conflicts
                .dimensions
                .iter()
                .map(|d| d.point_partner[i].map(|j| original[j]))
                .collect(),
            mean: p.mean.row(i).to_vec(),
            variance: p.variance.row(i).to_vec(),
            class: membership.iter().map(|m| m[i]).collect(),
        })
        .collect()
}

/// The figures, each drawn to `<name>.svg`.
fn figures(
    data: &Dataset,
    plane: &StatePlane,
    conflicts: &ConflictReport,
    p: &Prediction,
    report: &CorrectionReport,
    membership: &[Vec<Option<usize>>],
) -> Vec<Figure> {
    let dims = data.action_names();
    let columns = dims.len().min(3);
    let largest = conflicts
        .dimensions
        .iter()
        .map(|d| d.max())
        .fold(0.0, f64::max);
    // Conflicts are never negative: with none at all the scale still starts at 0.
    let conflict_scale = Scale {
        label: "max conflict".into(),
        range: Some((0.0, if largest > 0.0 { largest } else { 1.0 })),
        ..Scale::default()
    };
    let shown = Shown::of(data.len(), dims.len());
    let shaded = |k: usize, title: String, value: Vec<f64>, scale: Scale| {
        let (axes, (x, y)) = plane.coordinates(data, k);
        let points = (shown.pick(&x), shown.pick(&y));
        Panel::shaded(
            shown.titled(title),
            axes,
            "",
            points,
            shown.pick(&value),
            scale,
        )
    };
    let conflict = Figure {
        name: CONFLICT.into(),
        title: format!(
            "Largest conflict of each row (sigma {})",
            conflicts.sigma.get()
        ),
        columns,
        panels: conflicts
            .dimensions
            .iter()
            .enumerate()
            .map(|(k, d)| {
                shaded(
                    k,
                    format!("action {}", d.name),
                    d.point_max.clone(),
                    conflict_scale.clone(),
                )
            })
            .collect(),
    };
    let uncertainty = Figure {
        name: UNCERTAINTY.into(),
        title: "Split-network variance of each row".into(),
        columns,
        panels: dims
            .iter()
            .enumerate()
            .map(|(k, name)| {
                shaded(
                    k,
                    format!("action {name}"),
                    p.variance.column(k).collect(),
                    Scale {
                        label: format!("variance of {name}"),
                        range: None,
                        ..Scale::default()
                    },
                )
            })
            .collect(),
    };
    let clusters = Figure {
        name: CLUSTERS.into(),
        title: "Option classes (grey: rows in no class)".into(),
        columns,
        panels: dims
            .iter()
            .enumerate()
            .map(|(k, name)| {
                let (axes, (x, y)) = plane.coordinates(data, k);
                let points = (shown.pick(&x), shown.pick(&y));
                let n = report
                    .classes
                    .iter()
                    .filter(|c| c.dimensions.contains(name))
                    .count();
                Panel::clusters(
                    shown.titled(format!("action {name}: option classes: {n}")),
                    axes,
                    "option class",
                    points,
                    shown.pick(&membership[k]),
                )
            })
            .collect(),
    };
    let mut out = vec![conflict, uncertainty, clusters];
    // The largest classes only: hundreds of panels make a page no one reads (and an SVG
    // tens of thousands of pixels tall); audit.json lists every class.
    let mut largest: Vec<&OptionClass> = report.classes.iter().collect();
    largest.sort_by_key(|c| (usize::MAX - c.rows.len(), c.id));
    largest.truncate(MAX_HISTOGRAM_CLASSES);
    let histograms: Vec<Panel> = largest
        .into_iter()
        .flat_map(|c| {
            c.dimensions.iter().zip(&c.histogram).zip(&c.label).map(
                move |((name, bins), &label)| {
                    let range = dims
                        .iter()
                        .position(|n| n == name)
                        .map_or((0.0, 0.0), |k| data.action_space().dims()[k].bounds());
                    histogram_panel(c, name, bins, label, range)
                },
            )
        })
        .collect();
    if !histograms.is_empty() {
        out.push(Figure {
            name: HISTOGRAMS.into(),
            title: if report.classes.len() > MAX_HISTOGRAM_CLASSES {
                format!(
                    "Actions per option class: the {MAX_HISTOGRAM_CLASSES} largest of {} (all in audit.json)",
                    report.classes.len()
                )
            } else {
                "Actions per option class".into()
            },
            columns: histograms.len().min(3),
            panels: histograms,
        });
    }
    out
}

/// Histogram panels are drawn for this many of the largest classes.
const MAX_HISTOGRAM_CLASSES: usize = 12;

/// Points drawn per state-plane figure, over all its panels: keeps every SVG a few
/// megabytes at most (about 92 bytes a point, measured) whatever the number of rows.
const MAX_POINTS_PER_FIGURE: usize = 40_000;

/// The rows a state-plane figure draws: all of them, or every `stride`-th when there are
/// more than its panels' share of [`MAX_POINTS_PER_FIGURE`] (the same rows in every panel
/// and figure, so they compare; audit.json has every row).
struct Shown {
    rows: usize,
    stride: usize,
}

impl Shown {
    fn of(rows: usize, panels: usize) -> Self {
        let per_panel = (MAX_POINTS_PER_FIGURE / panels.max(1)).max(1);
        Self {
            rows,
            stride: rows.div_ceil(per_panel).max(1),
        }
    }

    fn pick<T: Clone>(&self, values: &[T]) -> Vec<T> {
        values.iter().step_by(self.stride).cloned().collect()
    }

    /// `title`, saying which rows are drawn when not all are.
    fn titled(&self, title: String) -> String {
        if self.stride == 1 {
            title
        } else {
            format!(
                "{title} (one row in {} of {} drawn)",
                self.stride, self.rows
            )
        }
    }
}

fn histogram_panel(
    class: &OptionClass,
    name: &str,
    bins: &[concord_options::HistogramBin],
    label: f64,
    action_range: (f64, f64),
) -> Panel {
    let centres: Vec<f64> = bins.iter().map(|b| 0.5 * (b.low + b.high)).collect();
    let width = bar_width(bins, &centres, action_range);
    let tallest = bins.iter().map(|b| b.count).max().unwrap_or(0) as f64;
    let marker = |value: f64, what: &str, colour: Colour| Layer::Segments {
        label: format!("{what} {value:.3}"),
        from: vec![(value, 0.0)],
        to: vec![(value, tallest)],
        colour,
    };
    let mut layers = vec![
        Layer::Bars {
            label: "rows".into(),
            x: centres,
            height: bins.iter().map(|b| b.count as f64).collect(),
            width,
            colour: Colour::Blue,
        },
        marker(label, "label", Colour::Red),
    ];
    if let Some(rejected) = class.rejected.as_ref().and_then(|r| {
        let k = class.dimensions.iter().position(|d| d == name)?;
        r.get(k).copied()
    }) {
        layers.push(marker(rejected, "rejected", Colour::Orange));
    }
    Panel {
        title: format!("class {}: {name}, {} rows", class.id, class.rows.len()),
        x: Axis::new(name.to_owned()),
        y: Axis::new("rows"),
        layers,
    }
}

/// A continuous bin's own width; for discrete levels (bins of zero width) most of the
/// smallest gap between levels, and for a single level a tenth of the action's range (1
/// when that range is empty too).
fn bar_width(
    bins: &[concord_options::HistogramBin],
    centres: &[f64],
    (low, high): (f64, f64),
) -> f64 {
    let own = bins.first().map_or(0.0, |b| b.high - b.low);
    if own > 0.0 {
        return own;
    }
    let gap = centres
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|g| *g > 0.0)
        .fold(f64::INFINITY, f64::min);
    if gap.is_finite() {
        0.8 * gap
    } else if high > low {
        0.1 * (high - low)
    } else {
        1.0
    }
}

fn page(audit: &Audit<'_>, plane: &StatePlane, data: &Dataset) -> Page {
    let conflict_rows = audit
        .conflict
        .dimensions
        .iter()
        .map(|d| {
            let pair = d.top_pairs.first().map_or_else(
                || "none".to_owned(),
                |p| {
                    format!(
                        "rows {} (trajectory {}) and {} (trajectory {}): {}",
                        p.original_i,
                        p.trajectory_i,
                        p.original_j,
                        p.trajectory_j,
                        number(p.conflict)
                    )
                },
            );
            vec![
                d.name.to_owned(),
                number(d.matrix_mean),
                number(d.max),
                number(d.mean_point_max),
                pair,
            ]
        })
        .collect();
    let variance_rows = audit
        .uncertainty
        .dimensions
        .iter()
        .map(|d| {
            vec![
                d.name.to_owned(),
                number(d.mean_variance),
                number(d.max_variance),
            ]
        })
        .collect();
    let classes = &audit.option_classes;
    let class_rows = classes
        .classes
        .iter()
        .map(|c| {
            vec![
                c.id.to_string(),
                c.dimensions.join(", "),
                c.rows.len().to_string(),
                c.trajectories.len().to_string(),
                values(c.label),
                c.rejected.map_or_else(|| "-".to_owned(), values),
                c.would_change.to_string(),
            ]
        })
        .collect();
    let mut sections = vec![
        Section {
            heading: "Conflict".into(),
            text: format!(
                "Conflict Value Algorithm (sigma {}), per action column: two rows conflict \
                 when their states are close (min-max normalised) and their actions differ \
                 (as a fraction of the action's range: {}). Each row is coloured by its \
                 largest conflict with any other row; all panels share one colour scale.",
                audit.conflict.sigma,
                audit
                    .conflict
                    .dimensions
                    .iter()
                    .map(|d| format!("{} {} to {}", d.name, d.action_range.0, d.action_range.1))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            image: Some(svg(CONFLICT)),
            table: Some(Table {
                header: header(&[
                    "action",
                    "matrix mean",
                    "max",
                    "mean per-row max",
                    "most conflicting pair",
                ]),
                rows: conflict_rows,
            }),
            ..Section::default()
        },
        Section {
            heading: "Uncertainty".into(),
            text: format!(
                "The {} (seed {}): its predicted variance, in the actions' units, is high where \
                 demonstrations of the same state contradict each other.",
                audit.uncertainty.estimator, audit.uncertainty.seed
            ),
            image: Some(svg(UNCERTAINTY)),
            table: Some(Table {
                header: header(&["action", "mean variance", "max variance"]),
                rows: variance_rows,
            }),
            ..Section::default()
        },
        Section {
            heading: "Option classes".into(),
            text: format!(
                "The clusters of conflicting rows the Option Class step would relabel \
                 ({} detector, DBSCAN radius {}), and the label each would get: {} values \
                 would change. Nothing was changed; concord clean applies them.",
                classes.detector,
                number(classes.eps),
                classes.would_change
            ),
            image: Some(svg(CLUSTERS)),
            table: Some(Table {
                header: header(&[
                    "class",
                    "action",
                    "rows",
                    "trajectories",
                    "label",
                    "rejected",
                    "would change",
                ]),
                rows: class_rows,
            }),
            ..Section::default()
        },
    ];
    if audit.files.plots.contains(&svg(HISTOGRAMS)) {
        sections.push(Section {
            heading: "Actions per option class".into(),
            text: "Per class, the histogram of its actions as they are. The red line is the \
                   class's label (the highest density peak), the orange one the alternative it \
                   competes with. With smooth replacement (the default of concord clean) a \
                   class whose action moves a state coordinate is split across it and each \
                   part takes the peak pointing away from the split, so values may change \
                   towards either; audit.json lists every value that would change."
                .into(),
            image: Some(svg(HISTOGRAMS)),
            ..Section::default()
        });
    }
    sections.push(Section {
        heading: "Files".into(),
        text: "Every number on this page is in audit.json; per row, its conflicts, the \
               network's means and variances and its class are in points.csv (schemas: \
               docs/audit.md)."
            .into(),
        links: [JSON, POINTS]
            .into_iter()
            .chain(audit.files.plots.iter().map(String::as_str))
            .map(|f| Link {
                label: f.to_owned(),
                href: f.to_owned(),
            })
            .collect(),
        ..Section::default()
    });
    Page {
        title: format!("Concord audit of {}", audit.file),
        intro: format!(
            "{} rows in {} trajectories; states {}; actions {}. The file was only read.\n\n{}",
            audit.rows,
            audit.trajectories,
            audit.state_columns.join(", "),
            audit.action_columns.join(", "),
            plane.describe(data)
        ),
        sections,
    }
}

fn header(names: &[&str]) -> Vec<String> {
    names.iter().map(|&n| n.to_owned()).collect()
}

fn values(v: &[f64]) -> String {
    v.iter().map(|x| number(*x)).collect::<Vec<_>>().join(", ")
}

fn print_text(audit: &Audit<'_>, dir: &Path) {
    println!(
        "{}: {} rows in {} trajectories",
        audit.file, audit.rows, audit.trajectories
    );
    for (c, u) in audit
        .conflict
        .dimensions
        .iter()
        .zip(&audit.uncertainty.dimensions)
    {
        println!(
            "  {:<12} conflict matrix mean {}, max {}; variance mean {}, max {}",
            c.name,
            number(c.matrix_mean),
            number(c.max),
            number(u.mean_variance),
            number(u.max_variance)
        );
    }
    println!(
        "  {} option classes; {} values would change (none were)",
        audit.option_classes.classes.len(),
        audit.option_classes.would_change
    );
    println!("wrote {}", dir.join(HTML).display());
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bound the cap exists for (issue 16: every SVG under 5 MB): a figure of as many
    /// points as it allows, in seven panels, with many-digit coordinates and 300 classes.
    #[test]
    fn a_figure_at_the_point_cap_is_under_five_megabytes() {
        let panels = 7;
        let shown = Shown::of(300_000, panels);
        let n = 300_000usize.div_ceil(shown.stride);
        let coordinate = |i: usize, k: u64| ((i as u64 * k) % 10_007) as f64 / 10_007.0 + 1e-9;
        let points = || {
            let x = (0..n).map(|i| coordinate(i, 7919)).collect();
            let y = (0..n).map(|i| coordinate(i, 104_729)).collect();
            (x, y)
        };
        let axes = || (Axis::new("state 0"), Axis::new("state 1"));
        let figure = |clusters: bool| Figure {
            name: "f".into(),
            title: "t".into(),
            columns: 3,
            panels: (0..panels)
                .map(|k| {
                    if clusters {
                        let class = (0..n).map(|i| (i % 4 != 0).then_some(i % 300)).collect();
                        Panel::clusters(format!("a{k}"), axes(), "option class", points(), class)
                    } else {
                        let value = (0..n).map(|i| coordinate(i, 31)).collect();
                        let scale = Scale {
                            label: "v".into(),
                            range: None,
                            ..Scale::default()
                        };
                        Panel::shaded(format!("a{k}"), axes(), "", points(), value, scale)
                    }
                })
                .collect(),
        };
        for clusters in [false, true] {
            let svg = render_svg(&figure(clusters)).unwrap();
            assert!(svg.len() < 5_000_000, "{clusters}: {} bytes", svg.len());
        }
    }

    /// Two trajectories up a corridor, one stepping left and one right, with the state
    /// columns `cols` of `[lateral, forward, steps counted]`.
    fn corridor(cols: &[usize]) -> Dataset {
        let names = ["x", "y", "clock"];
        let (mut states, mut actions, mut trajectory) = (Vec::new(), Vec::new(), Vec::new());
        for (t, side) in [(0, -1.0), (1, 1.0)] {
            for k in 0..10 {
                let step = f64::from(k);
                let all = [0.5 + side * 0.02 * step, 0.05 * step, step];
                states.extend(cols.iter().map(|&c| all[c]));
                actions.extend_from_slice(&[side, 1.0]);
                trajectory.push(t);
            }
        }
        Dataset::builder(
            concord_data::Matrix::new(20, cols.len(), states).unwrap(),
            concord_data::Matrix::new(20, 2, actions).unwrap(),
        )
        .trajectory(trajectory)
        .state_names(cols.iter().map(|&c| names[c].to_owned()).collect())
        .action_names(vec!["a_x".into(), "a_y".into()])
        .build()
        .unwrap()
    }

    fn plane_of(data: &Dataset) -> StatePlane {
        let conflicts = concord_conflict::conflict_report(
            data,
            &concord_conflict::ConflictConfig::default(),
            &concord_data::progress::Silent,
        )
        .unwrap();
        StatePlane::of(data, &conflicts).unwrap()
    }

    #[test]
    fn two_state_columns_are_drawn_as_they_are_one_against_the_action_more_across_the_conflict() {
        let columns = corridor(&[0, 1]);
        let p = plane_of(&columns);
        assert!(p.projection.is_none());
        assert_eq!(p.labels(), ("x", Some("y")));
        let (_, (px, py)) = p.coordinates(&columns, 0);
        assert_eq!(px, columns.states().column(0).collect::<Vec<_>>());
        assert_eq!(py, columns.states().column(1).collect::<Vec<_>>());

        let line = corridor(&[1]);
        let p = plane_of(&line);
        assert_eq!(p.labels(), ("y", None));
        let ((_, up), (_, py)) = p.coordinates(&line, 1);
        assert_eq!(up.label, "a_y");
        assert_eq!(py, line.actions().column(1).collect::<Vec<_>>());

        // The clock first: the first two columns are the clock and the forward position,
        // which both sides share.
        let wide = corridor(&[2, 1, 0]);
        let p = plane_of(&wide);
        let plane = p.projection.as_ref().expect("three columns are projected");
        let (x, y) = p.labels();
        assert_eq!(x, "across: 1.00 x");
        assert!(y.is_some_and(|y| y.starts_with("along: ") && y.contains("clock")));
        let ((across, _), (px, _)) = p.coordinates(&wide, 0);
        assert_eq!(across.label, "across: 1.00 x");
        assert_eq!(plane.across.len(), 3);
        assert!(px[9] < px[19], "the sides part across");
    }

    #[test]
    fn a_large_figure_draws_every_stride_th_row_and_says_so() {
        let all = Shown::of(1_000, 7);
        assert_eq!(all.stride, 1);
        assert_eq!(all.titled("t".into()), "t");
        let rows: Vec<usize> = (0..300_000).collect();
        let shown = Shown::of(rows.len(), 7);
        let picked = shown.pick(&rows);
        assert!(
            picked.len() * 7 <= MAX_POINTS_PER_FIGURE,
            "{}",
            picked.len()
        );
        assert!(
            picked.len() * 7 * 2 > MAX_POINTS_PER_FIGURE,
            "not thinned too far"
        );
        assert_eq!(picked[1] - picked[0], shown.stride);
        assert_eq!(
            shown.titled("t".into()),
            format!("t (one row in {} of 300000 drawn)", shown.stride)
        );
    }
}
