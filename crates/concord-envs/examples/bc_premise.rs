//! Measures the thesis' premise on the benchmark suite: behavioural cloning on
//! demonstrations with a random side per trajectory (dirty) against the same number of
//! demonstrations that all pass on the left (clean), 25 rollouts each, and the
//! interventions of an HG-DAgger run without a correction step.
//!
//! ```text
//! cargo run -p concord-envs --example bc_premise [EPOCHS]
//! ```
//!
//! Prints one line per environment: per benchmark dataset, dirty and clean successes out
//! of 25 and mean rewards. The figures in the crate docs come from this command.

use std::process::ExitCode;

use concord_envs::{
    ActionKind, BENCHMARK_SEEDS, BENCHMARK_TRAJECTORIES, BcConfig, Demonstrator,
    DemonstratorConfig, Env, EnvError, Expert, HgDaggerConfig, NoCorrection, Obstacle2D,
    Obstacle2DConfig, Reach3D, Reach3DConfig, Side, TwoGoal1D, TwoGoal1DConfig,
    behavioural_cloning, evaluate, generate_dataset, hg_dagger,
};

/// Seed of every evaluation: all agents face the same 25 starts.
const EVALUATION_SEED: u64 = 100;

fn main() -> ExitCode {
    let epochs = match std::env::args().nth(1).map(|a| a.parse::<usize>()) {
        None => BcConfig::default().epochs,
        Some(Ok(epochs)) => epochs,
        Some(Err(err)) => {
            eprintln!("bc_premise: EPOCHS must be a whole number: {err}");
            return ExitCode::from(2);
        }
    };
    match run(epochs) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("bc_premise: {err}");
            ExitCode::FAILURE
        }
    }
}

fn run(epochs: usize) -> Result<(), EnvError> {
    let bc = BcConfig {
        epochs,
        ..BcConfig::default()
    };
    println!("BC, {epochs} epochs: dirty/clean successes of 25 (mean rewards) per dataset");
    let twogoal = TwoGoal1D::new(TwoGoal1DConfig::default())?;
    compare("TwoGoal1D", &twogoal, |c| twogoal.demonstrator(c), &bc)?;
    let obstacle = Obstacle2D::new(Obstacle2DConfig::default())?;
    compare("Obstacle2D", &obstacle, |c| obstacle.demonstrator(c), &bc)?;
    let discrete = Obstacle2D::new(Obstacle2DConfig {
        action_kind: ActionKind::Discrete,
        ..Obstacle2DConfig::default()
    })?;
    compare(
        "Obstacle2D discrete",
        &discrete,
        |c| discrete.demonstrator(c),
        &bc,
    )?;
    let reach = Reach3D::new(Reach3DConfig::default())?;
    compare("Reach3D", &reach, |c| reach.demonstrator(c), &bc)?;
    println!("HG-DAgger (default config, no correction): interventions per round; final novice");
    interventions(
        "Obstacle2D",
        &obstacle,
        &obstacle.demonstrator(DemonstratorConfig::default())?,
    )?;
    interventions(
        "Reach3D",
        &reach,
        &reach.demonstrator(DemonstratorConfig::default())?,
    )
}

fn compare<E, X>(
    name: &str,
    env: &E,
    demonstrator: impl Fn(DemonstratorConfig) -> Result<Demonstrator<X>, EnvError>,
    bc: &BcConfig,
) -> Result<(), EnvError>
where
    E: Env + Sync,
    X: Expert + Sync,
{
    let mixed = demonstrator(DemonstratorConfig::default())?;
    let left = demonstrator(DemonstratorConfig::fixed(Side::Left))?;
    let mut cells = Vec::new();
    for seed in BENCHMARK_SEEDS {
        let score = |d: &Demonstrator<X>| -> Result<_, EnvError> {
            let data = generate_dataset(env, d, BENCHMARK_TRAJECTORIES, seed)?;
            evaluate(
                &behavioural_cloning(&data, bc, seed)?,
                env,
                25,
                EVALUATION_SEED,
            )
        };
        let (dirty, clean) = (score(&mixed)?, score(&left)?);
        cells.push(format!(
            "{}/{} ({:.1}/{:.1})",
            dirty.successes, clean.successes, dirty.mean_reward, clean.mean_reward
        ));
    }
    println!("  {name:<20} {}", cells.join("  "));
    Ok(())
}

fn interventions<E, X>(name: &str, env: &E, teacher: &Demonstrator<X>) -> Result<(), EnvError>
where
    E: Env + Sync,
    X: Expert + Sync,
{
    for seed in BENCHMARK_SEEDS {
        let run = hg_dagger(
            env,
            teacher,
            &HgDaggerConfig::default(),
            &mut NoCorrection,
            seed,
        )?;
        let novice = evaluate(&run.novice, env, 25, EVALUATION_SEED)?;
        println!(
            "  {name:<20} seed {seed}: {:?}, {} rows; novice {}/25",
            run.interventions_per_round(),
            run.aggregate.len(),
            novice.successes
        );
    }
    Ok(())
}
