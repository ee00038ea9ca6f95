//! The default joint resolution's invariants, on the test generator's Obstacle2D-like
//! demonstrations (sides per trajectory, noise, starts varied by seed).

mod common;

use concord_data::progress::Silent;
use concord_data::{Dataset, Normaliser};
use concord_options::{
    OptionClassConfig, PairRule, correction_outcome, mean_step_length, option_classes,
};
use proptest::prelude::*;

/// The data's noise scale per action dimension: the larger of a quarter of its standard
/// deviation and its median change between consecutive steps.
fn tolerance(data: &Dataset) -> Vec<f64> {
    let summary = data.summary();
    (0..data.action_dim())
        .map(|k| {
            let mut changes = Vec::new();
            for (_, mut rows) in data.trajectory_rows() {
                rows.sort_by_key(|&r| data.step()[r]);
                for w in rows.windows(2) {
                    changes.push((data.actions().get(w[0], k) - data.actions().get(w[1], k)).abs());
                }
            }
            changes.sort_by(f64::total_cmp);
            let median = changes.get(changes.len() / 2).copied().unwrap_or(0.0);
            (0.25 * summary[data.state_dim() + k].std).max(median)
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    /// Every rewritten joint action is, in every dimension within the data's noise, an
    /// action demonstrated within three mean step lengths of the row's state; and a second
    /// clean of the output changes nothing.
    #[test]
    fn rewrites_are_demonstrated_nearby_and_a_second_clean_is_a_no_op(seed in 0u64..1000, n in 8u32..30) {
        let data = common::obstacle_demos(n, seed, None);
        let cleaned = option_classes(&data, &OptionClassConfig::default(), &Silent).unwrap();
        let tol = tolerance(&data);
        let states = Normaliser::fit(data.states()).unwrap().apply(data.states()).unwrap();
        let near = 3.0 * mean_step_length(&data).unwrap();
        let (a, b) = (data.actions(), cleaned.data.actions());
        for r in (0..data.len()).filter(|&r| a.row(r) != b.row(r)) {
            let demonstrated = (0..data.len()).any(|s| {
                let d: f64 = states.row(r).iter().zip(states.row(s)).map(|(x, y)| (x - y).powi(2)).sum();
                d.sqrt() <= near && (0..a.cols()).all(|k| (b.get(r, k) - a.get(s, k)).abs() <= tol[k])
            });
            prop_assert!(demonstrated, "row {r}: {:?} -> {:?}", a.row(r), b.row(r));
        }
        let again = option_classes(&cleaned.data, &OptionClassConfig::default(), &Silent).unwrap();
        prop_assert_eq!(again.data.actions(), cleaned.data.actions());
    }

    /// A relabel covers contiguous steps of one trajectory; every changed row lies in a
    /// stretch of its class, and the stretch goes from a losing option to the winner.
    #[test]
    fn changes_come_in_contiguous_stretches(seed in 0u64..1000) {
        let data = common::obstacle_demos(20, seed, None);
        let cleaned = option_classes(&data, &OptionClassConfig::default(), &Silent).unwrap();
        let report = &cleaned.report;
        for stretch in &report.stretches {
            let steps: Vec<u32> = stretch.rows.iter().map(|&r| data.step()[r]).collect();
            prop_assert_eq!(steps.first().copied(), Some(stretch.first_step));
            prop_assert_eq!(steps.last().copied(), Some(stretch.last_step));
            prop_assert!(steps.windows(2).all(|w| w[1] == w[0] + 1), "{:?}", steps);
            prop_assert!(stretch.rows.iter().all(|&r| data.trajectory()[r] == stretch.trajectory));
            let class = &report.classes[stretch.class];
            // To the winner, or (where the winner has no demonstration near to copy) from
            // the winner to the option its stuck rows keep.
            prop_assert!(class.winner == Some(stretch.to_option) || class.winner == Some(stretch.from_option));
            prop_assert_ne!(stretch.from_option, stretch.to_option);
        }
        for change in &report.changes {
            prop_assert!(report.stretches.iter().any(|s| s.class == change.class && s.rows.contains(&change.row)));
        }
    }
}

/// Demonstrations that all pass on the same side have nothing to resolve.
#[test]
fn one_sided_demonstrations_come_back_unchanged() {
    for side in [-1.0, 1.0] {
        let data = common::obstacle_demos(20, 3, Some(side));
        let cleaned = option_classes(&data, &OptionClassConfig::default(), &Silent).unwrap();
        assert!(
            cleaned.report.changes.is_empty(),
            "side {side}: {:?}",
            cleaned.report.changes.len()
        );
        assert!(cleaned.report.classes.is_empty());
    }
}

/// The default needs no declared range: the same demonstrations with every action scaled
/// (a different unit) are resolved the same way, row for row.
#[test]
fn resolution_does_not_depend_on_the_actions_unit() {
    let data = common::obstacle_demos(20, 5, None);
    let scaled = data
        .with_actions({
            let mut m = data.actions().clone();
            for r in 0..m.rows() {
                for k in 0..m.cols() {
                    m.set(r, k, 3.0 * m.get(r, k));
                }
            }
            m
        })
        .unwrap();
    let a = option_classes(&data, &OptionClassConfig::default(), &Silent).unwrap();
    let b = option_classes(&scaled, &OptionClassConfig::default(), &Silent).unwrap();
    let rows = |c: &concord_options::Cleaned| {
        c.report
            .changes
            .iter()
            .map(|c| (c.row, c.dimension))
            .collect::<Vec<_>>()
    };
    assert!(!rows(&a).is_empty());
    assert_eq!(rows(&a), rows(&b));
}

/// The quick form of the acceptance on the test generator: the default resolves the
/// converging pairs of most sets (the full sweep over the environments' generators is
/// `cargo run --release -p concord-envs --example resolution`).
#[test]
fn the_default_leaves_no_converging_pair_on_most_sets() {
    let mut resolved = 0;
    for seed in 100..110 {
        let data = common::obstacle_demos(20, seed, None);
        let cleaned = option_classes(&data, &OptionClassConfig::default(), &Silent).unwrap();
        let rule = PairRule::new(
            1.5 * mean_step_length(&data).unwrap(),
            vec![Some(0), Some(1)],
        );
        let outcome = correction_outcome(&data, &cleaned.data, &rule).unwrap();
        resolved += usize::from(outcome.remaining == 0 && outcome.conflict_set > 0);
    }
    assert!(resolved >= 9, "{resolved}/10");
}
