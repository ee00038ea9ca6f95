//! Invariants of a cleaning, on random two-demonstrator datasets: only actions change, every
//! change is reported, and the per-row view has one row per input row in input order.

use concord::{CleanParams, Dataset, DetectorKind, Matrix};
use proptest::prelude::*;

fn dataset(trajectories: u32, steps: u32, band: (f64, f64), order: &[usize]) -> Dataset {
    let mut states = Vec::new();
    let mut actions = Vec::new();
    let mut trajectory = Vec::new();
    for t in 0..trajectories {
        for s in 0..steps {
            let x = f64::from(s) / f64::from(steps - 1) + 0.003 * f64::from(t);
            let conflicted = (band.0..band.1).contains(&x);
            states.push([x, 0.1 * f64::from(t % 3)]);
            actions.push([if conflicted && t % 2 == 0 { -1.0 } else { 1.0 }]);
            trajectory.push(t);
        }
    }
    let pick = |i: usize| order[i % order.len()] % states.len();
    let rows: Vec<usize> = (0..states.len()).map(pick).collect();
    let data = Dataset::builder(
        Matrix::from_rows(&states).unwrap(),
        Matrix::from_rows(&actions).unwrap(),
    )
    .trajectory(trajectory)
    .build()
    .unwrap();
    // A permutation of the rows (row ids travel with them).
    let mut perm: Vec<usize> = (0..data.len()).collect();
    for (i, &r) in rows.iter().enumerate() {
        perm.swap(i, r);
    }
    data.select_rows(&perm).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn only_actions_change_and_every_change_is_reported(
        trajectories in 4u32..8,
        steps in 10u32..30,
        start in 0.2f64..0.5,
        width in 0.1f64..0.4,
        order in proptest::collection::vec(0usize..1000, 1..20),
        seed in 0u64..100,
        iterative in any::<bool>(),
    ) {
        let data = dataset(trajectories, steps, (start, start + width), &order);
        let cleaner = CleanParams { detector: DetectorKind::Cva, seed, ..CleanParams::default() }
            .check()
            .unwrap();
        let cleaning = if iterative {
            cleaner.clean_iteratively(&data, &concord::Silent).unwrap()
        } else {
            cleaner.clean(&data).unwrap()
        };
        let out = &cleaning.data;
        prop_assert_eq!(out.states(), data.states());
        prop_assert_eq!(out.trajectory(), data.trajectory());
        prop_assert_eq!(out.step(), data.step());
        prop_assert_eq!(out.original_row(), data.original_row());
        let mut differing = 0;
        for i in 0..data.len() {
            for k in 0..data.action_dim() {
                let (old, new) = (data.actions().get(i, k), out.actions().get(i, k));
                if old != new {
                    differing += 1;
                    let listed = cleaning.report.changes.iter().any(|c| {
                        c.row == i && c.dimension == k && c.old == old && c.new == new
                            && c.original_row == data.original_row()[i]
                    });
                    prop_assert!(listed, "row {} dimension {} changed unreported", i, k);
                }
            }
        }
        prop_assert_eq!(differing, cleaning.report.changes.len());
        let rows = cleaning.row_conflicts();
        prop_assert_eq!(&rows.row[..], data.original_row());
        prop_assert_eq!(rows.score.rows(), data.len());
        for i in 0..data.len() {
            prop_assert_eq!(rows.is_conflict[i], rows.class.iter().any(|c| c[i].is_some()));
        }
    }
}
