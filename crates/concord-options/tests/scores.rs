//! The per-row scores and selections a pass returns ([`Cleaned::scores`],
//! [`Cleaned::selected`]): in the caller's row order, consistent with the report, and the
//! split network's prediction as the network itself gives it.

mod common;

use std::collections::BTreeSet;

use common::obstacle_demos;
use concord_data::Dataset;
use concord_data::progress::Silent;
use concord_options::{
    Cleaned, Detector, Growth, IterativeCleaner, OptionClassConfig, Resolution, Training,
    option_classes,
};
use concord_uncertainty::{SplitConfig, SplitNetwork, UncertaintyEstimator};
use proptest::prelude::*;

fn cva(fringe: bool) -> OptionClassConfig {
    OptionClassConfig {
        resolution: Resolution::Thesis,
        detector: Detector::CvaMax { sigma: 0.05 },
        growth: Growth {
            fringe,
            ..Growth::default()
        },
        ..OptionClassConfig::default()
    }
}

/// A seeded permutation of `0..n` (Fisher-Yates on an LCG).
fn permutation(n: usize, mut s: u64) -> Vec<usize> {
    let mut perm: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        perm.swap(i, (s >> 33) as usize % (i + 1));
    }
    perm
}

/// The invariants that tie a pass' scores and selections to its report and configuration.
fn check_consistent(
    data: &Dataset,
    cleaned: &Cleaned,
    config: &OptionClassConfig,
) -> Result<(), TestCaseError> {
    let scores = &cleaned.scores;
    let channels = cleaned.report.channels.len();
    prop_assert_eq!(scores.normalised.rows(), data.len());
    prop_assert_eq!(scores.normalised.cols(), channels);
    prop_assert_eq!(scores.strength.rows(), data.len());
    prop_assert_eq!(cleaned.selected.len(), channels);
    for (c, (summary, selection)) in cleaned
        .report
        .channels
        .iter()
        .zip(&cleaned.selected)
        .enumerate()
    {
        prop_assert_eq!(selection.seeds.len(), summary.selected);
        prop_assert_eq!(
            selection.with_hysteresis.len(),
            summary.selected + summary.hysteresis_added
        );
        prop_assert!(selection.seeds.is_sorted() && selection.with_hysteresis.is_sorted());
        let with: BTreeSet<usize> = selection.with_hysteresis.iter().copied().collect();
        prop_assert!(selection.seeds.iter().all(|r| with.contains(r)));
        match summary.threshold {
            Some(t) => {
                for r in 0..data.len() {
                    let seed = scores.normalised.get(r, c) >= t
                        && scores.strength.get(r, c) >= config.min_strength;
                    prop_assert_eq!(selection.seeds.binary_search(&r).is_ok(), seed, "row {}", r);
                }
            }
            None => prop_assert!(selection.with_hysteresis.is_empty()),
        }
        for class in cleaned
            .report
            .classes
            .iter()
            .filter(|k| k.dimensions == summary.dimensions)
        {
            let inside = class.rows.iter().filter(|r| with.contains(r)).count();
            // Fringe rows join from outside the selection; the cluster's rows are all in it.
            prop_assert!(inside >= class.rows.len() - class.fringe_rows);
            if !config.growth.fringe {
                prop_assert_eq!(inside, class.rows.len());
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    #[test]
    fn scores_and_selections_follow_a_row_permutation(
        seed in 0u64..1000,
        shuffle in any::<u64>(),
        fringe in any::<bool>(),
    ) {
        let data = obstacle_demos(6, seed, None);
        let perm = permutation(data.len(), shuffle);
        let permuted = data.select_rows(&perm).unwrap();
        let config = cva(fringe);
        let a = option_classes(&data, &config, &Silent).unwrap();
        let b = option_classes(&permuted, &config, &Silent).unwrap();
        check_consistent(&data, &a, &config)?;
        check_consistent(&permuted, &b, &config)?;
        for (new, &old) in perm.iter().enumerate() {
            prop_assert_eq!(b.scores.normalised.row(new), a.scores.normalised.row(old));
            prop_assert_eq!(b.scores.strength.row(new), a.scores.strength.row(old));
        }
        for (sa, sb) in a.selected.iter().zip(&b.selected) {
            let moved = |rows: &[usize]| -> BTreeSet<usize> { rows.iter().map(|&r| perm[r]).collect() };
            prop_assert_eq!(moved(&sb.seeds), sa.seeds.iter().copied().collect::<BTreeSet<_>>());
            prop_assert_eq!(
                moved(&sb.with_hysteresis),
                sa.with_hysteresis.iter().copied().collect::<BTreeSet<_>>()
            );
        }
        prop_assert!(a.scores.prediction.is_none());
    }
}

/// Long enough for the network to locate the sidestep conflict of a few trajectories.
fn short_training() -> Training {
    Training {
        epochs: 60,
        min_steps: 600,
        warm_epochs: 10,
        ..Training::default()
    }
}

#[test]
fn split_net_scores_are_its_prediction_in_caller_order() {
    let data = obstacle_demos(6, 3, None);
    let config = OptionClassConfig {
        resolution: Resolution::Thesis,
        detector: Detector::SplitNet(short_training()),
        seed: 7,
        ..OptionClassConfig::default()
    };
    let cleaned = option_classes(&data, &config, &Silent).unwrap();
    check_consistent(&data, &cleaned, &config).unwrap();
    assert!(
        !cleaned.selected[0].seeds.is_empty(),
        "the sidestep conflict is selected"
    );

    // The rows are already in original-row order, so the pass fits the network on exactly
    // these rows with the configuration's seed: its prediction is the network's own.
    let mut net = SplitNetwork::new(SplitConfig {
        training: Training {
            seed: 7,
            ..short_training()
        },
        ..SplitConfig::default()
    });
    net.fit(data.states(), data.actions(), &Silent).unwrap();
    let own = net.predict(data.states()).unwrap();
    let prediction = cleaned.scores.prediction.as_ref().unwrap();
    assert_eq!(prediction.mean, own.mean);
    assert_eq!(prediction.variance, own.variance);
    // Strength is the variance over the squared half-range (1 for actions in [-1, 1]).
    for r in 0..data.len() {
        for k in 0..2 {
            let (v, s) = (
                prediction.variance.get(r, k),
                cleaned.scores.strength.get(r, k),
            );
            assert!(
                (v - s).abs() <= 1e-12 * v.abs().max(1.0),
                "row {r}: {v} vs {s}"
            );
        }
    }

    let perm = permutation(data.len(), 11);
    let shuffled = option_classes(&data.select_rows(&perm).unwrap(), &config, &Silent).unwrap();
    let moved = shuffled.scores.prediction.as_ref().unwrap();
    for (new, &old) in perm.iter().enumerate() {
        assert_eq!(moved.variance.row(new), prediction.variance.row(old));
        assert_eq!(moved.mean.row(new), prediction.mean.row(old));
        assert_eq!(
            shuffled.scores.normalised.row(new),
            cleaned.scores.normalised.row(old)
        );
    }
}

#[test]
fn iterative_passes_carry_scores_for_the_whole_aggregate() {
    let data = obstacle_demos(4, 5, None);
    let config = OptionClassConfig {
        resolution: Resolution::Thesis,
        detector: Detector::SplitNet(short_training()),
        ..OptionClassConfig::default()
    };
    let mut cleaner = IterativeCleaner::new(config.clone()).unwrap();
    for (_, rows) in data.trajectory_rows() {
        let pass = cleaner
            .add_trajectory(&data.select_rows(&rows).unwrap(), &Silent)
            .unwrap();
        let all = cleaner.original().unwrap();
        check_consistent(all, &pass.cleaned, &config).unwrap();
        let prediction = pass.cleaned.scores.prediction.as_ref().unwrap();
        assert_eq!(prediction.variance.rows(), all.len());
    }
}

#[test]
fn a_dataset_too_small_to_score_has_zero_scores_and_no_selection() {
    let data = obstacle_demos(1, 1, None);
    let tiny = data.select_rows(&[0, 1]).unwrap();
    let cleaned = option_classes(&tiny, &cva(true), &Silent).unwrap();
    assert_eq!(cleaned.scores.normalised.rows(), 2);
    assert_eq!(cleaned.scores.normalised.cols(), 2);
    assert!(cleaned.scores.strength.as_slice().iter().all(|&s| s == 0.0));
    assert!(cleaned.selected.is_empty() && cleaned.report.channels.is_empty());
}
