//! The committed demonstration fixtures are what `examples/write_fixtures.rs` writes, and
//! they read back with the default column roles.

use std::path::PathBuf;

use concord_data::io::{self, ReadOptions};
use concord_data::{ActionDim, Dataset};
use concord_envs::{
    DemonstratorConfig, Obstacle2D, Obstacle2DConfig, TwoGoal1D, TwoGoal1DConfig, generate_dataset,
};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(name)
}

fn read(name: &str) -> Dataset {
    io::read(fixture(name), &ReadOptions::default()).unwrap()
}

/// Same values, trajectories and steps (the CSV reader infers the action space, so that is
/// compared separately).
fn assert_same_rows(read: &Dataset, generated: &Dataset) {
    assert_eq!(read.states(), generated.states());
    assert_eq!(read.actions(), generated.actions());
    assert_eq!(read.trajectory(), generated.trajectory());
    assert_eq!(read.step(), generated.step());
}

/// The CSV fixture `name`, checked to name its columns `states` and `actions` and to hold
/// the rows of `generated`.
fn read_csv_like(generated: &Dataset, name: &str, states: &[&str], actions: &[&str]) -> Dataset {
    let csv = read(name);
    assert_eq!(csv.state_names(), states);
    assert_eq!(csv.action_names(), actions);
    assert_same_rows(&csv, generated);
    csv
}

#[test]
fn obstacle2d_fixtures_match_the_generator() {
    let env = Obstacle2D::new(Obstacle2DConfig::default()).unwrap();
    let demonstrator = env.demonstrator(DemonstratorConfig::default()).unwrap();
    let generated = generate_dataset(&env, &demonstrator, 20, 1).unwrap();
    let csv = read_csv_like(
        &generated,
        "obstacle2d_demos.csv",
        &["x", "y"],
        &["a_x", "a_y"],
    );
    assert!(
        csv.action_space()
            .dims()
            .iter()
            .all(|d| matches!(d, ActionDim::Continuous { .. }))
    );
    assert_eq!(csv.trajectory_ids().len(), 20);
    assert!(csv.len() < 2000, "{} rows", csv.len());
    let json = read("obstacle2d_demos.json");
    assert_eq!(json, generated);
    let npz = read("obstacle2d_demos.npz");
    assert_same_rows(&npz, &generated);
}

#[test]
fn twogoal1d_fixture_matches_the_generator() {
    let env = TwoGoal1D::new(TwoGoal1DConfig::default()).unwrap();
    let demonstrator = env.demonstrator(DemonstratorConfig::default()).unwrap();
    let generated = generate_dataset(&env, &demonstrator, 20, 1).unwrap();
    read_csv_like(&generated, "twogoal1d_demos.csv", &["x"], &["a_x"]);
}
