//! `concord demo`: the whole pipeline on built-in data, end to end.
//!
//! Obstacle2D, 20 demonstrations that pass the obstacle on a side drawn per trajectory
//! (seed 1): the conflict report, the Option Class correction, behavioural cloning on the
//! dirty and on the cleaned data, and 25 evaluation rollouts of each agent. Writes into
//! `--out` (default `concord-demo/`): `demos.csv`, `cleaned.csv`, `cleaned.changes.csv`,
//! `cleaned.report.json`, `conflict.json` and `summary.json` (the before/after table), and
//! three SVG plots: `demonstrations.svg` (state space coloured by the lateral action, dirty
//! and cleaned), `conflict.svg` (conflict value per point and action dimension) and
//! `rollouts.svg` (the two agents' evaluation rollouts around the obstacle).

use std::path::PathBuf;

use clap::Args;
use concord_conflict::{ConflictConfig, ConflictReport, conflict_report};
use concord_data::Dataset;
use concord_data::io::write_with;
use concord_envs::{
    BcConfig, DemonstratorConfig, Env, Evaluation, Obstacle2D, Obstacle2DConfig, Outcome,
    behavioural_cloning, conflict_rule, evaluate, generate_dataset,
};
use concord_options::{OptionClassConfig, correction_outcome, option_classes};
use concord_plot::{Axis, Colour, Figure, Layer, Panel, Scale};
use serde_json::json;

use crate::output::{write_json, write_svg};
use crate::{CliError, progress};

/// Seed of the demonstrations, the detector and the agents.
const SEED: u64 = 1;
/// Seed of the evaluation rollouts (the same start states for both agents).
const EVALUATION_SEED: u64 = 1000;
const ROLLOUTS: usize = 25;

/// Arguments of `concord demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Directory for the datasets and reports (created if missing).
    #[arg(long, default_value = "concord-demo")]
    out: PathBuf,
}

fn failed(e: impl std::fmt::Display) -> CliError {
    CliError::Output(e.to_string())
}

/// Runs the command.
pub fn run(args: &DemoArgs, when: progress::When) -> Result<(), CliError> {
    std::fs::create_dir_all(&args.out)
        .map_err(|e| failed(format!("{}: {e}", args.out.display())))?;
    let bar = progress::reporter(when);
    let env = Obstacle2D::new(Obstacle2DConfig::default()).map_err(failed)?;
    let demonstrator = env
        .demonstrator(DemonstratorConfig::default())
        .map_err(failed)?;
    let demos = generate_dataset(&env, &demonstrator, 20, SEED).map_err(failed)?;
    println!(
        "Obstacle2D: {} demonstrations, {} rows; each passes the obstacle on a side drawn at random.",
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
        if let Some(p) = d.top_pairs.first() {
            println!(
                "       most conflicting: row {} (trajectory {}) vs row {} (trajectory {}), {:.3}",
                p.original_i, p.trajectory_i, p.original_j, p.trajectory_j, p.conflict
            );
        }
    }

    let config = OptionClassConfig {
        seed: SEED,
        ..OptionClassConfig::default()
    };
    let cleaned = option_classes(&demos, &config, bar.as_ref()).map_err(failed)?;
    let rule = conflict_rule(env.spec(), &demos).map_err(failed)?;
    let outcome = correction_outcome(&demos, &cleaned.data, &rule).map_err(failed)?;
    println!(
        "\nOption Classes: {} class(es), {} values changed; opposing pairs {} -> {} ({} changes outside the conflict set of {} rows).",
        cleaned.report.classes.len(),
        cleaned.report.changes.len(),
        outcome
            .dimensions
            .iter()
            .map(|d| d.pairs_before)
            .sum::<usize>(),
        outcome.remaining,
        outcome.overcorrected,
        outcome.conflict_set
    );

    let bc = BcConfig::default();
    let dirty_agent = behavioural_cloning(&demos, &bc, SEED).map_err(failed)?;
    let clean_agent = behavioural_cloning(&cleaned.data, &bc, SEED).map_err(failed)?;
    let dirty = evaluate(&dirty_agent, &env, ROLLOUTS, EVALUATION_SEED).map_err(failed)?;
    let clean = evaluate(&clean_agent, &env, ROLLOUTS, EVALUATION_SEED).map_err(failed)?;
    println!("\nBehavioural cloning, {ROLLOUTS} rollouts each:");
    println!(
        "  {:<14} {:>9} {:>10} {:>8} {:>11}",
        "trained on", "successes", "collisions", "timeouts", "mean reward"
    );
    for (name, e) in [("dirty data", &dirty), ("cleaned data", &clean)] {
        println!(
            "  {:<14} {:>6}/{:<2} {:>10} {:>8} {:>11.1}",
            name, e.successes, e.rollouts, e.collisions, e.timeouts, e.mean_reward
        );
    }

    let out = |name: &str| args.out.join(name);
    concord_data::io::write(out("demos.csv"), &demos)?;
    concord_data::io::write(out("cleaned.csv"), &cleaned.data)?;
    write_with(&out("cleaned.changes.csv"), |w| {
        cleaned.report.write_changes_csv(w)
    })?;
    write_json(&out("cleaned.report.json"), &cleaned.report)?;
    write_json(&out("conflict.json"), &conflicts)?;
    let summary = json!({
        "environment": "Obstacle2D",
        "seed": SEED,
        "evaluation_seed": EVALUATION_SEED,
        "rows": demos.len(),
        "option_classes": cleaned.report.classes.len(),
        "changes": cleaned.report.changes.len(),
        "conflict_metric": outcome,
        "dirty": evaluation_json(&dirty),
        "cleaned": evaluation_json(&clean),
    });
    write_json(&out("summary.json"), &summary)?;
    let figures = [
        demonstrations_figure(&env, &demos, &cleaned.data),
        conflict_figure(&env, &demos, &conflicts),
        rollouts_figure(&env, demos.state_names(), &dirty, &clean),
    ];
    let mut svgs = Vec::new();
    for figure in &figures {
        let svg = format!("{}.svg", figure.name);
        write_svg(&out(&svg), figure)?;
        svgs.push(svg);
    }
    println!(
        "\nwrote demos.csv, cleaned.csv, cleaned.changes.csv, cleaned.report.json, conflict.json, summary.json, {} in {}",
        svgs.join(", "),
        args.out.display()
    );
    Ok(())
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

/// The lateral action (the first action column) over the states, before and after cleaning:
/// the dirty data pass the obstacle both ways, the cleaned data one way.
fn demonstrations_figure(env: &Obstacle2D, dirty: &Dataset, cleaned: &Dataset) -> Figure {
    let lateral = |d: &Dataset| -> Vec<f64> { d.actions().column(0).collect() };
    let reach = lateral(dirty)
        .into_iter()
        .chain(lateral(cleaned))
        .fold(0.0_f64, |m, a| m.max(a.abs()));
    let reach = if reach > 0.0 { reach } else { 1.0 };
    let name = dirty.action_names().first().map_or("a_x", String::as_str);
    let scale = Scale {
        label: format!("lateral action {name}"),
        range: Some((-reach, reach)),
    };
    Figure {
        name: "demonstrations".into(),
        title: "Obstacle2D demonstrations coloured by lateral action".into(),
        columns: 2,
        panels: vec![
            shaded_panel(
                env,
                "(a) dirty demonstrations".into(),
                dirty,
                lateral(dirty),
                scale.clone(),
            ),
            shaded_panel(
                env,
                "(b) after Option Classes".into(),
                cleaned,
                lateral(cleaned),
                scale,
            ),
        ],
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
fn rollouts_figure(
    env: &Obstacle2D,
    names: &[String],
    dirty: &Evaluation,
    clean: &Evaluation,
) -> Figure {
    let panel = |title: &str, e: &Evaluation| {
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
        title: format!(
            "Behavioural cloning, {} evaluation rollouts per agent",
            dirty.rollouts
        ),
        columns: 2,
        panels: vec![
            panel("(a) trained on dirty data", dirty),
            panel("(b) trained on cleaned data", clean),
        ],
    }
}
