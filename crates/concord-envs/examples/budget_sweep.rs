//! How the training budget decides whether cleaning pays: the measurements behind the
//! budgets of `cargo xtask reproduce` (docs/reproduce.md).
//!
//! ```text
//! cargo run --release -p concord-envs --example budget_sweep -- bc|bc-tuning EPOCHS...
//! cargo run --release -p concord-envs --example budget_sweep -- hgdagger EPOCHS DEMOS KIND [SEEDS]
//! ```
//!
//! `bc`: for every budget, behavioural cloning on each Obstacle2D benchmark dataset (`bc`:
//! the benchmark seeds 1-5 Table 4.3 is judged on; `bc-tuning`: seeds 6-10, on which its
//! budget is chosen), dirty
//! and after the Option Class step, 25 rollouts each; one line per budget with
//! `dirty->cleaned (dirty reward/cleaned reward)` per dataset. `hgdagger`: HG-DAgger with
//! `DEMOS` initial demonstrations and `EPOCHS`-epoch clones, without and with the Option
//! Class step ([`OptionClassStep::for_actions`]), seeds 1..=`SEEDS` (default 5), on
//! Obstacle2D and Reach3D with `KIND` (`continuous` or `discrete`) actions: interventions per
//! round and the final novice's successes.

use std::process::ExitCode;

use concord_data::progress::Silent;
use concord_envs::{
    ActionKind, BENCHMARK_SEEDS, BENCHMARK_TRAJECTORIES, BcConfig, Corrector, DEFAULT_ROLLOUTS,
    Demonstrator, DemonstratorConfig, Env, EnvError, Evaluation, Expert, HgDaggerConfig,
    NoCorrection, Obstacle2D, Obstacle2DConfig, OptionClassStep, Reach3D, Reach3DConfig,
    behavioural_cloning, evaluate, generate_dataset, hg_dagger,
};
use concord_options::{OptionClassConfig, option_classes};

/// Every agent faces the same 25 starts, as in the reproduction.
const EVALUATION_SEED: u64 = 100;

const USAGE: &str = "usage: budget_sweep bc|bc-tuning EPOCHS... | budget_sweep hgdagger EPOCHS DEMOS continuous|discrete [SEEDS]";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(result) = run(&args) else {
        eprintln!("{USAGE}");
        return ExitCode::from(2);
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("budget_sweep: {err}");
            ExitCode::FAILURE
        }
    }
}

/// The sweep `args` ask for, or `None` when they do not parse.
fn run(args: &[String]) -> Option<Result<(), Box<dyn std::error::Error>>> {
    let number = |i: usize| args.get(i).and_then(|a| a.parse::<usize>().ok());
    match args.first().map(String::as_str)? {
        "bc" | "bc-tuning" => {
            let epochs: Vec<usize> = (1..args.len()).map(number).collect::<Option<_>>()?;
            let seeds = if args[0] == "bc" {
                BENCHMARK_SEEDS
            } else {
                TUNING_SEEDS
            };
            (!epochs.is_empty()).then(|| bc_sweep(&epochs, &seeds))
        }
        "hgdagger" if args.len() <= 5 => {
            let kind = match args.get(3)?.as_str() {
                "continuous" => ActionKind::Continuous,
                "discrete" => ActionKind::Discrete,
                _ => return None,
            };
            let seeds = if args.len() == 5 {
                number(4).filter(|&n| n > 0)?
            } else {
                5
            };
            Some(hgdagger_sweep(number(1)?, number(2)?, kind, seeds))
        }
        _ => None,
    }
}

/// The datasets budgets are chosen on (Table 4.3's are judged on [`BENCHMARK_SEEDS`]).
const TUNING_SEEDS: [u64; 5] = [6, 7, 8, 9, 10];

fn bc_sweep(budgets: &[usize], seeds: &[u64]) -> Result<(), Box<dyn std::error::Error>> {
    let env = Obstacle2D::new(Obstacle2DConfig::default())?;
    let demonstrator = env.demonstrator(DemonstratorConfig::default())?;
    let mut sets = Vec::new();
    for &seed in seeds {
        let dirty = generate_dataset(&env, &demonstrator, BENCHMARK_TRAJECTORIES, seed)?;
        let config = OptionClassConfig {
            seed,
            ..OptionClassConfig::default()
        };
        let cleaned = option_classes(&dirty, &config, &Silent)?.data;
        sets.push((seed, dirty, cleaned));
    }
    for &epochs in budgets {
        let bc = BcConfig {
            epochs,
            ..BcConfig::default()
        };
        let mut line = format!("{epochs} epochs:");
        for (seed, dirty, cleaned) in &sets {
            let d = evaluation(&env, &behavioural_cloning(dirty, &bc, *seed)?)?;
            let c = evaluation(&env, &behavioural_cloning(cleaned, &bc, *seed)?)?;
            line += &format!(
                "  {}->{} ({:.0}/{:.0})",
                d.successes, c.successes, d.mean_reward, c.mean_reward
            );
        }
        println!("{line}");
    }
    Ok(())
}

fn evaluation<E: Env + Sync>(
    env: &E,
    policy: &concord_envs::BcPolicy,
) -> Result<Evaluation, EnvError> {
    evaluate(policy, env, DEFAULT_ROLLOUTS, EVALUATION_SEED)
}

fn hgdagger_sweep(
    epochs: usize,
    demonstrations: usize,
    kind: ActionKind,
    seeds: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    let config = HgDaggerConfig {
        initial_demonstrations: demonstrations,
        bc: BcConfig {
            epochs,
            ..BcConfig::default()
        },
        ..HgDaggerConfig::default()
    };
    let seeds: Vec<u64> = (1..=seeds as u64).collect();
    let obstacle = Obstacle2D::new(Obstacle2DConfig {
        action_kind: kind,
        ..Obstacle2DConfig::default()
    })?;
    let teacher = obstacle.demonstrator(DemonstratorConfig::default())?;
    twins("Obstacle2D", &obstacle, &teacher, &config, &seeds)?;
    let reach = Reach3D::new(Reach3DConfig {
        action_kind: kind,
        ..Reach3DConfig::default()
    })?;
    let teacher = reach.demonstrator(DemonstratorConfig::default())?;
    twins("Reach3D", &reach, &teacher, &config, &seeds)?;
    Ok(())
}

fn twins<E, X>(
    name: &str,
    env: &E,
    teacher: &Demonstrator<X>,
    config: &HgDaggerConfig,
    seeds: &[u64],
) -> Result<(), EnvError>
where
    E: Env + Sync,
    X: Expert + Sync,
{
    let step = OptionClassStep::for_actions(env.spec().action_kind());
    for &seed in seeds {
        let without = novice(env, teacher, config, &mut NoCorrection, seed)?;
        let with = novice(env, teacher, config, &mut step.clone(), seed)?;
        println!("{name} seed {seed}: without OC {without}, with OC {with}");
    }
    Ok(())
}

/// One run's interventions per round and its final novice's successes.
fn novice<E, X>(
    env: &E,
    teacher: &Demonstrator<X>,
    config: &HgDaggerConfig,
    corrector: &mut dyn Corrector,
    seed: u64,
) -> Result<String, EnvError>
where
    E: Env + Sync,
    X: Expert + Sync,
{
    let run = hg_dagger(env, teacher, config, corrector, seed)?;
    let successes = evaluation(env, &run.novice)?.successes;
    Ok(format!(
        "{:?} {successes}/{DEFAULT_ROLLOUTS}",
        run.interventions_per_round()
    ))
}
