//! SPEC §11 invariants of the Option Class step, on random data (CVA detector: fast and
//! deterministic, so many cases run).

use std::collections::HashSet;

use concord_data::progress::Silent;
use concord_data::{ActionSpace, Dataset, Matrix};
use concord_options::{
    Detector, LabelSelector, OptionClassConfig, Replacement, Resolution, option_classes,
};
use proptest::prelude::*;

fn cva(selector: LabelSelector) -> OptionClassConfig {
    OptionClassConfig {
        resolution: Resolution::Thesis,
        detector: Detector::CvaMax { sigma: 0.1 },
        selector,
        // One label per class: the mode whose invariant the tests state.
        replacement: Replacement::Single,
        ..OptionClassConfig::default()
    }
}

/// Random 2-D states, discrete actions in {-1, 0, 1} (two columns), a few trajectories.
fn discrete_data() -> impl Strategy<Value = Dataset> {
    (6usize..50).prop_flat_map(|m| {
        (
            prop::collection::vec((0.0f64..1.0, 0.0f64..1.0), m),
            prop::collection::vec((-1i8..=1, -1i8..=1), m),
            prop::collection::vec(0u32..4, m),
        )
            .prop_map(|(states, actions, traj)| {
                let s: Vec<[f64; 2]> = states.iter().map(|&(a, b)| [a, b]).collect();
                let a: Vec<[f64; 2]> = actions
                    .iter()
                    .map(|&(x, y)| [f64::from(x), f64::from(y)])
                    .collect();
                let levels = concord_data::ActionDim::discrete([-1.0, 0.0, 1.0]).unwrap();
                Dataset::builder(
                    Matrix::from_rows(&s).unwrap(),
                    Matrix::from_rows(&a).unwrap(),
                )
                .trajectory(traj)
                .action_space(ActionSpace::new(vec![levels.clone(), levels]).unwrap())
                .build()
                .unwrap()
            })
    })
}

/// Random states; per action column one value plus noise within 2% of the range.
fn consistent_data() -> impl Strategy<Value = Dataset> {
    (6usize..60).prop_flat_map(|m| {
        (
            prop::collection::vec((0.0f64..1.0, 0.0f64..1.0), m),
            (-0.9f64..0.9, -0.9f64..0.9),
            prop::collection::vec((-0.02f64..0.02, -0.02f64..0.02), m),
        )
            .prop_map(|(states, (c0, c1), noise)| {
                let s: Vec<[f64; 2]> = states.iter().map(|&(a, b)| [a, b]).collect();
                let a: Vec<[f64; 2]> = noise.iter().map(|&(x, y)| [c0 + x, c1 + y]).collect();
                Dataset::builder(
                    Matrix::from_rows(&s).unwrap(),
                    Matrix::from_rows(&a).unwrap(),
                )
                .action_space(ActionSpace::uniform_continuous(2, -1.0, 1.0).unwrap())
                .build()
                .unwrap()
            })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn consistent_labels_come_back_unchanged(data in consistent_data()) {
        let cleaned = option_classes(&data, &cva(LabelSelector::default()), &Silent).unwrap();
        prop_assert!(cleaned.report.changes.is_empty());
        prop_assert_eq!(cleaned.data.actions(), data.actions());
    }

    #[test]
    fn only_class_rows_change_and_each_class_ends_with_one_label(data in discrete_data()) {
        for selector in [LabelSelector::Greedy, LabelSelector::Proportional, LabelSelector::default()] {
            let cleaned = option_classes(&data, &cva(selector), &Silent).unwrap();
            let report = &cleaned.report;
            let mut in_class = HashSet::new();
            for class in &report.classes {
                let dims: Vec<usize> = class.dimensions.iter()
                    .map(|n| data.action_names().iter().position(|a| a == n).unwrap())
                    .collect();
                for &r in &class.rows {
                    // Discrete actions: every row of a class ends with its label.
                    for (&k, &label) in dims.iter().zip(&class.label) {
                        prop_assert_eq!(cleaned.data.actions().get(r, k), label);
                        in_class.insert((r, k));
                    }
                }
            }
            for r in 0..data.len() {
                for k in 0..data.action_dim() {
                    let changed = cleaned.data.actions().get(r, k) != data.actions().get(r, k);
                    if changed {
                        prop_assert!(in_class.contains(&(r, k)), "row {} dim {} changed outside a class", r, k);
                    }
                }
            }
            let listed: HashSet<(usize, usize)> = report.changes.iter().map(|c| (c.row, c.dimension)).collect();
            let actual: HashSet<(usize, usize)> = (0..data.len())
                .flat_map(|r| (0..data.action_dim()).map(move |k| (r, k)))
                .filter(|&(r, k)| cleaned.data.actions().get(r, k) != data.actions().get(r, k))
                .collect();
            prop_assert_eq!(listed, actual);
        }
    }

    #[test]
    fn same_seed_same_report(data in discrete_data(), seed in 0u64..1000) {
        let config = OptionClassConfig { seed, ..cva(LabelSelector::Proportional) };
        let a = option_classes(&data, &config, &Silent).unwrap();
        let b = option_classes(&data, &config, &Silent).unwrap();
        prop_assert_eq!(a.report, b.report);
        prop_assert_eq!(a.data.actions(), b.data.actions());
    }

    #[test]
    fn greedy_corrections_follow_a_row_permutation(data in discrete_data(), shuffle in any::<u64>()) {
        let mut perm: Vec<usize> = (0..data.len()).collect();
        let mut s = shuffle;
        for i in (1..perm.len()).rev() {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            perm.swap(i, (s >> 33) as usize % (i + 1));
        }
        let permuted = data.select_rows(&perm).unwrap();
        let config = cva(LabelSelector::Greedy);
        let a = option_classes(&data, &config, &Silent).unwrap();
        let b = option_classes(&permuted, &config, &Silent).unwrap();
        for (new_pos, &old_pos) in perm.iter().enumerate() {
            prop_assert_eq!(b.data.actions().row(new_pos), a.data.actions().row(old_pos));
        }
    }
}
