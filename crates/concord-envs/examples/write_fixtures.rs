//! Writes the committed demonstration fixtures (documented in `fixtures/README.md`):
//!
//! ```text
//! cargo run -p concord-envs --example write_fixtures -- fixtures/
//! ```
//!
//! - `obstacle2d_demos.{csv,json,npz}`: Obstacle2D, 20 demonstrations, random side, seed 1;
//! - `twogoal1d_demos.csv`: TwoGoal1D, 20 demonstrations, random goal, seed 1.

use std::path::PathBuf;
use std::process::ExitCode;

use concord_data::io;
use concord_envs::{
    DemonstratorConfig, EnvError, Obstacle2D, Obstacle2DConfig, TwoGoal1D, TwoGoal1DConfig,
    generate_dataset,
};

/// Demonstrations per fixture.
const TRAJECTORIES: usize = 20;
/// Seed of every fixture.
const SEED: u64 = 1;

fn main() -> ExitCode {
    let mut args = std::env::args_os().skip(1);
    let (Some(dir), None) = (args.next(), args.next()) else {
        eprintln!("usage: write_fixtures DIR");
        return ExitCode::from(2);
    };
    match write(PathBuf::from(dir)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("write_fixtures: {err}");
            ExitCode::FAILURE
        }
    }
}

fn write(dir: PathBuf) -> Result<(), EnvError> {
    let obstacle = Obstacle2D::new(Obstacle2DConfig::default())?;
    let demos = generate_dataset(
        &obstacle,
        &obstacle.demonstrator(DemonstratorConfig::default())?,
        TRAJECTORIES,
        SEED,
    )?;
    for ext in ["csv", "json", "npz"] {
        io::write(dir.join(format!("obstacle2d_demos.{ext}")), &demos)?;
    }
    let twogoal = TwoGoal1D::new(TwoGoal1DConfig::default())?;
    let demos = generate_dataset(
        &twogoal,
        &twogoal.demonstrator(DemonstratorConfig::default())?,
        TRAJECTORIES,
        SEED,
    )?;
    io::write(dir.join("twogoal1d_demos.csv"), &demos)?;
    Ok(())
}
