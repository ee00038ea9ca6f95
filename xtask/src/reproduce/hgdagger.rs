//! HG-DAgger with and without the Option Class step (thesis §4.3 and issue "envs"): the same
//! teacher, seeds and schedule three times, with [`OptionClassStep`] cleaning the aggregate
//! before every retraining (iterative mode, label reset) in the thesis configuration and in
//! the default one, and with [`NoCorrection`], on Obstacle2D and Reach3D; each final novice
//! evaluated in 25 rollouts. A run with a fixed-side teacher (no conflicts at all) is the
//! reference.
//!
//! The teacher picks a fresh random side at every intervention, so corrections in the same
//! states disagree; the initial demonstrations do too (random side per trajectory).
//!
//! The agents are discrete (actions in `{-1, 0, 1}`, the levels of the thesis' arm data,
//! Fig. 4.11): a clone rounds its outputs, so where it averages left and right it drives
//! straight on. Continuous clones of this schedule memorise which start went which way and
//! succeed with or without the step (docs/reproduce.md has the numbers).

use concord_envs::{
    ActionKind, Corrector, DEFAULT_ROLLOUTS, Demonstrator, DemonstratorConfig, Env, Expert,
    HgDaggerConfig, NoCorrection, Obstacle2D, Obstacle2DConfig, OptionClassStep, Reach3D,
    Reach3DConfig, Side, evaluate, hg_dagger,
};
use serde::Serialize;
use serde_json::json;

use super::oc_figures;
use super::{Check, Configuration, Options, Reproduced};

/// The evaluation seed: both twins face the same 25 starts.
const EVALUATION_SEED: u64 = 100;

/// Run seeds of the full reproduction.
const SEEDS: [u64; 5] = [1, 2, 3, 4, 5];

/// One HG-DAgger run's result.
#[derive(Serialize)]
struct Twin {
    interventions_per_round: Vec<usize>,
    aggregate_rows: usize,
    successes: usize,
    mean_reward: f64,
}

#[derive(Serialize)]
struct Row {
    environment: &'static str,
    seed: u64,
    /// With the thesis configuration's step.
    thesis: Twin,
    /// With the default step.
    default: Twin,
    without: Twin,
    /// The same schedule with a teacher that always passes on the left, uncorrected.
    conflict_free: Twin,
}

/// An environment's random-side teacher and its fixed-side reference.
struct Teachers<X> {
    random: Demonstrator<X>,
    fixed: Demonstrator<X>,
}

fn twin<E, X>(
    env: &E,
    teacher: &Demonstrator<X>,
    config: &HgDaggerConfig,
    corrector: &mut dyn Corrector,
    seed: u64,
) -> Result<Twin, String>
where
    E: Env + Sync,
    X: Expert + Sync,
{
    let run = hg_dagger(env, teacher, config, corrector, seed).map_err(|e| e.to_string())?;
    let novice =
        evaluate(&run.novice, env, DEFAULT_ROLLOUTS, EVALUATION_SEED).map_err(|e| e.to_string())?;
    Ok(Twin {
        interventions_per_round: run.interventions_per_round(),
        aggregate_rows: run.aggregate.len(),
        successes: novice.successes,
        mean_reward: novice.mean_reward,
    })
}

impl Row {
    /// The run with `configuration`'s step.
    fn with(&self, configuration: Configuration) -> &Twin {
        match configuration {
            Configuration::Thesis => &self.thesis,
            Configuration::Default => &self.default,
        }
    }
}

/// The two configurations' steps, in [`Configuration::BOTH`]'s order.
type Steps = [OptionClassStep; 2];

fn rows<E, X>(
    environment: &'static str,
    env: &E,
    teachers: &Teachers<X>,
    steps: &Steps,
    config: &HgDaggerConfig,
    seeds: &[u64],
) -> Result<Vec<Row>, String>
where
    E: Env + Sync,
    X: Expert + Sync,
{
    seeds
        .iter()
        .map(|&seed| {
            let [thesis, default] = steps
                .clone()
                .map(|mut step| twin(env, &teachers.random, config, &mut step, seed));
            let (thesis, default) = (thesis?, default?);
            let without = twin(env, &teachers.random, config, &mut NoCorrection, seed)?;
            let conflict_free = twin(env, &teachers.fixed, config, &mut NoCorrection, seed)?;
            eprintln!(
                "  {environment} seed {seed}: with OC thesis {}/{DEFAULT_ROLLOUTS}, default {}/{DEFAULT_ROLLOUTS} {:?}, without {}/{DEFAULT_ROLLOUTS} {:?}, fixed-side teacher {}/{DEFAULT_ROLLOUTS}",
                thesis.successes,
                default.successes,
                default.interventions_per_round,
                without.successes,
                without.interventions_per_round,
                conflict_free.successes,
            );
            Ok(Row {
                environment,
                seed,
                thesis,
                default,
                without,
                conflict_free,
            })
        })
        .collect()
}

fn teachers<X>(
    demonstrator: impl Fn(DemonstratorConfig) -> Result<Demonstrator<X>, concord_envs::EnvError>,
) -> Result<Teachers<X>, String> {
    Ok(Teachers {
        random: demonstrator(DemonstratorConfig::default()).map_err(|e| e.to_string())?,
        fixed: demonstrator(DemonstratorConfig::fixed(Side::Left)).map_err(|e| e.to_string())?,
    })
}

/// The schedule: [`HgDaggerConfig`]'s default but for 10 initial demonstrations instead of
/// 3, so that the aggregate holds both sides in the same states from the start (with 3
/// there is hardly a conflict for the step to resolve, and both twins coincide).
fn schedule(quick: bool) -> HgDaggerConfig {
    let default = HgDaggerConfig::default();
    HgDaggerConfig {
        initial_demonstrations: 10,
        rounds: if quick { 2 } else { default.rounds },
        ..default
    }
}

/// The two checks of one environment's runs with `configuration`'s step.
fn checks(of: &[Row], configuration: Configuration) -> [Check; 2] {
    let environment = of.first().map_or("", |r| r.environment);
    let successes = |pick: fn(&Row, Configuration) -> &Twin| -> Vec<usize> {
        of.iter()
            .map(|r| pick(r, configuration).successes)
            .collect()
    };
    let (with_step, without_step) = (successes(Row::with), successes(|r, _| &r.without));
    let fewest = with_step.iter().copied().min().unwrap_or(0);
    let (with, without) = (
        with_step.iter().sum::<usize>(),
        without_step.iter().sum::<usize>(),
    );
    [
        Check::new(
            format!(
                "{environment}: the final novice with the Option Class step succeeds in at least 24 of 25 rollouts"
            ),
            fewest,
            ">= 24 in every run (fewest successes)",
            fewest >= 24,
        )
        .uncorrected(without_step.iter().copied().min())
        .of(configuration),
        Check::new(
            format!("{environment}: the no-OC twin does measurably worse"),
            json!({ "with_successes": with, "without_successes": without }),
            format!("without <= with - {} (one rollout per run)", of.len()),
            without + of.len() <= with,
        )
        .of(configuration),
    ]
}

/// `configuration`'s part of every run, for `data.configurations`.
fn configuration_runs(rows: &[&Row], configuration: Configuration) -> serde_json::Value {
    json!({ "runs": rows.iter().map(|r| json!({
        "environment": r.environment,
        "seed": r.seed,
        "with_option_classes": r.with(configuration),
    })).collect::<Vec<_>>() })
}

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let base: &[u64] = if options.quick { &SEEDS[..1] } else { &SEEDS };
    // A run's seed draws its demonstrations (and trains its novice): the data's seed.
    let seeds: Vec<u64> = base.iter().map(|&s| options.data_seed(s)).collect();
    let seeds = seeds.as_slice();
    let config = schedule(options.quick);
    let discrete = ActionKind::Discrete;
    let step = OptionClassStep::for_actions(discrete);
    // The thesis' step as the figures run it: its configuration with the split network on
    // the figures' schedule (one label per class, as for discrete agents).
    let thesis = OptionClassStep {
        config: oc_figures::split_configured(Configuration::Thesis, options.quick),
    };
    let steps: Steps = [thesis, step.clone()];
    let obstacle = Obstacle2D::new(Obstacle2DConfig {
        action_kind: discrete,
        ..Obstacle2DConfig::default()
    })
    .map_err(|e| e.to_string())?;
    let reach = Reach3D::new(Reach3DConfig {
        action_kind: discrete,
        ..Reach3DConfig::default()
    })
    .map_err(|e| e.to_string())?;
    let by_environment = [
        rows(
            "Obstacle2D",
            &obstacle,
            &teachers(|c| obstacle.demonstrator(c))?,
            &steps,
            &config,
            seeds,
        )?,
        rows(
            "Reach3D",
            &reach,
            &teachers(|c| reach.demonstrator(c))?,
            &steps,
            &config,
            seeds,
        )?,
    ];
    let checks = Configuration::BOTH
        .into_iter()
        .flat_map(|c| by_environment.iter().flat_map(move |of| checks(of, c)))
        .collect();
    let runs: Vec<&Row> = by_environment.iter().flatten().collect();
    Ok(Reproduced {
        parameters: json!({
            "seeds": seeds,
            "hg_dagger": config,
            "actions": "discrete {-1, 0, 1} (both environments' discrete variant and its demonstrator)",
            "teacher": "random side per demonstration and per intervention, 50/50",
            "reference_teacher": "always left (conflict_free)",
            "option_classes": {
                "thesis": "OptionClassConfig::thesis(1), split network on the figures' schedule, before every retraining",
                "default": format!(
                    "OptionClassStep::for_actions({discrete:?}) before every retraining: the default configuration with Replacement::{:?}",
                    step.config.replacement
                ),
            },
            "rollouts": DEFAULT_ROLLOUTS,
            "evaluation_seed": EVALUATION_SEED,
        }),
        data: json!({
            "runs": runs,
            "configurations": {
                "thesis": configuration_runs(&runs, Configuration::Thesis),
                "default": configuration_runs(&runs, Configuration::Default),
            },
        }),
        figure: None,
        checks,
        recorded: Vec::new(),
    })
}
