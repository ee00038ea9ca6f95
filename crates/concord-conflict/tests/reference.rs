//! The engine against the naive double loop kept in `common/naive.rs`, which computes the
//! definition pair by pair with the C library's `exp`.

mod common;

use common::naive::naive_report;
use common::{Shape, assert_reports_match, random_dataset};
use concord_conflict::{ConflictConfig, Sigma, conflict_report};
use concord_data::progress::Silent;

fn check(seed: u64, m: usize, n: usize, k: usize, shape: Shape, config: &ConflictConfig) {
    let data = random_dataset(seed, m, n, k, shape);
    let fast = conflict_report(&data, config, &Silent).unwrap();
    let naive = naive_report(&data, config);
    assert_reports_match(&fast, &naive, 1e-12);
    assert_eq!(fast.evaluated_pairs, (m * (m - 1) / 2) as u64);
}

#[test]
fn equals_the_naive_reference_across_shapes() {
    let shapes = [
        Shape::default(),
        Shape {
            duplicates: true,
            ..Shape::default()
        },
        Shape {
            constant_columns: true,
            ..Shape::default()
        },
        Shape {
            discrete_actions: true,
            duplicates: true,
            ..Shape::default()
        },
    ];
    let mut seed = 0;
    for k in 1..=4 {
        for (n, m) in [(1, 37), (3, 300), (5, 530)] {
            for shape in shapes {
                seed += 1;
                let config = ConflictConfig {
                    joint: k > 1,
                    top_k: 7,
                    ..ConflictConfig::default()
                };
                check(seed, m, n, k, shape, &config);
            }
        }
    }
}

#[test]
fn equals_the_naive_reference_for_one_and_two_rows() {
    for m in [1, 2] {
        for k in 1..=3 {
            let config = ConflictConfig {
                joint: true,
                ..ConflictConfig::default()
            };
            check(m as u64, m, 2, k, Shape::default(), &config);
        }
    }
    let one = random_dataset(9, 1, 2, 2, Shape::default());
    let report = conflict_report(&one, &ConflictConfig::default(), &Silent).unwrap();
    let d = &report.dimensions[0];
    assert_eq!(
        (d.point_max[0], d.point_mean[0], d.point_partner[0]),
        (0.0, 0.0, None)
    );
    assert!(d.top_pairs.is_empty() && d.matrix_mean == 0.0);
}

#[test]
fn equals_the_naive_reference_for_other_sigmas() {
    for (seed, sigma) in [(40, 0.01), (41, 0.5), (42, 3.0), (43, 0.002)] {
        let config = ConflictConfig {
            sigma: Sigma::new(sigma).unwrap(),
            top_k: 20,
            ..ConflictConfig::default()
        };
        check(
            seed,
            400,
            2,
            2,
            Shape {
                duplicates: true,
                ..Shape::default()
            },
            &config,
        );
    }
}

/// Past 256 tiles (one merge batch) each tile's top-pair list starts from the floor of the
/// pairs merged so far; the kept pairs must still be the naive ones. 6,000 rows are 24
/// blocks, 300 tiles.
#[test]
fn top_pairs_survive_the_floor_of_later_batches() {
    let config = ConflictConfig {
        joint: true,
        top_k: 25,
        ..ConflictConfig::default()
    };
    check(99, 6_000, 2, 2, Shape::default(), &config);
}
