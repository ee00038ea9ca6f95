//! The acceptance case: Obstacle2D-like demonstrations that pass the obstacle on a side
//! chosen per trajectory conflict below it, and the Option Class step resolves that.

mod common;

use concord_data::progress::Silent;
use concord_options::{
    Detector, Growth, IterativeCleaner, OptionClassConfig, PairRule, Replacement, Resolution,
    Training, correction_outcome, mean_step_length, option_classes,
};

fn rule(data: &concord_data::Dataset) -> PairRule {
    PairRule::new(
        1.5 * mean_step_length(data).unwrap(),
        vec![Some(0), Some(1)],
    )
}

fn successes(config: impl Fn(u64) -> OptionClassConfig) -> (usize, Vec<String>) {
    let mut log = Vec::new();
    let mut ok = 0;
    for seed in 0..10 {
        let data = common::obstacle_demos(20, seed, None);
        let cleaned = option_classes(&data, &config(seed), &Silent).unwrap();
        let outcome = correction_outcome(&data, &cleaned.data, &rule(&data)).unwrap();
        assert!(
            outcome.conflict_set > 0,
            "seed {seed}: the data must conflict"
        );
        ok += usize::from(outcome.success);
        log.push(format!(
            "seed {seed}: |O| {} remaining {} overcorrected {} invented {} stalled {}",
            outcome.conflict_set,
            outcome.remaining,
            outcome.overcorrected,
            outcome.invented,
            outcome.stalled
        ));
    }
    (ok, log)
}

#[test]
fn the_default_configuration_resolves_nine_of_ten_datasets() {
    let (ok, log) = successes(|seed| OptionClassConfig {
        seed,
        ..OptionClassConfig::default()
    });
    assert!(ok >= 9, "{ok}/10:\n{}", log.join("\n"));
}

/// The thesis rule with the CVA detector still leaves no converging pair on most sets, but
/// the honest judge fails it: it writes joint actions nobody demonstrated near the row (on
/// 7 of these 10 sets when measured, 16 Dec 2026), which the default never does.
#[test]
fn the_thesis_cva_rule_resolves_pairs_but_invents_rows_the_default_does_not() {
    let thesis = |seed| OptionClassConfig {
        resolution: Resolution::Thesis,
        detector: Detector::CvaMax { sigma: 0.05 },
        mf: 4.0,
        replacement: Replacement::Single,
        growth: Growth {
            hysteresis: 0.5,
            ..Growth::default()
        },
        seed,
        ..OptionClassConfig::default()
    };
    let (mut pairs_resolved, mut thesis_invents, mut default_invents) = (0, 0, 0);
    for seed in 0..10 {
        let data = common::obstacle_demos(20, seed, None);
        let judged = |config: &OptionClassConfig| {
            let cleaned = option_classes(&data, config, &Silent).unwrap();
            correction_outcome(&data, &cleaned.data, &rule(&data)).unwrap()
        };
        let old = judged(&thesis(seed));
        pairs_resolved += usize::from(old.remaining == 0);
        thesis_invents += usize::from(old.invented > 0);
        default_invents += judged(&OptionClassConfig::default()).invented;
    }
    assert!(
        pairs_resolved >= 8,
        "{pairs_resolved}/10 without pairs left"
    );
    assert!(
        thesis_invents > 0,
        "the thesis rule invented no row on any set"
    );
    assert_eq!(default_invents, 0);
}

#[test]
fn fixed_side_demonstrations_come_back_unchanged() {
    for side in [-1.0, 1.0] {
        let data = common::obstacle_demos(20, 3, Some(side));
        let config = OptionClassConfig {
            resolution: Resolution::Thesis,
            detector: Detector::CvaMax { sigma: 0.05 },
            ..OptionClassConfig::default()
        };
        let cleaned = option_classes(&data, &config, &Silent).unwrap();
        assert!(
            cleaned.report.changes.is_empty(),
            "side {side}: {:?}",
            cleaned.report.changes.len()
        );
    }
}

#[test]
fn iterative_mode_resets_labels_each_pass() {
    let data = common::obstacle_demos(12, 4, None);
    let config = OptionClassConfig {
        resolution: Resolution::Thesis,
        detector: Detector::CvaMax { sigma: 0.05 },
        ..OptionClassConfig::default()
    };
    let mut cleaner = IterativeCleaner::new(config.clone()).unwrap();
    let mut last = None;
    for trajectory in data.split_by_trajectory() {
        last = Some(cleaner.add_trajectory(&trajectory, &Silent).unwrap());
    }
    let last = last.unwrap();
    assert_eq!(cleaner.passes(), 12);
    // The last pass saw the original labels of everything: it equals one single run.
    let single = option_classes(cleaner.original().unwrap(), &config, &Silent).unwrap();
    assert_eq!(last.cleaned.report, single.report);
    assert_eq!(cleaner.original().unwrap().actions(), data.actions());
}

#[test]
fn iterative_mode_warm_starts_the_network() {
    let data = common::obstacle_demos(4, 1, None);
    let training = Training {
        epochs: 20,
        min_steps: 0,
        warm_epochs: 5,
        ..Training::default()
    };
    let config = OptionClassConfig {
        resolution: Resolution::Thesis,
        detector: Detector::SplitNet(training),
        ..OptionClassConfig::default()
    };
    let mut cleaner = IterativeCleaner::new(config).unwrap();
    let warm: Vec<bool> = data
        .split_by_trajectory()
        .iter()
        .map(|t| cleaner.add_trajectory(t, &Silent).unwrap().warm)
        .collect();
    assert_eq!(warm, vec![false, true, true, true]);
}
