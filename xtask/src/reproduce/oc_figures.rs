//! What the Option Class figures (thesis Figs. 4.3, 4.5-4.9, 4.11, B.1, B.2) and Tables
//! 4.1/4.2 share: their datasets and configurations, the measurements their checks use, and
//! the panels they draw. The per-row scores they show are the pass' own
//! ([`Cleaned::scores`]).

use std::collections::{BTreeSet, HashMap};
use std::sync::{Arc, Mutex, OnceLock};

use concord_data::progress::Silent;
use concord_data::{Dataset, Normaliser};
use concord_envs::{
    BENCHMARK_TRAJECTORIES, BcConfig, BcPolicy, Demonstrator, DemonstratorConfig, Env, EnvError,
    EnvSpec, Expert, behavioural_cloning, conflict_rule, generate_dataset,
};
use concord_options::{
    Cleaned, CorrectionReport, Detector, DimensionOutcome, OptionClassConfig, Outcome, PairRule,
    Training, correction_outcome, opposing_pairs, option_classes,
};
use concord_plot::{Axis, Colour, Layer, Palette, Panel, Scale};
use serde_json::{Value, json};

use super::{Check, Configuration, Options};

/// Seed of the Option Class detector and of every cloned policy in these figures.
pub const SEED: u64 = 1;

/// The split network's schedule: the default one, or a short one for `--quick` (a tenth of
/// the optimiser steps; still enough to locate Obstacle2D's conflict region).
pub fn training(quick: bool) -> Training {
    if quick {
        Training {
            epochs: 60,
            min_steps: 600,
            warm_epochs: 10,
            ..Training::default()
        }
    } else {
        Training::default()
    }
}

/// The default Option Class configuration (the joint resolution) with `detector` and
/// [`SEED`]: what a user gets, so the figures' "default" column is the default. Its pass
/// has one joint score channel, which [`normalised_scores`] reads for every dimension.
pub fn config(detector: Detector) -> OptionClassConfig {
    OptionClassConfig {
        detector,
        seed: SEED,
        ..OptionClassConfig::default()
    }
}

/// The default configuration with the split network on `training(quick)`.
pub fn split_config(quick: bool) -> OptionClassConfig {
    config(Detector::SplitNet(training(quick)))
}

/// `configuration`'s settings with `detector` and [`SEED`].
pub fn configured(configuration: Configuration, detector: Detector) -> OptionClassConfig {
    match configuration {
        Configuration::Thesis => OptionClassConfig {
            detector,
            ..OptionClassConfig::thesis(SEED)
        },
        Configuration::Default => config(detector),
    }
}

/// `configuration`'s settings with the split network on `training(quick)`.
pub fn split_configured(configuration: Configuration, quick: bool) -> OptionClassConfig {
    configured(configuration, Detector::SplitNet(training(quick)))
}

/// The cache of one shared run: a value per [`Options`] (`--quick`, the data's seeds).
pub type Cache<T> = OnceLock<Mutex<HashMap<Options, Arc<T>>>>;

/// A value computed once per process and [`Options`]: figures that show the same run (4.6,
/// 4.7 and 4.9's comparison; Tables 4.1 and 4.2) share it, whichever runs first.
pub fn cached<T: Send + Sync + 'static>(
    cell: &'static Cache<T>,
    options: &Options,
    make: impl FnOnce() -> Result<T, String>,
) -> Result<Arc<T>, String> {
    let mut map = cell
        .get_or_init(|| Mutex::new(HashMap::new()))
        .lock()
        .map_err(|_| "a reproduction panicked while holding the cache".to_string())?;
    if let Some(v) = map.get(options) {
        return Ok(Arc::clone(v));
    }
    let v = Arc::new(make()?);
    map.insert(*options, Arc::clone(&v));
    Ok(v)
}

/// One single-run Option Class pass over a dataset, with everything the figures show.
pub struct SingleRun {
    /// The demonstrations.
    pub data: Dataset,
    /// The pass' settings.
    pub config: OptionClassConfig,
    /// The corrected data, the report, and the scores and selections behind them.
    pub cleaned: Cleaned,
    /// The opposing-pair rule of the environment.
    pub rule: PairRule,
    /// The correction judged by that rule.
    pub outcome: Outcome,
}

impl SingleRun {
    /// Cleans and judges `data`.
    pub fn new(spec: &EnvSpec, data: Dataset, config: OptionClassConfig) -> Result<Self, String> {
        let cleaned = option_classes(&data, &config, &Silent).map_err(|e| e.to_string())?;
        let rule = conflict_rule(spec, &data).map_err(|e| e.to_string())?;
        let outcome = correction_outcome(&data, &cleaned.data, &rule).map_err(|e| e.to_string())?;
        Ok(Self {
            data,
            config,
            cleaned,
            rule,
            outcome,
        })
    }

    /// Which option class of dimension `k` each row belongs to.
    pub fn classes(&self, k: usize) -> Vec<Option<usize>> {
        self.cleaned.report.class_of(&self.data.action_names()[k])
    }

    /// The pass' normalised scores of dimension `k`, per row.
    pub fn scores(&self, k: usize) -> Vec<f64> {
        normalised_scores(&self.cleaned, k)
    }
}

/// The normalised detector scores of action dimension `k` of a pass, per row: channel `k`
/// with independent dimensions, the one joint channel otherwise (the joint resolution and
/// co-dependent actions score all dimensions together).
pub fn normalised_scores(cleaned: &Cleaned, k: usize) -> Vec<f64> {
    let scores = &cleaned.scores.normalised;
    scores
        .column(k.min(scores.cols().saturating_sub(1)))
        .collect()
}

/// The rows of `data` in an opposing pair of dimension `k` (the conflict set `O`).
pub fn conflict_rows(data: &Dataset, rule: &PairRule, k: usize) -> Result<BTreeSet<usize>, String> {
    let normaliser = Normaliser::fit(data.states()).map_err(|e| e.to_string())?;
    let pairs = opposing_pairs(data, &normaliser, rule, k).map_err(|e| e.to_string())?;
    Ok(pairs.into_iter().flat_map(|(i, j)| [i, j]).collect())
}

/// Mean of `values` over `rows` (0 for no rows).
pub fn mean_over(values: &[f64], rows: impl IntoIterator<Item = usize>) -> f64 {
    let (sum, n) = rows
        .into_iter()
        .fold((0.0, 0usize), |(s, n), i| (s + values[i], n + 1));
    if n == 0 { 0.0 } else { sum / n as f64 }
}

/// The ratio of the mean score inside the conflict set to the mean outside it.
pub fn contrast(scores: &[f64], inside: &BTreeSet<usize>) -> f64 {
    let outside = (0..scores.len()).filter(|i| !inside.contains(i));
    let out = mean_over(scores, outside);
    let within = mean_over(scores, inside.iter().copied());
    if out > 0.0 {
        within / out
    } else {
        f64::INFINITY
    }
}

/// Rows the pass selected (threshold and hysteresis) in the channel that holds action
/// `name`: 0 when no channel does (the joint resolution selects by its own rule).
pub fn selected_rows(report: &CorrectionReport, name: &str) -> usize {
    report
        .channels
        .iter()
        .find(|c| c.dimensions.iter().any(|d| d == name))
        .map_or(0, |c| c.clustered_rows())
}

/// Rows whose value of dimension `k` differs between two datasets with the same rows.
pub fn changed_rows(before: &Dataset, after: &Dataset, k: usize) -> Vec<usize> {
    (0..before.len())
        .filter(|&i| before.actions().get(i, k) != after.actions().get(i, k))
        .collect()
}

/// A policy cloned from `data` with the default schedule and [`SEED`].
pub fn clone_policy(data: &Dataset) -> Result<BcPolicy, String> {
    behavioural_cloning(data, &BcConfig::default(), SEED).map_err(|e| e.to_string())
}

/// Mean `|action k|` of `policy` over the states of `rows`: near 1 where it commits to a
/// side, near 0 where it averages left and right.
pub fn commitment(
    policy: &BcPolicy,
    data: &Dataset,
    rows: &BTreeSet<usize>,
    k: usize,
) -> Result<f64, String> {
    let mut sum = 0.0;
    for &i in rows {
        sum += policy
            .predict(data.states().row(i))
            .map_err(|e| e.to_string())?[k]
            .abs();
    }
    Ok(if rows.is_empty() {
        0.0
    } else {
        sum / rows.len() as f64
    })
}

/// Rounds for the JSON (the figures do not need 17 digits).
pub fn round(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

fn rounded(values: &[f64]) -> Vec<f64> {
    values.iter().map(|&v| round(v)).collect()
}

/// The action scale of `[-1, 1]` actions: negative (left) blue, positive (right) red, the
/// thesis' colours for the two sides.
pub fn action_scale(name: &str) -> Scale {
    Scale {
        label: format!("action {name}"),
        range: Some((-1.0, 1.0)),
        palette: Palette::BlueRed,
    }
}

/// The scale of normalised detector scores.
pub fn score_scale(label: &str) -> Scale {
    Scale {
        label: label.to_owned(),
        range: Some((0.0, 1.0)),
        ..Scale::default()
    }
}

/// The two state axes a 2-D panel uses: state columns 0 and 1 (lateral and forward).
fn state_axes(data: &Dataset) -> (Axis, Axis) {
    let names = data.state_names();
    (
        Axis::new(format!("state {} (lateral)", names[0])),
        Axis::new(format!("state {} (forward)", names[1])),
    )
}

fn column(data: &Dataset, j: usize) -> Vec<f64> {
    rounded(&data.states().column(j).collect::<Vec<_>>())
}

/// States (columns 0, 1) coloured by `value` on `scale`.
pub fn state_panel(title: &str, data: &Dataset, label: &str, value: &[f64], scale: Scale) -> Panel {
    Panel::shaded(
        title,
        state_axes(data),
        label,
        (column(data, 0), column(data, 1)),
        rounded(value),
        scale,
    )
}

/// States (columns 0, 1) coloured by option class.
pub fn cluster_panel(title: &str, data: &Dataset, cluster: Vec<Option<usize>>) -> Panel {
    Panel::clusters(
        title,
        state_axes(data),
        "option classes (grey: no class)",
        (column(data, 0), column(data, 1)),
        cluster,
    )
}

/// Action `k` of a dataset as a 2-D state panel.
pub fn action_panel(title: &str, data: &Dataset, k: usize) -> Panel {
    let name = &data.action_names()[k];
    let values: Vec<f64> = data.actions().column(k).collect();
    state_panel(
        title,
        data,
        &format!("demonstrated {name}"),
        &values,
        action_scale(name),
    )
}

/// Action `k` of `policy` on a `n x n` grid over the states' bounding box (columns 0, 1;
/// further state columns at their mean, e.g. Reach3D's locked height).
pub fn prediction_panel(
    title: &str,
    data: &Dataset,
    policy: &BcPolicy,
    k: usize,
    n: usize,
) -> Result<Panel, String> {
    let bounds: Vec<(f64, f64)> = (0..data.state_dim())
        .map(|j| {
            data.states()
                .column(j)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v), b.max(v))
                })
        })
        .collect();
    let means: Vec<f64> = (0..data.state_dim())
        .map(|j| data.states().column(j).sum::<f64>() / data.len() as f64)
        .collect();
    let at = |(lo, hi): (f64, f64), i: usize| lo + (hi - lo) * i as f64 / (n - 1) as f64;
    let (mut xs, mut ys, mut values) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..n {
        for j in 0..n {
            let mut state = means.clone();
            state[0] = at(bounds[0], i);
            state[1] = at(bounds[1], j);
            values.push(policy.predict(&state).map_err(|e| e.to_string())?[k]);
            xs.push(state[0]);
            ys.push(state[1]);
        }
    }
    let (x, y) = state_axes(data);
    let name = &data.action_names()[k];
    Ok(Panel {
        title: title.to_owned(),
        x,
        y,
        layers: vec![Layer::Shaded {
            label: format!("cloned policy's {name} ({n} x {n} grid)"),
            x: rounded(&xs),
            y: rounded(&ys),
            value: rounded(&values),
            scale: action_scale(name),
        }],
    })
}

/// Points in one colour (helper for 1-D panels).
pub fn points(label: &str, x: &[f64], y: &[f64], colour: Colour) -> Layer {
    Layer::Points {
        label: label.to_owned(),
        x: rounded(x),
        y: rounded(y),
        colour,
    }
}

/// A summary of one run for the JSON `data`.
pub fn run_summary(run: &SingleRun) -> Value {
    let report = &run.cleaned.report;
    json!({
        "rows": run.data.len(),
        "trajectories": run.data.trajectory_ids().len(),
        "detector": report.detector,
        "eps": round(report.eps),
        "channels": report.channels,
        "classes": report.classes.iter().map(|c| json!({
            "id": c.id,
            "dimensions": c.dimensions,
            "rows": c.rows.len(),
            "fringe_rows": c.fringe_rows,
            "trajectories": c.trajectories.len(),
            "label": c.label,
            "rejected": c.rejected,
        })).collect::<Vec<_>>(),
        "outcome": outcome_json(&run.outcome),
    })
}

/// An [`Outcome`] for the JSON `data`.
pub fn outcome_json(o: &Outcome) -> Value {
    json!({
        "success": o.success,
        "conflict_set": o.conflict_set,
        "remaining": o.remaining,
        "overcorrected": o.overcorrected,
        "invented": o.invented,
        "stalled": o.stalled,
        "diverging_left": o.diverging_left,
        "dimensions": o.dimensions.iter().map(|d| json!({
            "name": d.name,
            "pairs_before": d.pairs_before,
            "conflict_set": d.conflict_set,
            "remaining": d.remaining,
            "diverging_left": d.diverging_left,
            "changed": d.changed,
            "overcorrected": d.overcorrected,
        })).collect::<Vec<_>>(),
    })
}

/// A single run with the policies cloned from its dirty and its corrected data: what the
/// thesis' six-panel figures (4.5-4.7, 4.9) show.
pub struct Operation {
    /// The pass.
    pub run: SingleRun,
    /// Cloned from the demonstrations.
    pub dirty: BcPolicy,
    /// Cloned from the corrected demonstrations.
    pub clean: BcPolicy,
    /// The world's obstacle and goal, drawn over every state panel (none for a world
    /// without one).
    pub outline: Vec<Layer>,
}

impl Operation {
    /// Runs the pass and clones both policies.
    pub fn new(spec: &EnvSpec, data: Dataset, config: OptionClassConfig) -> Result<Self, String> {
        let run = SingleRun::new(spec, data, config)?;
        let dirty = clone_policy(&run.data)?;
        let clean = clone_policy(&run.cleaned.data)?;
        Ok(Self {
            run,
            dirty,
            clean,
            outline: Vec::new(),
        })
    }

    /// The same operation with `outline` drawn over its state panels.
    pub fn outlined(mut self, outline: Vec<Layer>) -> Self {
        self.outline = outline;
        self
    }

    /// Another pass over the same demonstrations with `config`. The dirty policy is this
    /// one's: cloned from the same rows with the same seed, it would be the same network.
    pub fn with_config(&self, spec: &EnvSpec, config: OptionClassConfig) -> Result<Self, String> {
        let run = SingleRun::new(spec, self.run.data.clone(), config)?;
        let clean = clone_policy(&run.cleaned.data)?;
        Ok(Self {
            run,
            dirty: self.dirty.clone(),
            clean,
            outline: self.outline.clone(),
        })
    }

    /// The thesis' panels (a) data, (b) dirty policy, (c) scores, (d) classes, (e) corrected
    /// data, (f) clean policy for action dimension `k` over a 2-D state space.
    pub fn panels(&self, k: usize, score_label: &str) -> Result<Vec<Panel>, String> {
        let run = &self.run;
        let name = &run.data.action_names()[k];
        let mut corrected = action_panel(
            &format!("(e) corrected demonstrations, {name}"),
            &run.cleaned.data,
            k,
        );
        corrected.layers.push(changed_layer(
            &run.data,
            &changed_rows(&run.data, &run.cleaned.data, k),
        ));
        let mut panels = vec![
            action_panel(&format!("(a) demonstrations, {name}"), &run.data, k),
            prediction_panel(
                &format!("(b) policy cloned from (a), {name}"),
                &run.data,
                &self.dirty,
                k,
                GRID,
            )?,
            state_panel(
                &format!("(c) {score_label}, {name}"),
                &run.data,
                score_label,
                &run.scores(k),
                score_scale(&format!("normalised {score_label}")),
            ),
            cluster_panel(
                &format!("(d) DBSCAN option classes, {name}"),
                &run.data,
                run.classes(k),
            ),
            corrected,
            prediction_panel(
                &format!("(f) policy cloned from (e), {name}"),
                &run.data,
                &self.clean,
                k,
                GRID,
            )?,
        ];
        draw_over(&mut panels, &self.outline);
        Ok(panels)
    }
}

/// The rows of `data` listed in `rows` as small black points over an after-panel: what the
/// correction changed.
pub fn changed_layer(data: &Dataset, rows: &[usize]) -> Layer {
    let (x, y): (Vec<f64>, Vec<f64>) = rows
        .iter()
        .map(|&i| (data.states().get(i, 0), data.states().get(i, 1)))
        .unzip();
    points(
        &format!("changed rows ({})", rows.len()),
        &x,
        &y,
        Colour::Black,
    )
}

/// Draws `outline` (a world's obstacle and goal) over every panel of `panels`.
pub fn draw_over(panels: &mut [Panel], outline: &[Layer]) {
    for panel in panels {
        panel.layers.extend(outline.iter().cloned());
    }
}

/// An axis-aligned rectangle's outline.
fn rectangle(label: &str, (x0, y0): (f64, f64), (x1, y1): (f64, f64), colour: Colour) -> Layer {
    let corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)];
    Layer::Segments {
        label: label.to_owned(),
        from: corners.to_vec(),
        to: corners.iter().cycle().skip(1).take(4).copied().collect(),
        colour,
    }
}

/// Obstacle2D's obstacle (black square) and goal line (green, along the top).
pub fn obstacle_outline(env: &concord_envs::Obstacle2D) -> Vec<Layer> {
    let c = env.config();
    let ([cx, cy], h) = (c.obstacle_centre, c.obstacle_half_width);
    vec![
        rectangle(
            "obstacle",
            (cx - h, cy - h),
            (cx + h, cy + h),
            Colour::Black,
        ),
        Layer::Segments {
            label: "goal (y >= goal)".into(),
            from: vec![(0.0, c.goal_y)],
            to: vec![(c.arena_size, c.goal_y)],
            colour: Colour::Green,
        },
    ]
}

/// Reach3D's box (black) and goal sphere (green) projected on the `(x, y)` plane.
pub fn reach_outline(env: &concord_envs::Reach3D) -> Vec<Layer> {
    let c = env.config();
    let ([bx, by, _], [hx, hy, _]) = (c.box_centre, c.box_half_extent);
    let ([gx, gy, _], r) = (c.goal_centre, c.goal_radius);
    let circle: Vec<(f64, f64)> = (0..=32)
        .map(|i| {
            let a = std::f64::consts::TAU * f64::from(i) / 32.0;
            (round(gx + r * a.cos()), round(gy + r * a.sin()))
        })
        .collect();
    vec![
        rectangle("box", (bx - hx, by - hy), (bx + hx, by + hy), Colour::Black),
        Layer::Segments {
            label: "goal".into(),
            from: circle[..32].to_vec(),
            to: circle[1..].to_vec(),
            colour: Colour::Green,
        },
    ]
}

/// Grid points per side of a policy panel.
pub const GRID: usize = 41;

/// The Obstacle2D environment of every figure (the SPEC's defaults).
pub fn obstacle() -> Result<concord_envs::Obstacle2D, String> {
    concord_envs::Obstacle2D::new(concord_envs::Obstacle2DConfig::default())
        .map_err(|e| e.to_string())
}

/// The figures' demonstrations in `env`: benchmark set 1 (20 trajectories) of its default,
/// random-side demonstrator, which `demonstrator` (e.g. `Obstacle2D::demonstrator`) builds
/// (another set when `options` shift the data).
pub fn benchmark_data<E, X>(
    options: &Options,
    env: &E,
    demonstrator: impl Fn(&E, DemonstratorConfig) -> Result<Demonstrator<X>, EnvError>,
) -> Result<Dataset, String>
where
    E: Env + Sync,
    X: Expert + Sync,
{
    let mixed = demonstrator(env, DemonstratorConfig::default()).map_err(|e| e.to_string())?;
    generate_dataset(env, &mixed, BENCHMARK_TRAJECTORIES, options.data_seed(1))
        .map_err(|e| e.to_string())
}

/// The claim that no rewritten row is one a policy must not learn (the judge of
/// `correction_outcome`): no invented action, stalled rows at most 2% of the conflict set.
pub fn honest_check(claim: impl Into<String>, o: &Outcome) -> Check {
    Check::new(
        claim,
        json!({ "invented": o.invented, "stalled": o.stalled, "conflict_set": o.conflict_set }),
        "invented = 0, stalled <= 2% of |O|",
        o.invented == 0 && o.stalled as f64 <= 0.02 * o.conflict_set as f64,
    )
}

/// The claim that the correction resolved every conflict of one dimension: counted pairs
/// before the correction, none after.
pub fn resolved_check(claim: impl Into<String>, dim: &DimensionOutcome) -> Check {
    Check::new(
        claim,
        json!({ "before": dim.pairs_before, "after": dim.remaining }),
        "before > 0, after = 0",
        dim.pairs_before > 0 && dim.remaining == 0,
    )
}

static OBSTACLE_UE: Cache<Operation> = OnceLock::new();
static OBSTACLE_UE_THESIS: Cache<Operation> = OnceLock::new();

/// Figs. 4.6/4.7 (and 4.9's comparison): the split-network pass over benchmark set 1 with
/// `configuration`.
pub fn obstacle_ue(
    options: &Options,
    configuration: Configuration,
) -> Result<Arc<Operation>, String> {
    match configuration {
        Configuration::Default => cached(&OBSTACLE_UE, options, || {
            let env = obstacle()?;
            Ok(Operation::new(
                env.spec(),
                benchmark_data(options, &env, concord_envs::Obstacle2D::demonstrator)?,
                split_config(options.quick),
            )?
            .outlined(obstacle_outline(&env)))
        }),
        Configuration::Thesis => cached(&OBSTACLE_UE_THESIS, options, || {
            let default = obstacle_ue(options, Configuration::Default)?;
            default.with_config(
                obstacle()?.spec(),
                split_configured(Configuration::Thesis, options.quick),
            )
        }),
    }
}

/// The panels of both configurations' operations on dimension `k`: the data and the dirty
/// policy once ((a), (b), shared), then (c)-(f) of the thesis configuration and of the
/// default, each title naming its configuration.
pub fn both_panels(
    thesis: &Operation,
    default: &Operation,
    k: usize,
    score_label: &str,
) -> Result<Vec<Panel>, String> {
    let mut panels = thesis.panels(k, score_label)?;
    for p in &mut panels[2..] {
        p.title = format!("thesis: {}", p.title);
    }
    for mut p in default.panels(k, score_label)?.into_iter().skip(2) {
        p.title = format!("default: {}", p.title);
        panels.push(p);
    }
    Ok(panels)
}
