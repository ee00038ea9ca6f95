//! Groups (tasks, LeRobot's `task_index`) never conflict with each other: not in the
//! default resolution, not in the judge, not in the per-episode summary.

mod common;

use concord_data::progress::Silent;
use concord_data::{Dataset, Normaliser};
use concord_options::{
    OptionClassConfig, PairRule, episode_conflicts, mean_step_length, opposing_pairs,
    option_classes,
};
use proptest::prelude::*;

/// `data` with the group of each row given by its trajectory id.
fn grouped(data: &Dataset, group_of: impl Fn(u32) -> u32) -> Dataset {
    Dataset::builder(data.states().clone(), data.actions().clone())
        .trajectory(data.trajectory().to_vec())
        .step(data.step().to_vec())
        .group(data.trajectory().iter().map(|&t| group_of(t)).collect())
        .state_names(data.state_names().to_vec())
        .action_names(data.action_names().to_vec())
        .action_space(data.action_space().clone())
        .build()
        .unwrap()
}

fn rule(data: &Dataset) -> PairRule {
    PairRule::new(
        1.5 * mean_step_length(data).unwrap(),
        vec![None; data.action_dim()],
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]

    /// Every trajectory its own task: nothing conflicts, so nothing changes — while the
    /// same demonstrations as one task do conflict and are relabelled.
    #[test]
    fn a_task_per_trajectory_leaves_nothing_to_resolve(seed in 0u64..1000) {
        let data = common::obstacle_demos(20, seed, None);
        let one_task = option_classes(&data, &OptionClassConfig::default(), &Silent).unwrap();
        prop_assert!(!one_task.report.changes.is_empty());
        prop_assert!(!episode_conflicts(&data, &rule(&data)).unwrap().is_empty());

        let apart = grouped(&data, |t| t);
        let cleaned = option_classes(&apart, &OptionClassConfig::default(), &Silent).unwrap();
        prop_assert!(cleaned.report.changes.is_empty(), "{:?}", cleaned.report.changes);
        prop_assert_eq!(cleaned.data.actions(), apart.actions());
        prop_assert!(episode_conflicts(&apart, &rule(&apart)).unwrap().is_empty());
    }

    /// With two tasks, every pair the judge counts and every relabelled stretch's class
    /// stays within one task.
    #[test]
    fn pairs_and_classes_stay_within_a_task(seed in 0u64..1000) {
        let data = grouped(&common::obstacle_demos(24, seed, None), |t| t % 2);
        let norm = Normaliser::fit(data.states()).unwrap();
        let rule = rule(&data);
        for k in 0..data.action_dim() {
            for (i, j) in opposing_pairs(&data, &norm, &rule, k).unwrap() {
                prop_assert_eq!(data.group()[i], data.group()[j]);
            }
        }
        let cleaned = option_classes(&data, &OptionClassConfig::default(), &Silent).unwrap();
        for class in &cleaned.report.classes {
            let mut groups: Vec<u32> = class.rows.iter().map(|&r| data.group()[r]).collect();
            groups.sort_unstable();
            groups.dedup();
            prop_assert!(groups.len() <= 1, "class spans tasks {:?}", groups);
        }
    }
}
