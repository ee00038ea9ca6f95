//! The quick form of issue 13's acceptance on evaluation sets (docs/options.md: tuning sets
//! 1001-1020, evaluation sets 1-20): the default joint resolution, no declared ranges or
//! velocities, on Obstacle2D and Reach3D demonstrations, judged by the conflict metric.
//! The full sweep: `cargo run --release -p concord-envs --example resolution`.

use concord_data::progress::Silent;
use concord_envs::{
    DemonstratorConfig, Env, Obstacle2D, Obstacle2DConfig, Reach3D, Reach3DConfig, conflict_rule,
    generate_dataset,
};
use concord_options::{OptionClassConfig, correction_outcome, option_classes};

fn resolved<E: Env + Sync, X: concord_envs::Expert + Sync>(
    env: &E,
    demonstrator: &concord_envs::Demonstrator<X>,
    seed: u64,
) -> (bool, String) {
    let data = generate_dataset(env, demonstrator, 20, seed).unwrap();
    let cleaned = option_classes(&data, &OptionClassConfig::default(), &Silent).unwrap();
    let outcome = correction_outcome(
        &data,
        &cleaned.data,
        &conflict_rule(env.spec(), &data).unwrap(),
    )
    .unwrap();
    (
        outcome.success && outcome.conflict_set > 0,
        format!(
            "set {seed}: |O| {} remaining {} overcorrected {}",
            outcome.conflict_set, outcome.remaining, outcome.overcorrected
        ),
    )
}

#[test]
fn obstacle2d_evaluation_sets_are_resolved() {
    let env = Obstacle2D::new(Obstacle2DConfig::default()).unwrap();
    let demonstrator = env.demonstrator(DemonstratorConfig::default()).unwrap();
    let runs: Vec<(bool, String)> = (1..=4).map(|s| resolved(&env, &demonstrator, s)).collect();
    let ok = runs.iter().filter(|r| r.0).count();
    assert!(ok >= 3, "{ok}/4: {:#?}", runs);
}

#[test]
fn reach3d_evaluation_sets_are_resolved() {
    let env = Reach3D::new(Reach3DConfig::default()).unwrap();
    let demonstrator = env.demonstrator(DemonstratorConfig::default()).unwrap();
    let runs: Vec<(bool, String)> = (1..=4).map(|s| resolved(&env, &demonstrator, s)).collect();
    let ok = runs.iter().filter(|r| r.0).count();
    assert!(ok >= 3, "{ok}/4: {:#?}", runs);
}

/// At hundreds of demonstrations the winner's region reaches rows with no winner's
/// demonstration near them to copy (beside the obstacle's edge): those keep their option and
/// the rows that would meet them head on follow it, so the pass leaves no converging pair,
/// invents no action, and a second clean changes nothing.
#[test]
fn hundreds_of_demonstrations_settle_where_the_winner_cannot_reach() {
    let env = Obstacle2D::new(Obstacle2DConfig::default()).unwrap();
    let demonstrator = env.demonstrator(DemonstratorConfig::default()).unwrap();
    let data = generate_dataset(&env, &demonstrator, 300, 1).unwrap();
    let cleaned = option_classes(&data, &OptionClassConfig::default(), &Silent).unwrap();
    let report = &cleaned.report;
    let held = report
        .stretches
        .iter()
        .filter(|s| report.classes[s.class].winner == Some(s.from_option))
        .count();
    let outcome = correction_outcome(
        &data,
        &cleaned.data,
        &conflict_rule(env.spec(), &data).unwrap(),
    )
    .unwrap();
    assert!(
        held > 0,
        "no stretch held its option: the case is not exercised"
    );
    assert!(outcome.success, "{outcome:?}");
    let again = option_classes(&cleaned.data, &OptionClassConfig::default(), &Silent).unwrap();
    assert_eq!(again.data.actions(), cleaned.data.actions());
}
