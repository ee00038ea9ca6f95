//! `concord demo`: the whole pipeline on built-in data, end to end.
//!
//! Obstacle2D, 20 demonstrations that pass the obstacle on a side drawn per trajectory
//! (seed 1): the conflict report, the Option Class correction, behavioural cloning on the
//! dirty and on the cleaned data, and 25 evaluation rollouts of each agent. Writes into
//! `--out` (default `concord-demo/`): `demos.csv`, `cleaned.csv`, `cleaned.changes.csv`,
//! `cleaned.report.json`, `conflict.json` and `summary.json` (the before/after table).

use std::path::PathBuf;

use clap::Args;
use concord_conflict::{ConflictConfig, conflict_report};
use concord_data::io::write_with;
use concord_envs::{
    BcConfig, DemonstratorConfig, Evaluation, Obstacle2D, Obstacle2DConfig, behavioural_cloning,
    conflict_rule, evaluate, generate_dataset,
};
use concord_options::{OptionClassConfig, correction_outcome, option_classes};
use serde_json::json;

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
pub fn run(args: &DemoArgs, quiet: bool) -> Result<(), CliError> {
    std::fs::create_dir_all(&args.out)
        .map_err(|e| failed(format!("{}: {e}", args.out.display())))?;
    let bar = progress::for_terminal(quiet);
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
        let max = d.point_max.iter().copied().fold(0.0, f64::max);
        println!(
            "  {:<4} matrix mean {:.4}, max {:.3}",
            d.name, d.matrix_mean, max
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
    let rule = conflict_rule(env_spec(&env), &demos).map_err(failed)?;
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
    println!(
        "\nwrote demos.csv, cleaned.csv, cleaned.changes.csv, cleaned.report.json, conflict.json, summary.json in {}",
        args.out.display()
    );
    Ok(())
}

fn env_spec(env: &Obstacle2D) -> &concord_envs::EnvSpec {
    concord_envs::Env::spec(env)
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

fn write_json(path: &std::path::Path, value: &impl serde::Serialize) -> Result<(), CliError> {
    let text = serde_json::to_string_pretty(value).map_err(failed)?;
    write_with(path, |w| {
        use std::io::Write;
        w.write_all(text.as_bytes())?;
        w.write_all(b"\n")
    })?;
    Ok(())
}
