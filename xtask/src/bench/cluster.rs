//! `bench cluster`: DBSCAN, mean nearest-neighbour distance and cosine KDE at the sizes of
//! SPEC §6, KDE scaling, and concord-cluster's kd-tree against kiddo on the same queries
//! (uniform points, and identical points).

use std::num::NonZero;
use std::time::Instant;

use concord_cluster::{Bandwidth, Grid, KdTree, Kde, KdeConfig, Kernel, dbscan, mean_nn_distance};
use concord_data::Matrix;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};
use serde_json::{Value, json};

use super::{Options, best_of};

/// DBSCAN's `min_pts` at about 10 expected neighbours: about half the points are core.
const MIN_PTS: usize = 10;

/// `n` seeded values uniform in `[0, 1)`, so every run sees the same points.
fn uniform(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| rng.random_range(0.0..1.0)).collect()
}

fn uniform_states(rows: usize, cols: usize, seed: u64) -> Result<Matrix, String> {
    Matrix::new(rows, cols, uniform(rows * cols, seed)).map_err(|e| e.to_string())
}

/// The radius at which a point of `rows` uniform points in the unit square expects
/// `neighbours` others: `rows * pi * eps^2 = neighbours`.
fn eps_for_neighbours(rows: usize, neighbours: f64) -> f64 {
    (neighbours / (std::f64::consts::PI * rows as f64)).sqrt()
}

fn bench_dbscan(rows: usize, repeats: usize) -> Result<Value, String> {
    let states = uniform_states(rows, 2, 1)?;
    let eps = eps_for_neighbours(rows, 10.0);
    let (time, clustering) = best_of(repeats, || dbscan(&states, eps, MIN_PTS));
    let clustering = clustering.map_err(|e| e.to_string())?;
    // The realised neighbour count, from the first 1,000 points (border effects included).
    let tree = KdTree::new(&states).map_err(|e| e.to_string())?;
    let probes = rows.min(1_000);
    let mut others = 0;
    for row in 0..probes {
        others += tree
            .count_within(states.row(row), eps)
            .map_err(|e| e.to_string())?
            - 1;
    }
    Ok(json!({
        "rows": rows,
        "eps": eps,
        "min_pts": MIN_PTS,
        "mean_neighbours": others as f64 / probes as f64,
        "clusters": clustering.n_clusters(),
        "noise": clustering.noise().len(),
        "seconds": time.as_secs_f64(),
    }))
}

/// `mean_nn_distance` (kiddo after grouping duplicates) and the same mean over our own
/// tree, end to end (build included) on all threads.
fn bench_mean_nn(rows: usize, repeats: usize) -> Result<Value, String> {
    let states = uniform_states(rows, 3, 2)?;
    let (time, d) = best_of(repeats, || mean_nn_distance(&states));
    let (own_time, own) = best_of(repeats, || {
        KdTree::new(&states).and_then(|tree| tree.mean_nn_distance())
    });
    let (d, own) = (
        d.map_err(|e| e.to_string())?,
        own.map_err(|e| e.to_string())?,
    );
    Ok(json!({
        "rows": rows,
        "columns": 3,
        "mean_nn_distance": d,
        "seconds": time.as_secs_f64(),
        "own_tree_seconds": own_time.as_secs_f64(),
        "own_tree_over_mean_nn_distance": own_time.as_secs_f64() / time.as_secs_f64(),
        "bitwise_equal": d.to_bits() == own.to_bits(),
    }))
}

/// Nearest other point of each of `rows` identical 2-D points, serially on both trees:
/// the case where kiddo's search (it does not prune boxes at distance equal to its bound)
/// visits every point per query.
fn bench_duplicates(rows: usize) -> Result<Value, String> {
    let two = NonZero::new(2).ok_or("2 is not zero")?;
    let states = Matrix::zeros(rows, 2);
    let points = rows_as_arrays::<2>(&states);
    let own = KdTree::new(&states).map_err(|e| e.to_string())?;
    let kiddo = ImmutableKdTree::<f64, 2>::new_from_slice(&points).map_err(|e| e.to_string())?;
    let start = Instant::now();
    for q in &points {
        own.nearest(q, 2).map_err(|e| e.to_string())?;
    }
    let own_time = start.elapsed();
    let start = Instant::now();
    for q in &points {
        kiddo
            .query(q)
            .nearest_n::<SquaredEuclidean<f64>>(two)
            .execute();
    }
    let kiddo_time = start.elapsed();
    let (grouped_time, d) = best_of(1, || mean_nn_distance(&states));
    Ok(json!({
        "rows": rows,
        "own_seconds": own_time.as_secs_f64(),
        "kiddo_seconds": kiddo_time.as_secs_f64(),
        "kiddo_over_own": kiddo_time.as_secs_f64() / own_time.as_secs_f64(),
        "mean_nn_distance_seconds": grouped_time.as_secs_f64(),
        "mean_nn_distance": d.map_err(|e| e.to_string())?,
    }))
}

/// Samples from a two-bump density on [-1, 1] (a sum of two uniforms, shifted).
fn bimodal_samples(n: usize) -> Vec<f64> {
    let u = uniform(2 * n, 3);
    u.chunks_exact(2)
        .enumerate()
        .map(|(i, pair)| {
            let centre = if i % 3 == 0 { -0.5 } else { 0.4 };
            centre + 0.25 * (pair[0] + pair[1] - 1.0)
        })
        .collect()
}

/// Grid evaluation time for one kernel and size, and the pointwise evaluation it replaces.
fn bench_kde(kernel: Kernel, samples: usize, grid_points: usize) -> Result<Value, String> {
    let xs = bimodal_samples(samples);
    let config = KdeConfig {
        kernel,
        bandwidth: Bandwidth::Scott,
    };
    let kde = Kde::new(&xs, config).map_err(|e| e.to_string())?;
    let grid = Grid::new(-1.0, 1.0, grid_points).map_err(|e| e.to_string())?;
    let (grid_time, values) = best_of(5, || kde.evaluate(&grid));
    let (point_time, pointwise) = best_of(3, || {
        grid.points().map(|x| kde.density(x)).collect::<Vec<_>>()
    });
    let max_difference = values
        .iter()
        .zip(&pointwise)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    Ok(json!({
        "kernel": format!("{kernel:?}"),
        "samples": samples,
        "grid_points": grid_points,
        "bandwidth": kde.bandwidth(),
        "grid_seconds": grid_time.as_secs_f64(),
        "pointwise_seconds": point_time.as_secs_f64(),
        "pointwise_over_grid": point_time.as_secs_f64() / grid_time.as_secs_f64(),
        "max_abs_difference": max_difference,
    }))
}

fn rows_as_arrays<const K: usize>(states: &Matrix) -> Vec<[f64; K]> {
    states
        .iter_rows()
        .map(|row| std::array::from_fn(|j| row[j]))
        .collect()
}

/// The same serial queries on both trees: the nearest other point of every point in 3-D
/// (k = 2, the first hit being the point itself), and the neighbour count of every point
/// within DBSCAN's eps in 2-D. Ratios are kiddo's time over ours (> 1: ours is faster).
fn bench_against_kiddo(rows: usize) -> Result<Value, String> {
    let two = NonZero::new(2).ok_or("2 is not zero")?;
    let states3 = uniform_states(rows, 3, 4)?;
    let points3 = rows_as_arrays::<3>(&states3);
    let (own_build3, own3) = best_of(1, || KdTree::new(&states3));
    let own3 = own3.map_err(|e| e.to_string())?;
    let (kiddo_build3, kiddo3) = best_of(1, || ImmutableKdTree::<f64, 3>::new_from_slice(&points3));
    let kiddo3 = kiddo3.map_err(|e| e.to_string())?;
    let start = Instant::now();
    let mut own_sum = 0.0;
    for q in &points3 {
        let found = own3.nearest(q, 2).map_err(|e| e.to_string())?;
        own_sum += found[1].distance;
    }
    let own_nn = start.elapsed();
    let start = Instant::now();
    let mut kiddo_sum = 0.0;
    for q in &points3 {
        let found = kiddo3
            .query(q)
            .nearest_n::<SquaredEuclidean<f64>>(two)
            .execute();
        kiddo_sum += found[1].distance.sqrt();
    }
    let kiddo_nn = start.elapsed();

    let states2 = uniform_states(rows, 2, 5)?;
    let points2 = rows_as_arrays::<2>(&states2);
    let eps = eps_for_neighbours(rows, 10.0);
    let own2 = KdTree::new(&states2).map_err(|e| e.to_string())?;
    let kiddo2 = ImmutableKdTree::<f64, 2>::new_from_slice(&points2).map_err(|e| e.to_string())?;
    let start = Instant::now();
    let mut own_count = 0;
    for q in &points2 {
        own_count += own2.count_within(q, eps).map_err(|e| e.to_string())?;
    }
    let own_radius = start.elapsed();
    let start = Instant::now();
    let mut kiddo_count = 0;
    for q in &points2 {
        // Visiting, like our count, allocates no result vector.
        kiddo2
            .query(q)
            .within::<SquaredEuclidean<f64>>(eps * eps)
            .unsorted()
            .visit(|_| kiddo_count += 1);
    }
    let kiddo_radius = start.elapsed();
    Ok(json!({
        "rows": rows,
        "threads": 1,
        "build_3d": {
            "own_seconds": own_build3.as_secs_f64(),
            "kiddo_seconds": kiddo_build3.as_secs_f64(),
        },
        "nearest_other_3d": {
            "own_seconds": own_nn.as_secs_f64(),
            "kiddo_seconds": kiddo_nn.as_secs_f64(),
            "kiddo_over_own": kiddo_nn.as_secs_f64() / own_nn.as_secs_f64(),
            "mean_distance_own": own_sum / rows as f64,
            "mean_distance_kiddo": kiddo_sum / rows as f64,
        },
        "radius_count_2d": {
            "eps": eps,
            "neighbours_found_own": own_count,
            "neighbours_found_kiddo": kiddo_count,
            "own_seconds": own_radius.as_secs_f64(),
            "kiddo_seconds": kiddo_radius.as_secs_f64(),
            "kiddo_over_own": kiddo_radius.as_secs_f64() / own_radius.as_secs_f64(),
        },
    }))
}

pub fn run(options: &Options) -> Result<Value, String> {
    let (small, large, repeats) = if options.quick {
        (10_000, 100_000, 1)
    } else {
        (100_000, 1_000_000, 3)
    };
    eprintln!("  dbscan {small} / {large} points");
    let dbscan_figures = vec![bench_dbscan(small, repeats)?, bench_dbscan(large, 1)?];
    eprintln!("  mean nearest-neighbour distance, {large} 3-D points");
    let nn = bench_mean_nn(large, repeats)?;
    eprintln!("  kernel density");
    let kde = vec![
        bench_kde(Kernel::Cosine, 10_000, 1_001)?,
        bench_kde(Kernel::Cosine, 100_000, 1_001)?,
        bench_kde(Kernel::Cosine, 10_000, 10_001)?,
        bench_kde(Kernel::Epanechnikov, 10_000, 1_001)?,
        bench_kde(Kernel::Tophat, 10_000, 1_001)?,
        bench_kde(Kernel::Gaussian, 10_000, 1_001)?,
    ];
    eprintln!("  kd-tree against kiddo, {large} points, one thread");
    // One thread for both, so our parallel build and kiddo's serial one compare fairly.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| e.to_string())?;
    let kiddo = pool.install(|| bench_against_kiddo(large))?;
    eprintln!("  identical points, one thread");
    let duplicates =
        pool.install(|| bench_duplicates(if options.quick { 2_000 } else { 10_000 }))?;
    Ok(json!({
        "threads": rayon::current_num_threads(),
        "dbscan": dbscan_figures,
        "mean_nn_distance": nn,
        "kde": kde,
        "kdtree_vs_kiddo": kiddo,
        "identical_points": duplicates,
    }))
}
