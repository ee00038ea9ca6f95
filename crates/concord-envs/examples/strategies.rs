//! Which resolution strategy trains the better policy, per environment: behavioural cloning
//! (default budget) on the raw demonstrations and on each strategy's output (`relabel`,
//! `drop-segments`, `drop-episodes`, all from one default Option Class pass), 25 rollouts
//! each from the same starts.
//!
//! ```text
//! cargo run -p concord-envs --example strategies [SETS]
//! ```
//!
//! Evaluation seeds only: the datasets are seeds `1000..1000 + SETS` (default 5 sets of 20
//! demonstrations) and each set's rollouts use its own seed, so nothing here was used to
//! choose a default. Three settings per environment:
//! - `continuous`: continuous demonstrations and a continuous clone;
//! - `rounded clone`: the same data, the clone's actions rounded to `{-1, 0, 1}` by the
//!   discrete world it is evaluated in (a clone that learned "stand still" stands still);
//! - `discrete`: the thesis' world, demonstrations and clone rounded.
//!
//! Prints, per setting and strategy, the successes summed over the sets (of `25 * SETS`; a
//! drop that would leave no row counts 0 and shows `-`),
//! the successes per set, and how many sets the judge (`correction_outcome` /
//! `dropping_outcome`) calls resolved.

use std::process::ExitCode;

use concord_data::Dataset;
use concord_data::progress::Silent;
use concord_envs::{
    ActionKind, BENCHMARK_TRAJECTORIES, BcConfig, Demonstrator, DemonstratorConfig, Env, EnvError,
    Expert, Obstacle2D, Obstacle2DConfig, Reach3D, Reach3DConfig, behavioural_cloning,
    conflict_rule, evaluate, generate_dataset,
};
use concord_options::{
    OptionClassConfig, OptionsError, Strategy, correction_outcome, dropping_outcome,
    option_classes, resolve,
};

/// The first evaluation seed (seeds below 1000 are for tuning).
const FIRST_SEED: u64 = 1000;
const ROLLOUTS: usize = 25;
const STRATEGIES: [&str; 4] = ["raw", "relabel", "drop-segments", "drop-episodes"];

type Failure = Box<dyn std::error::Error>;

fn main() -> ExitCode {
    let sets = match std::env::args().nth(1).map(|a| a.parse::<u64>()) {
        None => 5,
        Some(Ok(n)) if n > 0 => n,
        _ => {
            eprintln!("strategies: SETS must be a positive whole number");
            return ExitCode::from(2);
        }
    };
    match run(sets) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("strategies: {err}");
            ExitCode::FAILURE
        }
    }
}

fn run(sets: u64) -> Result<(), Failure> {
    let seeds: Vec<u64> = (FIRST_SEED..FIRST_SEED + sets).collect();
    println!(
        "BC on each strategy's output, {ROLLOUTS} rollouts per set, evaluation seeds {}..={}: successes of {}",
        seeds[0],
        seeds[seeds.len() - 1],
        ROLLOUTS * seeds.len()
    );
    let obstacle = |kind| {
        Obstacle2D::new(Obstacle2DConfig {
            action_kind: kind,
            ..Obstacle2DConfig::default()
        })
    };
    let (o_cont, o_disc) = (
        obstacle(ActionKind::Continuous)?,
        obstacle(ActionKind::Discrete)?,
    );
    settings(
        "Obstacle2D",
        &o_cont,
        &o_disc,
        |e, c| e.demonstrator(c),
        &seeds,
    )?;
    let reach = |kind| {
        Reach3D::new(Reach3DConfig {
            action_kind: kind,
            ..Reach3DConfig::default()
        })
    };
    let (r_cont, r_disc) = (reach(ActionKind::Continuous)?, reach(ActionKind::Discrete)?);
    settings(
        "Reach3D",
        &r_cont,
        &r_disc,
        |e, c| e.demonstrator(c),
        &seeds,
    )
}

/// The three settings of one environment (module docs).
fn settings<E, X>(
    name: &str,
    continuous: &E,
    discrete: &E,
    demonstrator: impl Fn(&E, DemonstratorConfig) -> Result<Demonstrator<X>, EnvError>,
    seeds: &[u64],
) -> Result<(), Failure>
where
    E: Env + Sync,
    X: Expert + Sync,
{
    for (setting, world, judge_in) in [
        ("continuous", continuous, continuous),
        ("rounded clone", continuous, discrete),
        ("discrete", discrete, discrete),
    ] {
        let teacher = demonstrator(world, DemonstratorConfig::default())?;
        let mut successes = vec![Vec::new(); STRATEGIES.len()];
        let mut resolved = vec![0usize; STRATEGIES.len()];
        for &seed in seeds {
            let data = generate_dataset(world, &teacher, BENCHMARK_TRAJECTORIES, seed)?;
            for (k, output) in strategy_outputs(world, &data, seed)?.iter().enumerate() {
                let Some((train, ok)) = output else {
                    successes[k].push(None);
                    continue;
                };
                let agent = behavioural_cloning(train, &BcConfig::default(), seed)?;
                successes[k].push(Some(evaluate(&agent, judge_in, ROLLOUTS, seed)?.successes));
                resolved[k] += usize::from(*ok);
            }
        }
        println!("{name} ({setting}):");
        for (k, strategy) in STRATEGIES.iter().enumerate() {
            let total: usize = successes[k].iter().flatten().sum();
            let per_set: Vec<String> = successes[k]
                .iter()
                .map(|s| s.map_or("-".into(), |n| n.to_string()))
                .collect();
            let judged = if k == 0 {
                String::new()
            } else {
                format!("; judge: {}/{} sets resolved", resolved[k], seeds.len())
            };
            println!(
                "  {strategy:<14} {total:>4}/{}  per set [{}]{judged}",
                ROLLOUTS * seeds.len(),
                per_set.join(", ")
            );
        }
    }
    Ok(())
}

/// The training sets in [`STRATEGIES`] order, each with the judge's verdict (`false` for the
/// raw data); `None` where a drop would leave no row (counted as 0 successes, shown `-`).
fn strategy_outputs<E: Env>(
    env: &E,
    data: &Dataset,
    seed: u64,
) -> Result<Vec<Option<(Dataset, bool)>>, Failure> {
    let config = OptionClassConfig {
        seed,
        ..OptionClassConfig::default()
    };
    let cleaned = option_classes(data, &config, &Silent)?;
    let rule = conflict_rule(env.spec(), data)?;
    let relabel = correction_outcome(data, &cleaned.data, &rule)?.success;
    let mut out = vec![
        Some((data.clone(), false)),
        Some((cleaned.data.clone(), relabel)),
    ];
    for strategy in [Strategy::DropSegments, Strategy::DropEpisodes] {
        match resolve(data, &cleaned, strategy) {
            Ok(r) => {
                let ok = dropping_outcome(data, &r.dropped_rows, &rule)?.success;
                out.push(Some((r.data, ok)));
            }
            Err(OptionsError::Unsupported(_)) => out.push(None),
            Err(e) => return Err(e.into()),
        }
    }
    Ok(out)
}
