//! Property tests of SPEC §11 for concord-cluster: DBSCAN equals a brute-force reference
//! and is permutation equivariant, the mean nearest-neighbour distance equals brute force,
//! every kernel density integrates to 1, peaks and prominences equal brute force, and
//! parallel results do not depend on the number of threads.

use concord_cluster::{
    Bandwidth, Grid, KdTree, Kde, KdeConfig, Kernel, Membership, PeakOptions, dbscan, find_peaks,
    mean_nn_distance,
};
use concord_data::Matrix;
use proptest::prelude::*;

const KERNELS: [Kernel; 4] = [
    Kernel::Gaussian,
    Kernel::Cosine,
    Kernel::Epanechnikov,
    Kernel::Tophat,
];

/// `sum_j (a_j - b_j)^2` in column order, the arithmetic the crate documents.
fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .fold(0.0, |sum, (x, y)| sum + (x - y) * (x - y))
}

/// DBSCAN straight from its definition, `O(M^2)`: core rows, clusters grown from each
/// unlabelled core row in row order, border rows in the lowest cluster of a core neighbour.
fn brute_force_dbscan(states: &Matrix, eps: f64, min_pts: usize) -> Vec<Membership> {
    let n = states.rows();
    let r2 = eps * eps;
    let neighbours: Vec<Vec<usize>> = (0..n)
        .map(|i| {
            (0..n)
                .filter(|&j| squared_distance(states.row(i), states.row(j)) <= r2)
                .collect()
        })
        .collect();
    let core: Vec<bool> = neighbours.iter().map(|nb| nb.len() >= min_pts).collect();
    let mut cluster = vec![None; n];
    let mut next = 0;
    for start in 0..n {
        if !core[start] || cluster[start].is_some() {
            continue;
        }
        cluster[start] = Some(next);
        let mut stack = vec![start];
        while let Some(i) = stack.pop() {
            for &j in &neighbours[i] {
                if core[j] && cluster[j].is_none() {
                    cluster[j] = Some(next);
                    stack.push(j);
                }
            }
        }
        next += 1;
    }
    (0..n)
        .map(|i| {
            if core[i] {
                // Every core row was labelled by the loop above.
                Membership::Core(cluster[i].expect("core rows are labelled"))
            } else {
                neighbours[i]
                    .iter()
                    .filter_map(|&j| if core[j] { cluster[j] } else { None })
                    .min()
                    .map_or(Membership::Noise, Membership::Border)
            }
        })
        .collect()
}

fn brute_force_mean_nn(states: &Matrix) -> f64 {
    let n = states.rows();
    let total: f64 = (0..n)
        .map(|i| {
            (0..n)
                .filter(|&j| j != i)
                .map(|j| squared_distance(states.row(i), states.row(j)))
                .fold(f64::INFINITY, f64::min)
                .sqrt()
        })
        .sum();
    total / n as f64
}

/// States on a coarse lattice (many duplicates, many distances exactly equal to `eps`) or
/// spread continuously, 1 to 3 columns.
fn states_strategy(max_rows: usize) -> impl Strategy<Value = Matrix> {
    (1usize..=3, 0usize..=max_rows, any::<bool>()).prop_flat_map(|(dim, rows, lattice)| {
        let value = if lattice {
            (0u8..6).prop_map(|k| f64::from(k) * 0.5).boxed()
        } else {
            (-2.0f64..2.0).boxed()
        };
        proptest::collection::vec(value, rows * dim)
            .prop_map(move |data| Matrix::new(rows, dim, data).expect("rows * dim values"))
    })
}

/// Radii that hit the lattice's distances exactly (0, 0.5, 1, 1.5) or fall between them.
fn eps_strategy() -> impl Strategy<Value = f64> {
    prop_oneof![(0u8..4).prop_map(|k| f64::from(k) * 0.5), 0.01f64..1.5]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn dbscan_equals_brute_force(
        states in states_strategy(200),
        eps in eps_strategy(),
        min_pts in 1usize..6,
    ) {
        let c = dbscan(&states, eps, min_pts).unwrap();
        let reference = brute_force_dbscan(&states, eps, min_pts);
        prop_assert_eq!(c.memberships(), reference.as_slice());
        let clusters = c.clusters();
        prop_assert_eq!(clusters.len(), c.n_clusters());
        let covered: usize = clusters.iter().map(Vec::len).sum::<usize>() + c.noise().len();
        prop_assert_eq!(covered, states.rows());
    }

    #[test]
    fn dbscan_core_clusters_follow_a_row_permutation(
        (states, order) in states_strategy(120).prop_flat_map(|m| {
            let order = Just((0..m.rows()).collect::<Vec<_>>()).prop_shuffle();
            (Just(m), order)
        }),
        eps in eps_strategy(),
        min_pts in 1usize..6,
    ) {
        let original = dbscan(&states, eps, min_pts).unwrap();
        let shuffled = dbscan(&states.select_rows(&order), eps, min_pts).unwrap();
        prop_assert_eq!(original.n_clusters(), shuffled.n_clusters());
        // Row `order[i]` of the input is row `i` of the shuffled input.
        let mut relabel = vec![None; original.n_clusters()];
        for (i, &row) in order.iter().enumerate() {
            let (a, b) = (original.membership(row), shuffled.membership(i));
            prop_assert_eq!(a.kind(), b.kind(), "row {}", row);
            if let (Membership::Core(ca), Membership::Core(cb)) = (a, b) {
                let mapped = *relabel[ca].get_or_insert(cb);
                prop_assert_eq!(mapped, cb, "core row {} changed cluster", row);
            }
        }
        // The relabelling is a bijection: distinct clusters stay distinct.
        let mut images: Vec<usize> = relabel.iter().flatten().copied().collect();
        images.sort_unstable();
        images.dedup();
        prop_assert_eq!(images.len(), original.n_clusters());
    }

    #[test]
    fn mean_nn_distance_equals_brute_force(states in states_strategy(80)) {
        prop_assume!(states.rows() >= 2);
        let got = mean_nn_distance(&states).unwrap();
        let want = brute_force_mean_nn(&states);
        // The crate sums in tree order, the reference in row order.
        prop_assert!((got - want).abs() <= 1e-12 * want.max(1.0), "{} vs {}", got, want);
    }

    #[test]
    fn kd_tree_queries_equal_brute_force(
        states in states_strategy(200),
        query_row in any::<prop::sample::Index>(),
        radius in eps_strategy(),
        k in 1usize..8,
    ) {
        prop_assume!(states.rows() >= 1);
        let tree = KdTree::new(&states).unwrap();
        let q = states.row(query_row.index(states.rows()));
        let mut all: Vec<(f64, usize)> = (0..states.rows())
            .map(|j| (squared_distance(q, states.row(j)).sqrt(), j))
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let within: Vec<usize> = tree.within(q, radius).unwrap().iter().map(|n| n.row).collect();
        let expected: Vec<usize> = all
            .iter()
            .filter(|&&(_, j)| squared_distance(q, states.row(j)) <= radius * radius)
            .map(|&(_, j)| j)
            .collect();
        prop_assert_eq!(&within, &expected);
        prop_assert_eq!(tree.count_within(q, radius).unwrap(), expected.len());
        // The unsorted visit: the same neighbours at the same distances, in any order.
        let mut visited = Vec::new();
        tree.visit_within(q, radius, |n| visited.push((n.row, n.distance))).unwrap();
        visited.sort_by_key(|&(row, _)| row);
        let mut sorted: Vec<(usize, f64)> =
            tree.within(q, radius).unwrap().iter().map(|n| (n.row, n.distance)).collect();
        sorted.sort_by_key(|&(row, _)| row);
        prop_assert_eq!(visited, sorted);
        // Whether any point is that near, asked of a tree without the query's own row.
        let own = query_row.index(states.rows());
        let others: Vec<usize> = (0..states.rows()).filter(|&j| j != own).collect();
        if !others.is_empty() {
            let rest = KdTree::new(&states.select_rows(&others)).unwrap();
            let near = others
                .iter()
                .any(|&j| squared_distance(q, states.row(j)) <= radius * radius);
            prop_assert_eq!(rest.any_within(q, radius).unwrap(), near);
        }
        let nearest = tree.nearest(q, k).unwrap();
        let distances: Vec<f64> = nearest.iter().map(|n| n.distance).collect();
        let expected: Vec<f64> = all.iter().take(k).map(|p| p.0).collect();
        prop_assert_eq!(distances, expected);
    }
}

/// Samples in bandwidth units around a centre, with a bandwidth and optional weights.
fn kde_strategy() -> impl Strategy<Value = (Vec<f64>, Option<Vec<f64>>, f64)> {
    (1usize..40, 0.05f64..2.0, -5.0f64..5.0, any::<bool>()).prop_flat_map(
        |(n, h, centre, weighted)| {
            let samples = proptest::collection::vec(-1.0f64..1.0, n)
                .prop_map(move |u| u.iter().map(|u| centre + h * u).collect::<Vec<_>>());
            let weights = if weighted {
                proptest::collection::vec(0.0f64..1.0, n)
                    .prop_map(|mut w| {
                        // At least one positive weight.
                        w[0] += 0.1;
                        Some(w)
                    })
                    .boxed()
            } else {
                Just(None).boxed()
            };
            (samples, weights, Just(h))
        },
    )
}

fn fit(samples: &[f64], weights: Option<&[f64]>, kernel: Kernel, h: f64) -> Kde {
    let config = KdeConfig {
        kernel,
        bandwidth: Bandwidth::Fixed(h),
    };
    match weights {
        Some(w) => Kde::weighted(samples, w, config).unwrap(),
        None => Kde::new(samples, config).unwrap(),
    }
}

/// The trapezoid rule over a grid whose endpoints lie outside every kernel's reach.
fn mass(kde: &Kde, samples: &[f64], n: usize) -> f64 {
    let h = kde.bandwidth();
    let reach = kde.kernel().support().unwrap_or(10.0) * h * 1.01;
    let low = samples.iter().copied().fold(f64::INFINITY, f64::min) - reach;
    let high = samples.iter().copied().fold(f64::NEG_INFINITY, f64::max) + reach;
    let grid = Grid::new(low, high, n).unwrap();
    let values = kde.evaluate(&grid);
    let inner: f64 = values.iter().sum::<f64>() - 0.5 * (values[0] + values[n - 1]);
    inner * grid.step()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn every_kde_integrates_to_one((samples, weights, h) in kde_strategy()) {
        for kernel in KERNELS {
            let kde = fit(&samples, weights.as_deref(), kernel, h);
            // The span is at most 4.02 h for compact kernels, 22.2 h for the Gaussian.
            // The tophat's jumps cost up to half a grid step per bandwidth, so it needs
            // steps below 2e-6 h; the others' kinks cost only O(step^2).
            let n = if kernel == Kernel::Tophat { 2_500_001 } else { 200_001 };
            let m = mass(&kde, &samples, n);
            prop_assert!((m - 1.0).abs() < 1e-6, "{:?}: mass {}", kernel, m);
        }
    }

    #[test]
    fn grid_evaluation_equals_pointwise_density((samples, weights, h) in kde_strategy()) {
        for kernel in KERNELS {
            let kde = fit(&samples, weights.as_deref(), kernel, h);
            let grid = Grid::new(-8.0, 8.0, 1601).unwrap();
            for (x, v) in grid.points().zip(kde.evaluate(&grid)) {
                let direct = kde.density(x);
                prop_assert!(
                    (v - direct).abs() <= 1e-12 * (1.0 / h).max(1.0),
                    "{:?} at {}: {} vs {}", kernel, x, v, direct
                );
            }
        }
    }
}

/// Every strict local maximum or plateau of `y` (not touching an end), as the plateau's
/// middle index rounded down, ascending.
fn brute_force_peaks(y: &[f64]) -> Vec<usize> {
    let mut peaks = Vec::new();
    let mut a = 1;
    while a + 1 < y.len() {
        let mut b = a;
        while b + 1 < y.len() && y[b + 1] == y[a] {
            b += 1;
        }
        if y[a - 1] < y[a] && b + 1 < y.len() && y[b + 1] < y[a] {
            peaks.push((a + b) / 2);
        }
        a = b + 1;
    }
    peaks
}

/// scipy's prominence: the peak's height above the higher of the lowest points between it
/// and the nearest strictly higher value on each side (or the curve's end).
fn brute_force_prominence(y: &[f64], peak: usize) -> f64 {
    let left = (0..=peak)
        .rev()
        .take_while(|&i| y[i] <= y[peak])
        .map(|i| y[i])
        .fold(f64::INFINITY, f64::min);
    let right = (peak..y.len())
        .take_while(|&i| y[i] <= y[peak])
        .map(|i| y[i])
        .fold(f64::INFINITY, f64::min);
    y[peak] - left.max(right)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn peaks_equal_brute_force(
        y in proptest::collection::vec((0u8..5).prop_map(f64::from), 0..40),
        min_height in proptest::option::of(0.0f64..4.0),
        min_prominence in proptest::option::of(0.0f64..3.0),
    ) {
        let peaks = find_peaks(&y, PeakOptions { min_height, min_prominence }).unwrap();
        for w in peaks.windows(2) {
            prop_assert!(
                w[0].height > w[1].height || (w[0].height == w[1].height && w[0].index < w[1].index)
            );
        }
        let mut got: Vec<(usize, f64)> = peaks.iter().map(|p| (p.index, p.prominence)).collect();
        got.sort_by_key(|p| p.0);
        let want: Vec<(usize, f64)> = brute_force_peaks(&y)
            .into_iter()
            .map(|i| (i, brute_force_prominence(&y, i)))
            .filter(|&(i, _)| min_height.is_none_or(|h| y[i] >= h))
            .filter(|&(_, p)| min_prominence.is_none_or(|m| p >= m))
            .collect();
        prop_assert_eq!(got, want);
        for p in &peaks {
            prop_assert!(p.index > 0 && p.index + 1 < y.len(), "endpoint {}", p.index);
            prop_assert_eq!(p.height, y[p.index]);
        }
    }
}

/// A splitmix64 stream of values in `[0, 1)`: reproducible inputs without a seeded RNG crate.
fn uniform(n: usize, seed: u64) -> Vec<f64> {
    let mut state = seed;
    (0..n)
        .map(|_| {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64
        })
        .collect()
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a local thread pool")
        .install(f)
}

#[test]
fn parallel_results_do_not_depend_on_the_thread_count() {
    // Large enough for the parallel tree build (32k points) and many reduction slots.
    let rows = 50_000;
    let mut data = uniform(rows * 2, 7);
    // Duplicates exercise the clique shortcut.
    data.extend_from_within(..2_000);
    let states = Matrix::new(rows + 1_000, 2, data).unwrap();
    let eps = (10.0 / (std::f64::consts::PI * rows as f64)).sqrt();
    let run = || {
        let c = dbscan(&states, eps, 10).unwrap();
        let d = mean_nn_distance(&states).unwrap();
        let own = KdTree::new(&states).unwrap().mean_nn_distance().unwrap();
        (c, d.to_bits(), own.to_bits())
    };
    let one = in_pool(1, run);
    let two = in_pool(2, run);
    assert!(one.0.n_clusters() > 10 && !one.0.noise().is_empty());
    assert_eq!(one.0, two.0);
    assert_eq!(one.1, two.1);
    assert_eq!(one.2, two.2);
    // kiddo (2 columns) and the own tree agree to the bit as well.
    assert_eq!(one.1, one.2);
}
