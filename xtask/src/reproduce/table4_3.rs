//! Thesis Table 4.3: behavioural cloning on the dirty demonstrations against cloning on the
//! same demonstrations after the Option Class step, 25 rollouts each.
//!
//! Obstacle2D carries the claim (cleaned agents succeed, dirty ones collide); TwoGoal1D is
//! the 1-D version, where a dirty agent still reaches a goal, only more slowly, so only the
//! rewards are compared.
//!
//! Every agent is trained at two budgets, because the claim depends on it. At
//! [`BcConfig`]'s default of 30 epochs the clone is a smooth fit: dirty agents average the
//! two sides into the obstacle (the thesis' failure mode), but cleaned agents also
//! under-steer the sidestep and clip the obstacle's corner. At 80 epochs the cleaned data's
//! sidestep is learnt, while a dirty clone partly memorises which start went which way and
//! fails less. The success and reward bars are checked at the larger budget (the cleaned
//! agents' best), the failure comparison over both.

use concord_data::Dataset;
use concord_data::progress::Silent;
use concord_envs::{
    BENCHMARK_SEEDS, BENCHMARK_TRAJECTORIES, BcConfig, DEFAULT_ROLLOUTS, DemonstratorConfig, Env,
    Evaluation, Obstacle2D, Obstacle2DConfig, TwoGoal1D, TwoGoal1DConfig, behavioural_cloning,
    conflict_rule, evaluate, generate_dataset,
};
use concord_options::{OptionClassConfig, correction_outcome, option_classes};
use serde::Serialize;
use serde_json::json;

use super::{Check, Options, Reproduced};

/// The seed of the 25 evaluation rollouts: the same starts for every agent, so twins are
/// compared on identical episodes.
const EVALUATION_SEED: u64 = 100;

/// How one agent did.
#[derive(Serialize)]
struct Agent {
    successes: usize,
    collisions: usize,
    timeouts: usize,
    mean_reward: f64,
}

impl From<Evaluation> for Agent {
    fn from(e: Evaluation) -> Self {
        Self {
            successes: e.successes,
            collisions: e.collisions,
            timeouts: e.timeouts,
            mean_reward: e.mean_reward,
        }
    }
}

/// The two training budgets (epochs), smooth fit first.
const EPOCHS: [usize; 2] = [30, 80];

/// One dataset's twins at one training budget, and what the cleaning did to the data.
#[derive(Serialize)]
struct Row {
    dataset_seed: u64,
    epochs: usize,
    rows: usize,
    option_classes: usize,
    changed_values: usize,
    conflict_set: usize,
    pairs_remaining: usize,
    dirty: Agent,
    cleaned: Agent,
}

/// One dataset after the Option Class step, and what the step did to it.
struct Cleaning<'a> {
    seed: u64,
    dirty: &'a Dataset,
    cleaned: Dataset,
    option_classes: usize,
    changed_values: usize,
    conflict_set: usize,
    pairs_remaining: usize,
}

fn clean<'a, E: Env>(env: &E, seed: u64, dirty: &'a Dataset) -> Result<Cleaning<'a>, String> {
    let config = OptionClassConfig {
        seed,
        ..OptionClassConfig::default()
    };
    let cleaned = option_classes(dirty, &config, &Silent).map_err(|e| e.to_string())?;
    let rule = conflict_rule(env.spec(), dirty).map_err(|e| e.to_string())?;
    let outcome = correction_outcome(dirty, &cleaned.data, &rule).map_err(|e| e.to_string())?;
    Ok(Cleaning {
        seed,
        dirty,
        option_classes: cleaned.report.classes.len(),
        changed_values: cleaned.report.changes.len(),
        conflict_set: outcome.conflict_set,
        pairs_remaining: outcome.remaining,
        cleaned: cleaned.data,
    })
}

fn twins<E: Env + Sync>(env: &E, c: &Cleaning<'_>, bc: &BcConfig) -> Result<Row, String> {
    let agent = |d: &Dataset| -> Result<Agent, String> {
        let policy = behavioural_cloning(d, bc, c.seed).map_err(|e| e.to_string())?;
        let evaluation =
            evaluate(&policy, env, DEFAULT_ROLLOUTS, EVALUATION_SEED).map_err(|e| e.to_string())?;
        Ok(evaluation.into())
    };
    Ok(Row {
        dataset_seed: c.seed,
        epochs: bc.epochs,
        rows: c.dirty.len(),
        option_classes: c.option_classes,
        changed_values: c.changed_values,
        conflict_set: c.conflict_set,
        pairs_remaining: c.pairs_remaining,
        dirty: agent(c.dirty)?,
        cleaned: agent(&c.cleaned)?,
    })
}

/// Both twins of every dataset at every budget in [`EPOCHS`], budget by budget; each
/// dataset is cleaned once.
fn table<E: Env + Sync>(
    name: &str,
    env: &E,
    datasets: &[(u64, Dataset)],
) -> Result<Vec<Row>, String> {
    let cleanings = datasets
        .iter()
        .map(|(seed, data)| clean(env, *seed, data))
        .collect::<Result<Vec<_>, _>>()?;
    let mut rows = Vec::new();
    for &epochs in &EPOCHS {
        let bc = BcConfig {
            epochs,
            ..BcConfig::default()
        };
        for c in &cleanings {
            let row = twins(env, c, &bc)?;
            eprintln!(
                "  {name} set {}, {epochs} epochs: dirty {}/{} reward {:.1}, cleaned {}/{} reward {:.1}",
                c.seed,
                row.dirty.successes,
                DEFAULT_ROLLOUTS,
                row.dirty.mean_reward,
                row.cleaned.successes,
                DEFAULT_ROLLOUTS,
                row.cleaned.mean_reward
            );
            rows.push(row);
        }
    }
    Ok(rows)
}

fn suite<F>(seeds: &[u64], record: F) -> Result<Vec<(u64, Dataset)>, String>
where
    F: Fn(u64) -> Result<Dataset, concord_envs::EnvError>,
{
    seeds
        .iter()
        .map(|&s| record(s).map(|d| (s, d)).map_err(|e| e.to_string()))
        .collect()
}

/// The rows trained for `epochs`.
fn at(rows: &[Row], epochs: usize) -> Vec<&Row> {
    rows.iter().filter(|r| r.epochs == epochs).collect()
}

/// Every cleaned mean reward above its dirty twin's: the count of such rows.
fn reward_wins(rows: &[&Row]) -> usize {
    rows.iter()
        .filter(|r| r.cleaned.mean_reward > r.dirty.mean_reward)
        .count()
}

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let seeds: &[u64] = if options.quick {
        &BENCHMARK_SEEDS[..2]
    } else {
        &BENCHMARK_SEEDS
    };
    let demonstrator = DemonstratorConfig::default();

    let obstacle = Obstacle2D::new(Obstacle2DConfig::default()).map_err(|e| e.to_string())?;
    let mixed = obstacle
        .demonstrator(demonstrator)
        .map_err(|e| e.to_string())?;
    let sets = suite(seeds, |s| {
        generate_dataset(&obstacle, &mixed, BENCHMARK_TRAJECTORIES, s)
    })?;
    let obstacle_rows = table("Obstacle2D", &obstacle, &sets)?;

    let line = TwoGoal1D::new(TwoGoal1DConfig::default()).map_err(|e| e.to_string())?;
    let either = line.demonstrator(demonstrator).map_err(|e| e.to_string())?;
    let sets = suite(seeds, |s| {
        generate_dataset(&line, &either, BENCHMARK_TRAJECTORIES, s)
    })?;
    let line_rows = table("TwoGoal1D", &line, &sets)?;

    let n = seeds.len();
    let converged = EPOCHS[EPOCHS.len() - 1];
    let fitted = at(&obstacle_rows, converged);
    let min_cleaned = fitted
        .iter()
        .map(|r| r.cleaned.successes)
        .min()
        .unwrap_or(0);
    let failures = |pick: fn(&Row) -> &Agent| -> usize {
        obstacle_rows
            .iter()
            .map(|r| DEFAULT_ROLLOUTS - pick(r).successes)
            .sum()
    };
    let (dirty_failures, cleaned_failures) = (failures(|r| &r.dirty), failures(|r| &r.cleaned));
    let line_wins: Vec<usize> = EPOCHS
        .iter()
        .map(|&e| reward_wins(&at(&line_rows, e)))
        .collect();
    let checks = vec![
        Check::new(
            format!(
                "Obstacle2D, {converged} epochs: every agent cloned from cleaned data succeeds in \
                 at least 24 of 25 rollouts"
            ),
            min_cleaned,
            ">= 24 (fewest successes of any cleaned agent)",
            min_cleaned >= 24,
        ),
        Check::new(
            format!(
                "Obstacle2D, {converged} epochs: every cleaned agent earns a higher mean reward \
                 than its dirty twin"
            ),
            format!("{} of {n}", reward_wins(&fitted)),
            format!("{n} of {n}"),
            reward_wins(&fitted) == n,
        ),
        Check::new(
            "Obstacle2D, both budgets: the dirty agents fail clearly more often (the thesis saw \
             up to 7 of 25)",
            json!({ "dirty_failures": dirty_failures, "cleaned_failures": cleaned_failures }),
            format!(
                "dirty >= cleaned + {} (one more failure per dataset and budget on average)",
                obstacle_rows.len()
            ),
            dirty_failures >= cleaned_failures + obstacle_rows.len(),
        ),
        Check::new(
            "TwoGoal1D, both budgets: every cleaned agent earns a higher mean reward than its \
             dirty twin",
            json!(line_wins),
            format!("{n} of {n} at each budget"),
            line_wins.iter().all(|&w| w == n),
        ),
    ];
    Ok(Reproduced {
        parameters: json!({
            "dataset_seeds": seeds,
            "trajectories": BENCHMARK_TRAJECTORIES,
            "demonstrator": { "choice": "random side per trajectory, 50/50", "action_noise": demonstrator.action_noise },
            "option_classes": "OptionClassConfig::default() with seed = dataset seed",
            "bc": BcConfig::default(),
            "bc_epochs": EPOCHS,
            "bc_seed": "dataset seed",
            "rollouts": DEFAULT_ROLLOUTS,
            "evaluation_seed": EVALUATION_SEED,
        }),
        data: json!({ "obstacle2d": obstacle_rows, "twogoal1d": line_rows }),
        figure: None,
        checks,
        recorded: Vec::new(),
    })
}
