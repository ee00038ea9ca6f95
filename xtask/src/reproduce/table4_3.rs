//! Thesis Table 4.3: behavioural cloning on the dirty demonstrations against cloning on the
//! same demonstrations after the Option Class step, 25 rollouts each.
//!
//! Obstacle2D carries the claim (cleaned agents succeed, dirty ones collide); TwoGoal1D is
//! the 1-D version, where a dirty agent still reaches a goal, only more slowly, so only the
//! rewards are compared.
//!
//! Every claim is judged at one training budget, [`EPOCHS`], chosen on tuning datasets that
//! are never judged. The claim depends on the budget: a short fit averages the two sides
//! into the obstacle (the thesis' failure mode) but under-steers clean sidesteps too, a long
//! one learns the clean sidestep while a dirty clone partly memorises which start went which
//! way. Each dataset is cleaned with both configurations; the dirty agent is cloned once.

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

use super::{Check, Configuration, Options, Reproduced};

/// The seed of the 25 evaluation rollouts: the same starts for every agent, so twins are
/// compared on identical episodes.
const EVALUATION_SEED: u64 = 100;

/// How one agent did.
#[derive(Clone, Serialize)]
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

/// The one training budget of every claim (epochs), chosen on the tuning datasets (seeds
/// 6-10, never judged here) before the evaluation sets were run: of 30, 45, 60 and 80, the
/// budget whose dirty agents fail most often beyond their cleaned twins (default
/// configuration; `cargo run -p concord-envs --example budget_sweep -- bc-tuning 30 45 60
/// 80`: dirty minus cleaned failures 15 - 3, 6 - 1, 4 - 0, 0 - 0; docs/reproduce.md).
const EPOCHS: usize = 30;

/// One dataset's twins, and what the cleaning did to the data.
#[derive(Serialize)]
struct Row {
    dataset_seed: u64,
    rows: usize,
    option_classes: usize,
    changed_values: usize,
    conflict_set: usize,
    pairs_remaining: usize,
    dirty: Agent,
    cleaned: Agent,
}

/// The agent cloned from `data` with seed `seed`, over the 25 evaluation rollouts.
fn agent<E: Env + Sync>(env: &E, data: &Dataset, seed: u64) -> Result<Agent, String> {
    let bc = BcConfig {
        epochs: EPOCHS,
        ..BcConfig::default()
    };
    let policy = behavioural_cloning(data, &bc, seed).map_err(|e| e.to_string())?;
    let evaluation =
        evaluate(&policy, env, DEFAULT_ROLLOUTS, EVALUATION_SEED).map_err(|e| e.to_string())?;
    Ok(evaluation.into())
}

/// `configuration`'s cleaning of one dataset, and the twin cloned from it beside `dirty`.
fn twin<E: Env + Sync>(
    env: &E,
    (seed, data): &(u64, Dataset),
    dirty: &Agent,
    configuration: Configuration,
) -> Result<Row, String> {
    let config = match configuration {
        Configuration::Thesis => OptionClassConfig::thesis(*seed),
        Configuration::Default => OptionClassConfig {
            seed: *seed,
            ..OptionClassConfig::default()
        },
    };
    let cleaned = option_classes(data, &config, &Silent).map_err(|e| e.to_string())?;
    let rule = conflict_rule(env.spec(), data).map_err(|e| e.to_string())?;
    let outcome = correction_outcome(data, &cleaned.data, &rule).map_err(|e| e.to_string())?;
    Ok(Row {
        dataset_seed: *seed,
        rows: data.len(),
        option_classes: cleaned.report.classes.len(),
        changed_values: cleaned.report.changes.len(),
        conflict_set: outcome.conflict_set,
        pairs_remaining: outcome.remaining,
        dirty: dirty.clone(),
        cleaned: agent(env, &cleaned.data, *seed)?,
    })
}

/// Both configurations' twins of every dataset (the dirty agents are cloned once).
fn table<E: Env + Sync>(
    name: &str,
    env: &E,
    datasets: &[(u64, Dataset)],
) -> Result<[Vec<Row>; 2], String> {
    let dirty = datasets
        .iter()
        .map(|(seed, data)| agent(env, data, *seed))
        .collect::<Result<Vec<_>, _>>()?;
    let mut tables = [Vec::new(), Vec::new()];
    for (rows, configuration) in tables.iter_mut().zip(Configuration::BOTH) {
        for (set, dirty) in datasets.iter().zip(&dirty) {
            let row = twin(env, set, dirty, configuration)?;
            eprintln!(
                "  {name} {} set {}: dirty {}/{} reward {:.1}, cleaned {}/{} reward {:.1}",
                configuration.name(),
                row.dataset_seed,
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
    Ok(tables)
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

/// The claim that every cleaned agent earns a higher mean reward than its dirty twin, with
/// the rewards it compares.
fn reward_check(claim: String, rows: &[Row]) -> Check {
    let n = rows.len();
    let wins = rows
        .iter()
        .filter(|r| r.cleaned.mean_reward > r.dirty.mean_reward)
        .count();
    let rewards = |pick: fn(&Row) -> f64| rows.iter().map(pick).collect::<Vec<_>>();
    Check::new(
        claim,
        json!({
            "higher": format!("{wins} of {n}"),
            "cleaned": rewards(|r| r.cleaned.mean_reward),
            "dirty": rewards(|r| r.dirty.mean_reward),
        }),
        format!("{n} of {n}"),
        wins == n,
    )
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
        generate_dataset(
            &obstacle,
            &mixed,
            BENCHMARK_TRAJECTORIES,
            options.data_seed(s),
        )
    })?;
    let obstacle_rows = table("Obstacle2D", &obstacle, &sets)?;

    let line = TwoGoal1D::new(TwoGoal1DConfig::default()).map_err(|e| e.to_string())?;
    let either = line.demonstrator(demonstrator).map_err(|e| e.to_string())?;
    let sets = suite(seeds, |s| {
        generate_dataset(&line, &either, BENCHMARK_TRAJECTORIES, options.data_seed(s))
    })?;
    let line_rows = table("TwoGoal1D", &line, &sets)?;

    let n = seeds.len();
    // The dirty agents are the same in both configurations' rows.
    let dirty_failures: Vec<usize> = obstacle_rows[1]
        .iter()
        .map(|r| DEFAULT_ROLLOUTS - r.dirty.successes)
        .collect();
    let failing = dirty_failures.iter().filter(|&&f| f > 0).count();
    let mut checks = vec![
        Check::new(
            format!(
                "Obstacle2D, {EPOCHS} epochs: every agent cloned from the dirty data fails at least once: failures of 25 per dirty agent"
            ),
            json!(dirty_failures),
            format!(">= 1 in {n} of {n}"),
            failing == n,
        )
        .thesis("every dirty agent fails at least once, up to 7 of 25"),
    ];
    let mut configurations = serde_json::Map::new();
    for ((obstacle, line), configuration) in obstacle_rows
        .into_iter()
        .zip(line_rows)
        .zip(Configuration::BOTH)
    {
        let min_cleaned = obstacle
            .iter()
            .map(|r| r.cleaned.successes)
            .min()
            .unwrap_or(0);
        checks.extend([
            Check::new(
                format!(
                    "Obstacle2D, {EPOCHS} epochs: every agent cloned from cleaned data succeeds in at least 24 of 25 rollouts"
                ),
                min_cleaned,
                ">= 24 (fewest successes of any cleaned agent)",
                min_cleaned >= 24,
            )
            .uncorrected(DEFAULT_ROLLOUTS - dirty_failures.iter().max().unwrap_or(&0))
            .of(configuration)
            .thesis("25 of 25 for every cleaned agent"),
            reward_check(
                format!(
                    "Obstacle2D, {EPOCHS} epochs: every cleaned agent earns a higher mean reward than its dirty twin"
                ),
                &obstacle,
            )
            .of(configuration)
            .thesis("consistently larger"),
            reward_check(
                format!(
                    "TwoGoal1D, {EPOCHS} epochs: every cleaned agent earns a higher mean reward than its dirty twin"
                ),
                &line,
            )
            .of(configuration),
        ]);
        configurations.insert(
            configuration.name().into(),
            json!({ "obstacle2d": obstacle, "twogoal1d": line }),
        );
    }
    Ok(Reproduced {
        parameters: json!({
            "dataset_seeds": seeds,
            "tuning_seeds": "6-10 (the budget was chosen on them; never judged here)",
            "trajectories": BENCHMARK_TRAJECTORIES,
            "demonstrator": { "choice": "random side per trajectory, 50/50", "action_noise": demonstrator.action_noise },
            "option_classes": {
                "thesis": "OptionClassConfig::thesis(dataset seed)",
                "default": "OptionClassConfig::default() with seed = dataset seed",
            },
            "bc": BcConfig { epochs: EPOCHS, ..BcConfig::default() },
            "bc_seed": "dataset seed",
            "rollouts": DEFAULT_ROLLOUTS,
            "evaluation_seed": EVALUATION_SEED,
        }),
        data: json!({ "configurations": configurations }),
        figure: None,
        checks,
        recorded: Vec::new(),
    })
}
