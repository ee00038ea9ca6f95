//! Comparisons with scikit-learn / SciPy outputs stored in `fixtures/cluster/` (see its
//! README for where they came from).

use std::collections::HashMap;
use std::path::PathBuf;

use concord_cluster::{
    Bandwidth, Grid, Kde, KdeConfig, Kernel, Membership, PeakOptions, dbscan, find_peaks,
    mean_nn_distance,
};
use concord_data::Matrix;
use serde::Deserialize;

const TOLERANCE: f64 = 1e-9;

#[derive(Deserialize)]
struct Golden<C> {
    cases: Vec<C>,
}

fn load<C: for<'de> Deserialize<'de>>(file: &str) -> Vec<C> {
    let path: PathBuf = [
        env!("CARGO_MANIFEST_DIR"),
        "..",
        "..",
        "fixtures",
        "cluster",
        file,
    ]
    .iter()
    .collect();
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let golden: Golden<C> =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(!golden.cases.is_empty(), "{file} has no cases");
    golden.cases
}

fn close(got: f64, want: f64) -> bool {
    (got - want).abs() <= TOLERANCE * want.abs().max(1.0)
}

#[derive(Deserialize)]
struct DbscanCase {
    name: String,
    points: Vec<Vec<f64>>,
    eps: f64,
    min_samples: usize,
    labels: Vec<i64>,
    is_core: Vec<bool>,
}

#[test]
fn dbscan_matches_scikit_learn_up_to_numbering() {
    for case in load::<DbscanCase>("dbscan.json") {
        let name = &case.name;
        let states = Matrix::from_rows(&case.points).unwrap();
        let ours = dbscan(&states, case.eps, case.min_samples).unwrap();
        assert_eq!(ours.len(), case.labels.len(), "{name}");
        // Our cluster -> scikit-learn's cluster, fixed by the core points, which both must
        // put in the same clusters.
        let mut to_sklearn: HashMap<usize, i64> = HashMap::new();
        let mut from_sklearn: HashMap<i64, usize> = HashMap::new();
        for (row, m) in ours.memberships().iter().enumerate() {
            assert_eq!(
                matches!(m, Membership::Core(_)),
                case.is_core[row],
                "{name} row {row}"
            );
            assert_eq!(
                m.cluster().is_none(),
                case.labels[row] == -1,
                "{name} row {row}"
            );
            if let Membership::Core(c) = *m {
                let theirs = case.labels[row];
                assert_eq!(
                    *to_sklearn.entry(c).or_insert(theirs),
                    theirs,
                    "{name} row {row}"
                );
                assert_eq!(
                    *from_sklearn.entry(theirs).or_insert(c),
                    c,
                    "{name} row {row}"
                );
            }
        }
        assert_eq!(
            to_sklearn.len(),
            ours.n_clusters(),
            "{name}: every cluster has a core"
        );
        // scikit-learn also starts clusters at core rows in row order, so even the numbers
        // agree; the comparison above would hold for any numbering.
        assert!(
            to_sklearn.iter().all(|(&c, &t)| i64::try_from(c) == Ok(t)),
            "{name}"
        );
        for (row, m) in ours.memberships().iter().enumerate() {
            if let Membership::Border(c) = *m {
                let theirs = case.labels[row];
                if to_sklearn[&c] != theirs {
                    // Two clusters reach this border point: both must really reach it.
                    let other = from_sklearn[&theirs];
                    assert!(
                        reaches(&states, &ours, other, row, case.eps),
                        "{name} row {row}: cluster {other} does not reach it"
                    );
                    assert!(
                        other > c,
                        "{name} row {row}: we must pick the lowest cluster"
                    );
                }
            }
        }
    }
}

/// Whether a core point of `cluster` is within `eps` of `row`.
fn reaches(
    states: &Matrix,
    clustering: &concord_cluster::Clustering,
    cluster: usize,
    row: usize,
    eps: f64,
) -> bool {
    (0..states.rows()).any(|other| {
        clustering.membership(other) == Membership::Core(cluster) && {
            let d2: f64 = states
                .row(row)
                .iter()
                .zip(states.row(other))
                .map(|(a, b)| (a - b) * (a - b))
                .sum();
            d2 <= eps * eps
        }
    })
}

#[derive(Deserialize)]
struct KdeCase {
    name: String,
    samples: Vec<f64>,
    kernel: String,
    bandwidth: f64,
    grid: GridSpec,
    density: Vec<f64>,
}

#[derive(Deserialize)]
struct GridSpec {
    low: f64,
    high: f64,
    n: usize,
}

#[test]
fn kde_matches_scikit_learn_on_the_grid_and_pointwise() {
    for case in load::<KdeCase>("kde.json") {
        let name = &case.name;
        let kernel = match case.kernel.as_str() {
            "gaussian" => Kernel::Gaussian,
            "cosine" => Kernel::Cosine,
            "epanechnikov" => Kernel::Epanechnikov,
            "tophat" => Kernel::Tophat,
            other => panic!("{name}: unknown kernel {other}"),
        };
        let config = KdeConfig {
            kernel,
            bandwidth: Bandwidth::Fixed(case.bandwidth),
        };
        let kde = Kde::new(&case.samples, config).unwrap();
        let grid = Grid::new(case.grid.low, case.grid.high, case.grid.n).unwrap();
        let values = kde.evaluate(&grid);
        assert_eq!(values.len(), case.density.len(), "{name}");
        for (i, (&got, &want)) in values.iter().zip(&case.density).enumerate() {
            assert!(close(got, want), "{name} grid point {i}: {got} vs {want}");
            let point = kde.density(grid.point(i));
            assert!(close(point, want), "{name} point {i}: {point} vs {want}");
        }
    }
}

#[derive(Deserialize)]
struct PeaksCase {
    name: String,
    y: Vec<f64>,
    min_prominence: Option<f64>,
    peaks: Vec<usize>,
    prominences: Vec<f64>,
}

#[test]
fn peaks_match_scipy_find_peaks_and_prominences() {
    for case in load::<PeaksCase>("peaks.json") {
        let name = &case.name;
        let options = PeakOptions {
            min_prominence: case.min_prominence,
            ..PeakOptions::default()
        };
        let mut peaks = find_peaks(&case.y, options).unwrap();
        // scipy lists peaks by position; ours come by height.
        assert!(
            peaks.windows(2).all(|w| w[0].height >= w[1].height),
            "{name}: not sorted by height"
        );
        peaks.sort_by_key(|p| p.index);
        let indices: Vec<usize> = peaks.iter().map(|p| p.index).collect();
        assert_eq!(indices, case.peaks, "{name}");
        for (p, &want) in peaks.iter().zip(&case.prominences) {
            assert!(
                close(p.prominence, want),
                "{name} peak {}: {} vs {want}",
                p.index,
                p.prominence
            );
            assert_eq!(p.height, case.y[p.index], "{name}");
        }
    }
}

#[derive(Deserialize)]
struct MeanNnCase {
    name: String,
    points: Vec<Vec<f64>>,
    mean_nn_distance: f64,
}

#[test]
fn mean_nn_distance_matches_scikit_learn() {
    for case in load::<MeanNnCase>("mean_nn.json") {
        let states = Matrix::from_rows(&case.points).unwrap();
        let got = mean_nn_distance(&states).unwrap();
        assert!(
            close(got, case.mean_nn_distance),
            "{}: {got} vs {}",
            case.name,
            case.mean_nn_distance
        );
    }
}
