//! `concord demo`: the whole pipeline on built-in data, end to end, and what each way of
//! resolving the conflicts does to the policy a user would train.
//!
//! Obstacle2D in the thesis' discrete variant (every action rounded to `{-1, 0, 1}`, the
//! cloned agent's too), 20 demonstrations that pass the obstacle on a side drawn per
//! trajectory (seed 1): the conflict report, which episodes conflict with which, the Option
//! Class pass with its defaults, the three strategies (`relabel`, `drop-segments`,
//! `drop-episodes`), behavioural cloning on the raw data and on each result, and 25
//! evaluation rollouts of every agent from the same starts (evaluation seed 1000). Nothing
//! it prints is chosen: every number is measured on this run, whichever way it comes out.
//!
//! Writes into `--out` (default `concord-demo/`): `demos.csv`, `cleaned.csv` (relabelled),
//! `drop-segments.csv`, `drop-episodes.csv`, `cleaned.changes.csv`, `cleaned.report.json`,
//! `conflict.json`, `summary.json` (the table, the judge's verdicts, the episode conflicts),
//! and three SVG plots: `demonstrations.svg` (state space coloured by the lateral action:
//! raw, relabelled with the changed rows marked, and each drop with its dropped rows marked),
//! `conflict.svg` (conflict value per point and action dimension) and `rollouts.svg` (every
//! agent's evaluation rollouts around the obstacle).

use std::path::PathBuf;

use clap::Args;
use concord_conflict::{ConflictConfig, ConflictReport, conflict_report};
use concord_data::Dataset;
use concord_data::io::write_with;
use concord_envs::{
    ActionKind, BcConfig, DemonstratorConfig, Env, Evaluation, Obstacle2D, Obstacle2DConfig,
    Outcome, behavioural_cloning, conflict_rule, evaluate, generate_dataset,
};
use concord_options::{
    EpisodeConflict, OptionClassConfig, Outcome as Judged, Strategy, correction_outcome,
    dropping_outcome, episode_conflicts, option_classes, resolve,
};
use concord_plot::{Axis, Colour, Figure, Layer, Palette, Panel, Scale};
use serde_json::json;

use crate::output::{check_directory_outputs, write_json, write_svg};
use crate::{CliError, progress};

/// Seed of the demonstrations, the detector and the agents.
const SEED: u64 = 1;
/// Seed of the evaluation rollouts (the same start states for every agent).
const EVALUATION_SEED: u64 = 1000;
const ROLLOUTS: usize = 25;
const DEMONSTRATIONS: usize = 20;
/// Pairs of conflicting episodes printed (all are in `summary.json`).
const EPISODE_PAIRS_SHOWN: usize = 5;

/// Arguments of `concord demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Directory for the datasets and reports (created if missing; the files of an earlier
    /// demo in it are replaced only with --force).
    #[arg(long, default_value = "concord-demo")]
    out: PathBuf,
    /// Replace the files of an earlier demo in --out.
    #[arg(long)]
    force: bool,
}

/// Every file the demo writes into `--out`.
const FILES: [&str; 11] = [
    "demos.csv",
    "cleaned.csv",
    "drop-segments.csv",
    "drop-episodes.csv",
    "cleaned.changes.csv",
    "cleaned.report.json",
    "conflict.json",
    "summary.json",
    "demonstrations.svg",
    "conflict.svg",
    "rollouts.svg",
];

fn failed(e: impl std::fmt::Display) -> CliError {
    CliError::Output(e.to_string())
}

/// One training set: the raw demonstrations or a strategy's output, the judge's verdict on
/// it, and the agent cloned from it.
struct Variant {
    name: &'static str,
    file: &'static str,
    data: Dataset,
    /// Rows of the raw data the strategy changed (relabel) or dropped.
    marked: Vec<usize>,
    judged: Option<Judged>,
    evaluation: Evaluation,
}

/// Runs the command.
pub fn run(args: &DemoArgs, when: progress::When) -> Result<(), CliError> {
    let names = FILES.map(String::from);
    check_directory_outputs(&args.out, names, "--out", &[], args.force)?;
    std::fs::create_dir_all(&args.out)
        .map_err(|e| failed(format!("{}: {e}", args.out.display())))?;
    let bar = progress::reporter(when);
    let env = Obstacle2D::new(Obstacle2DConfig {
        action_kind: ActionKind::Discrete,
        ..Obstacle2DConfig::default()
    })
    .map_err(failed)?;
    let demonstrator = env
        .demonstrator(DemonstratorConfig::default())
        .map_err(failed)?;
    let demos = generate_dataset(&env, &demonstrator, DEMONSTRATIONS, SEED).map_err(failed)?;
    println!(
        "Obstacle2D, actions rounded to {{-1, 0, 1}}: {} demonstrations, {} rows; each passes the obstacle on a side drawn at random.",
        demos.trajectory_ids().len(),
        demos.len()
    );

    let conflicts =
        conflict_report(&demos, &ConflictConfig::default(), bar.as_ref()).map_err(failed)?;
    println!("\nConflict Value Algorithm (sigma 0.1):");
    for d in &conflicts.dimensions {
        println!(
            "  {:<4} matrix mean {:.4}, max {:.3}",
            d.name,
            d.matrix_mean,
            d.max()
        );
    }
    let rule = conflict_rule(env.spec(), &demos).map_err(failed)?;
    let episodes = episode_conflicts(&demos, &rule).map_err(failed)?;
    print_episode_conflicts(&episodes);

    let config = OptionClassConfig {
        seed: SEED,
        ..OptionClassConfig::default()
    };
    let cleaned = option_classes(&demos, &config, bar.as_ref()).map_err(failed)?;
    println!(
        "\nOption Classes (defaults): {} class(es), {} values changed.",
        cleaned.report.classes.len(),
        cleaned.report.changes.len(),
    );

    let bc = BcConfig::default();
    let train = |name, file, data: Dataset, marked, judged| -> Result<Variant, CliError> {
        let agent = behavioural_cloning(&data, &bc, SEED).map_err(failed)?;
        let evaluation = evaluate(&agent, &env, ROLLOUTS, EVALUATION_SEED).map_err(failed)?;
        Ok(Variant {
            name,
            file,
            data,
            marked,
            judged,
            evaluation,
        })
    };
    let mut changed: Vec<usize> = cleaned.report.changes.iter().map(|c| c.row).collect();
    changed.dedup();
    let relabelled = correction_outcome(&demos, &cleaned.data, &rule).map_err(failed)?;
    let mut variants = vec![
        train("raw", "demos.csv", demos.clone(), Vec::new(), None)?,
        train(
            "relabel",
            "cleaned.csv",
            cleaned.data.clone(),
            changed,
            Some(relabelled),
        )?,
    ];
    for (name, file, strategy) in [
        ("drop-segments", "drop-segments.csv", Strategy::DropSegments),
        ("drop-episodes", "drop-episodes.csv", Strategy::DropEpisodes),
    ] {
        let resolved = resolve(&demos, &cleaned, strategy).map_err(failed)?;
        let judged = dropping_outcome(&demos, &resolved.dropped_rows, &rule).map_err(failed)?;
        variants.push(train(
            name,
            file,
            resolved.data,
            resolved.dropped_rows,
            Some(judged),
        )?);
    }
    print_table(&variants);

    let out = |name: &str| args.out.join(name);
    for v in &variants {
        debug_assert!(FILES.contains(&v.file), "{} is not in FILES", v.file);
        concord_data::io::write(out(v.file), &v.data)?;
    }
    write_with(&out("cleaned.changes.csv"), |w| {
        concord::schema::write_changes_csv(&cleaned.report, w)
    })?;
    write_json(&out("cleaned.report.json"), &cleaned.report)?;
    write_json(&out("conflict.json"), &conflicts)?;
    let summary = json!({
        "environment": "Obstacle2D, discrete actions (rounded to {-1, 0, 1})",
        "demonstrations": DEMONSTRATIONS,
        "seed": SEED,
        "evaluation_seed": EVALUATION_SEED,
        "rows": demos.len(),
        "option_classes": cleaned.report.classes.len(),
        "changes": cleaned.report.changes.len(),
        "conflict_metric": variants[1].judged,
        "dirty": evaluation_json(&variants[0].evaluation),
        "cleaned": evaluation_json(&variants[1].evaluation),
        "strategies": variants.iter().map(|v| json!({
            "name": v.name,
            "file": v.file,
            "rows": v.data.len(),
            "episodes": v.data.trajectory_ids().len(),
            "marked_rows": v.marked.len(),
            "judge": v.judged,
            "evaluation": evaluation_json(&v.evaluation),
        })).collect::<Vec<_>>(),
        "episode_conflicts": episodes,
    });
    write_json(&out("summary.json"), &summary)?;
    let figures = [
        demonstrations_figure(&env, &demos, &variants),
        conflict_figure(&env, &demos, &conflicts),
        rollouts_figure(&env, demos.state_names(), &variants),
    ];
    for figure in &figures {
        let svg = format!("{}.svg", figure.name);
        debug_assert!(FILES.contains(&svg.as_str()), "{svg} is not in FILES");
        write_svg(&out(&svg), figure)?;
    }
    println!("\nwrote {} in {}", FILES.join(", "), args.out.display());
    Ok(())
}

fn print_episode_conflicts(table: &[EpisodeConflict]) {
    println!(
        "\nEpisodes in conflict: {} pairs of episodes meet head-on (opposing actions at nearby states); the strongest:",
        table.len()
    );
    for c in table.iter().take(EPISODE_PAIRS_SHOWN) {
        println!(
            "  episode {:>2} vs {:>2}: {:>4} opposing pairs, {:>4.1}% of their rows ({})",
            c.episode,
            c.other,
            c.pairs,
            100.0 * c.share,
            c.dimensions.join(", ")
        );
    }
}

fn print_table(variants: &[Variant]) {
    println!(
        "\nBehavioural cloning (default budget, outputs rounded by the world), {ROLLOUTS} rollouts from the same starts:"
    );
    println!(
        "  {:<14} {:>5} {:>8} {:>9} {:>10} {:>8} {:>11} {:>11} {:>8} {:>7}",
        "trained on",
        "rows",
        "episodes",
        "successes",
        "collisions",
        "timeouts",
        "mean reward",
        "pairs left",
        "invented",
        "stalled"
    );
    for v in variants {
        let e = &v.evaluation;
        let judge =
            |f: fn(&Judged) -> usize| v.judged.as_ref().map_or("-".into(), |j| f(j).to_string());
        println!(
            "  {:<14} {:>5} {:>8} {:>6}/{:<2} {:>10} {:>8} {:>11.1} {:>11} {:>8} {:>7}",
            v.name,
            v.data.len(),
            v.data.trajectory_ids().len(),
            e.successes,
            e.rollouts,
            e.collisions,
            e.timeouts,
            e.mean_reward,
            judge(|j| j.remaining),
            judge(|j| j.invented),
            judge(|j| j.stalled),
        );
    }
    println!(
        "  (pairs left: converging opposing pairs of the raw data still present; invented: rewritten rows no demonstrator did near their state; stalled: moving rows rewritten to standing still)"
    );
}

fn evaluation_json(e: &Evaluation) -> serde_json::Value {
    json!({
        "rollouts": e.rollouts,
        "successes": e.successes,
        "collisions": e.collisions,
        "timeouts": e.timeouts,
        "mean_reward": e.mean_reward,
    })
}

/// The arena's square axes, named by the data's two state columns (Obstacle2D's data
/// always have exactly those two).
fn arena_axes(env: &Obstacle2D, names: &[String]) -> (Axis, Axis) {
    let size = env.config().arena_size;
    (
        Axis::fixed(format!("state {}", names[0]), 0.0, size),
        Axis::fixed(format!("state {}", names[1]), 0.0, size),
    )
}

/// The square obstacle, as a filled band over its width.
fn obstacle_layer(env: &Obstacle2D) -> Layer {
    let c = env.config();
    let ([cx, cy], h) = (c.obstacle_centre, c.obstacle_half_width);
    Layer::Band {
        label: "obstacle".into(),
        x: vec![cx - h, cx + h],
        low: vec![cy - h; 2],
        high: vec![cy + h; 2],
        colour: Colour::Black,
    }
}

/// One panel of `data` in state space with its rows coloured by `value` on `scale`.
fn shaded_panel(
    env: &Obstacle2D,
    title: String,
    data: &Dataset,
    value: Vec<f64>,
    scale: Scale,
) -> Panel {
    let mut panel = Panel::shaded(
        title,
        arena_axes(env, data.state_names()),
        "",
        (
            data.states().column(0).collect(),
            data.states().column(1).collect(),
        ),
        value,
        scale,
    );
    // The obstacle goes under the points.
    panel.layers.insert(0, obstacle_layer(env));
    panel
}

/// The lateral action (the first action column) over the states: the raw data, then each
/// strategy's output with the rows it changed or dropped marked.
fn demonstrations_figure(env: &Obstacle2D, raw: &Dataset, variants: &[Variant]) -> Figure {
    let lateral = |d: &Dataset| -> Vec<f64> { d.actions().column(0).collect() };
    let reach = variants
        .iter()
        .flat_map(|v| lateral(&v.data))
        .fold(0.0_f64, |m, a| m.max(a.abs()));
    let reach = if reach > 0.0 { reach } else { 1.0 };
    let name = raw.action_names().first().map_or("a_x", String::as_str);
    let scale = Scale {
        label: format!("lateral action {name}"),
        range: Some((-reach, reach)),
        // Left blue, right red: the thesis' colours for the two sides.
        palette: Palette::BlueRed,
    };
    let panels = variants
        .iter()
        .zip('a'..)
        .map(|(v, letter)| {
            let title = if v.judged.is_none() {
                format!("({letter}) raw demonstrations")
            } else {
                format!("({letter}) {}", v.name)
            };
            let mut panel = shaded_panel(env, title, &v.data, lateral(&v.data), scale.clone());
            if !v.marked.is_empty() {
                let verb = if v.name == "relabel" {
                    "changed"
                } else {
                    "dropped"
                };
                panel.layers.push(Layer::Points {
                    label: format!("{verb} rows ({})", v.marked.len()),
                    x: v.marked.iter().map(|&r| raw.states().get(r, 0)).collect(),
                    y: v.marked.iter().map(|&r| raw.states().get(r, 1)).collect(),
                    colour: if v.name == "relabel" {
                        Colour::Black
                    } else {
                        Colour::Grey
                    },
                });
            }
            panel
        })
        .collect();
    Figure {
        name: "demonstrations".into(),
        title:
            "Obstacle2D demonstrations coloured by lateral action, before and after each strategy"
                .into(),
        columns: 2,
        panels,
    }
}

/// The conflict value of every point (its maximum over partners), one panel per action.
fn conflict_figure(env: &Obstacle2D, demos: &Dataset, report: &ConflictReport) -> Figure {
    let panels = report
        .dimensions
        .iter()
        .map(|d| {
            let scale = Scale {
                label: format!("conflict value ({})", d.name),
                range: Some((0.0, 1.0)),
                ..Scale::default()
            };
            let title = format!("conflict in {} (matrix mean {:.4})", d.name, d.matrix_mean);
            shaded_panel(env, title, demos, d.point_max.clone(), scale)
        })
        .collect();
    Figure {
        name: "conflict".into(),
        title: "Conflict per demonstration point (Conflict Value Algorithm)".into(),
        columns: 2,
        panels,
    }
}

/// Each agent's evaluation rollouts, coloured by outcome.
fn rollouts_figure(env: &Obstacle2D, names: &[String], variants: &[Variant]) -> Figure {
    let panel = |title: String, e: &Evaluation| {
        let (x, y) = arena_axes(env, names);
        let mut layers = vec![obstacle_layer(env)];
        for (outcome, name, colour) in [
            (Outcome::Success, "success", Colour::Green),
            (Outcome::Collision, "collision", Colour::Red),
            (Outcome::Timeout, "timeout", Colour::Orange),
        ] {
            let paths: Vec<_> = e
                .trajectories
                .iter()
                .filter(|t| t.outcome() == outcome)
                .collect();
            for (k, t) in paths.iter().enumerate() {
                // One legend entry per outcome, on its first path.
                let label = if k == 0 {
                    format!("{name} ({})", paths.len())
                } else {
                    String::new()
                };
                layers.push(Layer::Curve {
                    label,
                    x: t.states().iter().map(|s| s[0]).collect(),
                    y: t.states().iter().map(|s| s[1]).collect(),
                    colour,
                });
            }
        }
        Panel {
            title: format!("{title}: {}/{} successes", e.successes, e.rollouts),
            x,
            y,
            layers,
        }
    };
    Figure {
        name: "rollouts".into(),
        title: format!("Behavioural cloning, {ROLLOUTS} evaluation rollouts per agent"),
        columns: 2,
        panels: variants
            .iter()
            .zip('a'..)
            .map(|(v, letter)| {
                let data = if v.judged.is_none() {
                    "raw data".to_string()
                } else {
                    format!("{} data", v.name)
                };
                panel(format!("({letter}) trained on {data}"), &v.evaluation)
            })
            .collect(),
    }
}
