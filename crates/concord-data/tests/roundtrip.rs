//! Round trips through every format preserve every value bit for bit, and the normaliser
//! maps into [0, 1] and back.

use concord_data::io::{self, ReadOptions};
use concord_data::{ActionDim, ActionSpace, Dataset, Matrix, Normaliser};
use proptest::prelude::*;

fn finite() -> impl Strategy<Value = f64> {
    use proptest::num::f64::{NEGATIVE, NORMAL, POSITIVE, SUBNORMAL, ZERO};
    POSITIVE | NEGATIVE | NORMAL | SUBNORMAL | ZERO
}

/// Datasets of 2..24 rows, 1..4 state and 1..3 action columns, several trajectories.
fn dataset() -> impl Strategy<Value = Dataset> {
    (2usize..24, 1usize..4, 1usize..3).prop_flat_map(|(m, n, k)| {
        (
            prop::collection::vec(finite(), m * n),
            prop::collection::vec(finite(), m * k),
            prop::collection::vec(0u32..4, m),
        )
            .prop_map(move |(s, a, traj)| {
                let mut step = vec![0u32; m];
                let mut next = [0u32; 4];
                for (i, t) in traj.iter().enumerate() {
                    step[i] = next[*t as usize];
                    next[*t as usize] += 1;
                }
                Dataset::builder(Matrix::new(m, n, s).unwrap(), Matrix::new(m, k, a).unwrap())
                    .trajectory(traj)
                    .step(step)
                    .state_names((0..n).map(|j| format!("s{j}")).collect())
                    .action_names((0..k).map(|j| format!("action_{j}")).collect())
                    .build()
                    .unwrap()
            })
    })
}

fn bits(m: &Matrix) -> Vec<u64> {
    m.as_slice().iter().map(|v| v.to_bits()).collect()
}

fn assert_same_values(a: &Dataset, b: &Dataset) {
    assert_eq!(bits(a.states()), bits(b.states()));
    assert_eq!(bits(a.actions()), bits(b.actions()));
    assert_eq!(a.trajectory(), b.trajectory());
    assert_eq!(a.step(), b.step());
}

fn round_trip(data: &Dataset, ext: &str) -> Dataset {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(format!("data.{ext}"));
    io::write(&path, data).unwrap();
    io::read(&path, &ReadOptions::default()).unwrap()
}

proptest! {
    #[test]
    fn csv_round_trip_is_bit_exact(data in dataset()) {
        let back = round_trip(&data, "csv");
        assert_same_values(&data, &back);
        prop_assert_eq!(back.state_names(), data.state_names());
        prop_assert_eq!(back.action_names(), data.action_names());
    }

    #[test]
    fn json_round_trip_is_exact(data in dataset()) {
        prop_assert_eq!(&round_trip(&data, "json"), &data);
        let back = round_trip(&data, "json");
        assert_same_values(&data, &back);
    }

    #[test]
    fn npz_round_trip_is_bit_exact(data in dataset()) {
        assert_same_values(&data, &round_trip(&data, "npz"));
    }

    #[test]
    fn normaliser_maps_into_unit_interval_and_back(
        (rows, cols, values) in (1usize..30, 1usize..5)
            .prop_flat_map(|(r, c)| (Just(r), Just(c), prop::collection::vec(-1e6f64..1e6, r * c)))
    ) {
        let m = Matrix::new(rows, cols, values).unwrap();
        let n = Normaliser::fit(&m).unwrap();
        let unit = n.apply(&m).unwrap();
        prop_assert!(unit.as_slice().iter().all(|v| (0.0..=1.0).contains(v)));
        let back = n.invert(&unit).unwrap();
        for j in 0..cols {
            let scale = n.low()[j].abs().max(n.high()[j].abs()).max(1.0);
            for (x, y) in m.column(j).zip(back.column(j)) {
                prop_assert!((x - y).abs() <= 1e-12 * scale, "{} vs {}", x, y);
            }
        }
    }
}

#[test]
fn npy_round_trip_reads_back_with_named_columns() {
    let data = Dataset::builder(
        Matrix::from_rows(&[[0.25, 1.0], [0.5, -2.0], [0.75, 3.5]]).unwrap(),
        Matrix::from_rows(&[[1.0], [-1.0], [0.5]]).unwrap(),
    )
    .trajectory(vec![0, 0, 1])
    .step(vec![0, 1, 0])
    .build()
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("table.npy");
    io::write(&path, &data).unwrap();
    let options = ReadOptions {
        states: io::Columns::Names(vec!["col_2".into(), "col_3".into()]),
        actions: io::Columns::Names(vec!["col_4".into()]),
        trajectory: io::OptionalColumn::Named("col_0".into()),
        step: io::OptionalColumn::Named("col_1".into()),
        ..ReadOptions::default()
    };
    let back = io::read(&path, &options).unwrap();
    assert_same_values(&data, &back);
}

#[test]
fn json_keeps_declared_discrete_levels() {
    let data = Dataset::builder(
        Matrix::from_rows(&[[0.0], [1.0]]).unwrap(),
        Matrix::from_rows(&[[-1.0], [1.0]]).unwrap(),
    )
    .action_space(ActionSpace::new(vec![ActionDim::discrete([-1.0, 0.0, 1.0]).unwrap()]).unwrap())
    .build()
    .unwrap();
    let back = round_trip(&data, "json");
    assert_eq!(back.action_space(), data.action_space());
}
