//! The conflict the environments exist to produce, measured with `concord-options`' metric:
//! demonstrators that pass the obstacle on a random side disagree about the lateral action
//! below it, hardly about the forward one, and not at all when the side is fixed.

use concord_data::Dataset;
use concord_envs::{
    Corrector, DemonstratorConfig, Env, Obstacle2D, Obstacle2DConfig, OptionClassStep, Side,
    conflict_rule, generate_dataset,
};
use concord_options::{Outcome, correction_outcome};

fn obstacle() -> Obstacle2D {
    Obstacle2D::new(Obstacle2DConfig::default()).unwrap()
}

fn demonstrations(config: DemonstratorConfig, seed: u64) -> Dataset {
    let env = obstacle();
    let demonstrator = env.demonstrator(config).unwrap();
    generate_dataset(&env, &demonstrator, 20, seed).unwrap()
}

fn conflicts(original: &Dataset, corrected: &Dataset) -> Outcome {
    let rule = conflict_rule(obstacle().spec(), original).unwrap();
    correction_outcome(original, corrected, &rule).unwrap()
}

#[test]
fn random_sides_conflict_laterally_and_hardly_forwards() {
    for seed in [1, 2, 3] {
        let data = demonstrations(DemonstratorConfig::default(), seed);
        let outcome = conflicts(&data, &data);
        let [lateral, forward] = &outcome.dimensions[..] else {
            panic!("Obstacle2D has two actions: {outcome:?}");
        };
        assert_eq!(
            (lateral.name.as_str(), forward.name.as_str()),
            ("a_x", "a_y")
        );
        assert!(lateral.conflict_set >= 20, "seed {seed}: {outcome:?}");
        assert!(
            forward.conflict_set * 5 <= lateral.conflict_set,
            "seed {seed}: {outcome:?}"
        );
        assert!(
            !outcome.success,
            "uncorrected conflicts remain: {outcome:?}"
        );
    }
}

#[test]
fn a_fixed_side_has_no_lateral_conflict() {
    for side in [Side::Left, Side::Right] {
        let data = demonstrations(DemonstratorConfig::fixed(side), 4);
        let outcome = conflicts(&data, &data);
        assert_eq!(
            outcome.dimensions[0].conflict_set, 0,
            "{side:?}: {outcome:?}"
        );
    }
}

/// The Option Class step as HG-DAgger's corrector: it relabels the lateral conflict and
/// removes most of its converging pairs. (It does not always remove all of them on these
/// datasets; `cargo xtask reproduce --only table4_4` measures how often it does.)
#[test]
fn the_option_class_step_removes_most_lateral_conflicts() {
    let data = demonstrations(DemonstratorConfig::default(), 1);
    let cleaned = OptionClassStep::default().correct(&data).unwrap();
    assert_eq!(cleaned.states(), data.states());
    let outcome = conflicts(&data, &cleaned);
    let lateral = &outcome.dimensions[0];
    eprintln!("{outcome:?}");
    assert!(
        lateral.pairs_before > 0 && lateral.changed > 0,
        "{outcome:?}"
    );
    assert!(lateral.remaining * 4 <= lateral.pairs_before, "{outcome:?}");
}
