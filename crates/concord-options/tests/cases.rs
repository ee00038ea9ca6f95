//! Hand-made datasets with a known right answer.

use concord_data::progress::Silent;
use concord_data::{ActionDim, ActionSpace, Dataset, Matrix};
use concord_options::{
    Coupling, Detector, LabelSelector, OptionClassConfig, PairRule, Replacement, Resolution,
    correction_outcome, option_classes,
};

const CENTRES: [(f64, f64); 2] = [(0.2, 0.2), (0.8, 0.8)];

/// A sparse background grid acting `background`, away from the centres, plus per centre a
/// tight group of rows acting `groups[c]`, one row per trajectory.
fn scene(groups: &[Vec<Vec<f64>>], background: &[f64], space: ActionSpace) -> Dataset {
    let (mut states, mut actions, mut traj) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..8 {
        for j in 0..8 {
            let (x, y) = (f64::from(i) / 7.0, f64::from(j) / 7.0);
            if CENTRES.iter().all(|&(cx, cy)| (x - cx).hypot(y - cy) > 0.3) {
                states.push(vec![x, y]);
                actions.push(background.to_vec());
                traj.push(100);
            }
        }
    }
    for (c, group) in groups.iter().enumerate() {
        let (cx, cy) = CENTRES[c];
        for (n, a) in group.iter().enumerate() {
            let t = n as f64 / group.len() as f64;
            states.push(vec![
                cx + 0.01 * (std::f64::consts::TAU * t).cos(),
                cy + 0.01 * (std::f64::consts::TAU * t).sin(),
            ]);
            actions.push(a.clone());
            traj.push(n as u32);
        }
    }
    Dataset::builder(
        Matrix::from_rows(&states).unwrap(),
        Matrix::from_rows(&actions).unwrap(),
    )
    .trajectory(traj)
    .action_space(space)
    .build()
    .unwrap()
}

fn levels(k: usize) -> ActionSpace {
    ActionSpace::new(vec![ActionDim::discrete([-1.0, 0.0, 1.0]).unwrap(); k]).unwrap()
}

fn values(pattern: &[(f64, usize)]) -> Vec<Vec<f64>> {
    pattern
        .iter()
        .flat_map(|&(v, n)| std::iter::repeat_n(vec![v], n))
        .collect()
}

fn cva(selector: LabelSelector) -> OptionClassConfig {
    OptionClassConfig {
        resolution: Resolution::Thesis,
        detector: Detector::CvaMax { sigma: 0.05 },
        selector,
        ..OptionClassConfig::default()
    }
}

fn rows_near(data: &Dataset, centre: (f64, f64)) -> Vec<usize> {
    (0..data.len())
        .filter(|&r| {
            let s = data.states().row(r);
            (s[0] - centre.0).hypot(s[1] - centre.1) < 0.05
        })
        .collect()
}

#[test]
fn two_far_apart_clusters_are_corrected_independently() {
    let groups = [
        values(&[(-1.0, 6), (1.0, 4)]),
        values(&[(1.0, 6), (-1.0, 4)]),
    ];
    let data = scene(&groups, &[0.0], levels(1));
    for selector in [LabelSelector::Greedy, LabelSelector::default()] {
        let cleaned = option_classes(&data, &cva(selector), &Silent).unwrap();
        assert_eq!(
            cleaned.report.classes.len(),
            2,
            "{selector:?}: {:#?}",
            cleaned.report.channels
        );
        for (centre, label) in CENTRES.iter().zip([-1.0, 1.0]) {
            for r in rows_near(&data, *centre) {
                assert_eq!(
                    cleaned.data.actions().get(r, 0),
                    label,
                    "{selector:?} row {r}"
                );
            }
        }
        // The background never changes.
        for r in 0..data.len() {
            if data.trajectory()[r] == 100 {
                assert_eq!(cleaned.data.actions().get(r, 0), 0.0);
            }
        }
    }
}

#[test]
fn a_cluster_of_two_is_left_alone() {
    let groups = [values(&[(-1.0, 1), (1.0, 1)])];
    let data = scene(&groups, &[0.0], levels(1));
    let cleaned = option_classes(&data, &cva(LabelSelector::Greedy), &Silent).unwrap();
    assert!(
        cleaned.report.classes.is_empty(),
        "{:#?}",
        cleaned.report.classes
    );
    assert_eq!(cleaned.data.actions(), data.actions());
}

#[test]
fn kde_picks_the_heavier_mode_of_a_bimodal_cluster() {
    let group: Vec<Vec<f64>> = (0..7)
        .map(|i| vec![-0.8 + 0.01 * f64::from(i)])
        .chain((0..4).map(|i| vec![0.7 + 0.01 * f64::from(i)]))
        .collect();
    let data = scene(
        &[group],
        &[0.0],
        ActionSpace::uniform_continuous(1, -1.0, 1.0).unwrap(),
    );
    let cleaned = option_classes(&data, &cva(LabelSelector::default()), &Silent).unwrap();
    assert_eq!(cleaned.report.classes.len(), 1);
    let label = cleaned.report.classes[0].label[0];
    assert!((label - -0.77).abs() < 0.05, "label {label}");
    // The minority mode takes the label; the majority's own noise around it is kept.
    for r in rows_near(&data, CENTRES[0]) {
        let (before, after) = (data.actions().get(r, 0), cleaned.data.actions().get(r, 0));
        if before > 0.0 {
            assert_eq!(after, label);
        } else {
            assert_eq!(after, before);
        }
    }
}

#[test]
fn co_dependent_one_hot_labels_stay_one_hot() {
    let one_hot = |k: usize| {
        (0..3)
            .map(|j| if j == k { 1.0 } else { 0.0 })
            .collect::<Vec<f64>>()
    };
    let group: Vec<Vec<f64>> = [0, 0, 1, 2, 0, 1, 2, 0, 0, 1]
        .iter()
        .map(|&k| one_hot(k))
        .collect();
    let space = ActionSpace::new(vec![ActionDim::discrete([0.0, 1.0]).unwrap(); 3]).unwrap();
    let data = scene(&[group], &one_hot(1), space);
    let config = OptionClassConfig {
        resolution: Resolution::Thesis,
        coupling: Coupling::CoDependent,
        ..cva(LabelSelector::Greedy)
    };
    let cleaned = option_classes(&data, &config, &Silent).unwrap();
    assert_eq!(
        cleaned.report.classes.len(),
        1,
        "{:#?}",
        cleaned.report.channels
    );
    let label = &cleaned.report.classes[0].label;
    assert_eq!(label.iter().sum::<f64>(), 1.0);
    for row in cleaned.data.actions().iter_rows() {
        assert_eq!(row.iter().filter(|&&v| v == 1.0).count(), 1, "{row:?}");
    }
    for r in rows_near(&data, CENTRES[0]) {
        assert_eq!(cleaned.data.actions().row(r), label.as_slice());
    }
}

/// Six demonstrators cross the same stretch `x in [0.35, 0.65]`, three walking left, three
/// walking right: every row has an opposing neighbour.
fn crossing() -> Dataset {
    let (mut states, mut actions, mut traj, mut steps) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for t in 0..6u32 {
        let (start, a) = if t % 2 == 0 {
            (0.65, -1.0)
        } else {
            (0.35, 1.0)
        };
        for s in 0..16u32 {
            states.push([start + a * 0.02 * f64::from(s) + 0.003 * f64::from(t)]);
            actions.push([a]);
            traj.push(t);
            steps.push(s);
        }
    }
    Dataset::builder(
        Matrix::from_rows(&states).unwrap(),
        Matrix::from_rows(&actions).unwrap(),
    )
    .trajectory(traj)
    .step(steps)
    .action_space(ActionSpace::uniform_continuous(1, -1.0, 1.0).unwrap())
    .build()
    .unwrap()
}

#[test]
fn split_replacement_sends_each_side_away_from_the_cut() {
    let data = crossing();
    let rule = PairRule::new(0.05, vec![Some(0)]);
    let split = option_classes(&data, &cva(LabelSelector::default()), &Silent).unwrap();
    let outcome = correction_outcome(&data, &split.data, &rule).unwrap();
    // Nearly every opposing pair is gone, and nothing outside them changed.
    let before = outcome.dimensions[0].pairs_before;
    assert!(
        before > 50 && outcome.remaining * 10 < before,
        "{outcome:?}"
    );
    assert_eq!(outcome.overcorrected, 0, "{outcome:?}");
    // Across the class, along x, the actions go from left to right once: diverging at the
    // cut. (The pairs left sit at the class's ends, among rows it did not reach.)
    assert_eq!(split.report.classes.len(), 1);
    let mut by_x: Vec<(f64, f64)> = split.report.classes[0]
        .rows
        .iter()
        .map(|&r| (data.states().get(r, 0), split.data.actions().get(r, 0)))
        .collect();
    by_x.sort_by(|a, b| a.0.total_cmp(&b.0));
    let flips = by_x
        .windows(2)
        .filter(|w| w[0].1.signum() != w[1].1.signum())
        .count();
    assert_eq!(flips, 1, "{by_x:?}");
    assert!(by_x[0].1 < 0.0 && by_x[by_x.len() - 1].1 > 0.0);
    // One label for the whole stretch changes about half of it instead.
    let single = OptionClassConfig {
        resolution: Resolution::Thesis,
        replacement: Replacement::Single,
        ..cva(LabelSelector::default())
    };
    let single = option_classes(&data, &single, &Silent).unwrap();
    assert!(single.report.changes.len() > split.report.changes.len());
}
