//! Property tests of `partition`: every row is owned once, parts stay inside their group,
//! and radius-local work on a part's core rows equals the whole run — neighbour counts
//! within the halo, DBSCAN's point kinds with a halo of twice `eps`, nearest neighbours
//! nearer than the halo.

use concord_cluster::{KdTree, PartitionConfig, PointKind, dbscan, partition};
use concord_data::Matrix;
use proptest::prelude::*;

/// Up to 120 rows of 1-4 columns on a coarse grid (so duplicates and ties occur), with a
/// group key per row.
fn rows_and_groups() -> impl Strategy<Value = (Matrix, Vec<u32>)> {
    (1usize..=4, 1usize..=120).prop_flat_map(|(d, n)| {
        (
            prop::collection::vec(0i32..20, n * d),
            prop::collection::vec(0u32..3, n),
        )
            .prop_map(move |(v, g)| {
                let values = v.into_iter().map(|x| f64::from(x) * 0.1).collect();
                (Matrix::new(n, d, values).unwrap(), g)
            })
    })
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn every_row_is_owned_once_and_sees_its_group_within_the_halo(
        (states, groups) in rows_and_groups(),
        max_core_rows in 1usize..40,
        halo in 0.0f64..0.6,
    ) {
        let config = PartitionConfig { max_core_rows, halo };
        let parts = partition(&states, Some(&groups), config).unwrap();
        let mut owner = vec![None; states.rows()];
        for (p, part) in parts.iter().enumerate() {
            prop_assert!(!part.core.is_empty() && part.core.len() <= max_core_rows);
            let rows = part.rows();
            prop_assert!(rows.iter().all(|&r| groups[r] == part.group));
            for &i in &part.core {
                prop_assert!(owner[i].replace(p).is_none(), "row {i} owned twice");
                for (j, &group) in groups.iter().enumerate() {
                    if group == part.group && distance(states.row(i), states.row(j)) <= halo {
                        prop_assert!(rows.binary_search(&j).is_ok(), "part {p}: core {i} misses {j}");
                    }
                }
            }
        }
        prop_assert!(owner.iter().all(Option::is_some));
        // The same input gives the same parts.
        prop_assert_eq!(partition(&states, Some(&groups), config).unwrap(), parts);
    }

    #[test]
    fn local_work_on_core_rows_equals_the_whole_run(
        (states, _) in rows_and_groups(),
        max_core_rows in 1usize..40,
        eps in 0.05f64..0.3,
        min_pts in 1usize..5,
    ) {
        // One group, so the whole run is the reference.
        let parts = partition(&states, None, PartitionConfig { max_core_rows, halo: 2.0 * eps }).unwrap();
        let whole_tree = KdTree::new(&states).unwrap();
        let whole = dbscan(&states, eps, min_pts).unwrap();
        for part in &parts {
            let rows = part.rows();
            let local = states.select_rows(&rows);
            let tree = KdTree::new(&local).unwrap();
            let clustering = dbscan(&local, eps, min_pts).unwrap();
            for &i in &part.core {
                let at = rows.binary_search(&i).unwrap();
                let x = states.row(i);
                prop_assert_eq!(
                    tree.count_within(x, 2.0 * eps).unwrap(),
                    whole_tree.count_within(x, 2.0 * eps).unwrap()
                );
                let (got, want): (PointKind, PointKind) =
                    (clustering.membership(at).kind(), whole.membership(i).kind());
                prop_assert_eq!(got, want, "row {}", i);
                // The nearest other row, when it lies within the halo, is found locally.
                let global = whole_tree.nearest(x, 2).unwrap();
                if let Some(n) = global.get(1).filter(|n| n.distance <= 2.0 * eps) {
                    let local_nn = tree.nearest(x, 2).unwrap();
                    prop_assert_eq!(local_nn[1].distance, n.distance);
                }
            }
        }
    }
}
