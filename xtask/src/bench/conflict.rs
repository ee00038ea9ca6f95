//! `bench conflict`: the Conflict Value Algorithm at the sizes real datasets have.
//!
//! Three figures, all on seeded synthetic demonstrations (smooth random-walk trajectories
//! in the unit cube; actions follow the motion, a fifth of the trajectories steer against
//! it, so that conflicts exist):
//! - the tiled engine against the naive double loop of the tests (the same file, included
//!   below), in one run, on the same data, with the largest relative difference seen;
//! - the exact engine's wall time at M = 100,000 x N = 8;
//! - pruned mode at M = 1,000,000 x N = 4, with the pairs it evaluated and its error bound.
//!
//! `--quick` divides the sizes so that the whole run takes seconds.

use concord_conflict::{
    ConflictConfig, ConflictReport, DimensionConflict, Mode, Sigma, Tolerance, conflict_report,
};
use concord_data::progress::Silent;
use concord_data::{Dataset, Matrix};
use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};
use serde_json::{Value, json};

use std::time::Instant;

use super::Options;

#[path = "../../../crates/concord-conflict/tests/common/naive.rs"]
mod naive;

/// Action columns of every benchmark dataset.
const ACTIONS: usize = 2;

/// `rows` states in `[0, 1]^n` along trajectories of 500 steps, and `ACTIONS` actions.
fn demonstrations(seed: u64, rows: usize, n: usize) -> Result<Dataset, String> {
    const STEPS: usize = 500;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut states, mut actions, mut trajectory) = (Vec::new(), Vec::new(), Vec::new());
    let mut row = 0;
    while row < rows {
        let id = (row / STEPS) as u32;
        let mut x: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..1.0)).collect();
        let mut v: Vec<f64> = (0..n).map(|_| rng.random_range(-0.01..0.01)).collect();
        let against = rng.random_range(0..5) == 0;
        for _ in 0..STEPS.min(rows - row) {
            for (xk, vk) in x.iter_mut().zip(&mut v) {
                *vk += rng.random_range(-0.002..0.002);
                *xk += *vk;
                // Reflect at the walls so the walk stays in the cube.
                if !(0.0..=1.0).contains(xk) {
                    *vk = -*vk;
                    *xk = xk.clamp(0.0, 1.0);
                }
            }
            states.extend_from_slice(&x);
            for k in 0..ACTIONS {
                let a = v[k % n] * 100.0 + rng.random_range(-0.1..0.1);
                actions.push(if against { -a } else { a });
            }
            trajectory.push(id);
            row += 1;
        }
    }
    let states = Matrix::new(rows, n, states).map_err(|e| e.to_string())?;
    let actions = Matrix::new(rows, ACTIONS, actions).map_err(|e| e.to_string())?;
    Dataset::builder(states, actions)
        .trajectory(trajectory)
        .build()
        .map_err(|e| e.to_string())
}

/// Wall and CPU seconds (all threads) of one call. On a loaded machine the wall time
/// mostly measures the load; CPU seconds divided by the threads estimate the idle wall time.
fn timed<T>(f: impl FnOnce() -> T) -> (f64, Option<f64>, T) {
    let (cpu, start) = (cpu_seconds(), Instant::now());
    let out = f();
    let wall = start.elapsed().as_secs_f64();
    let used = cpu_seconds().zip(cpu).map(|(after, before)| after - before);
    (wall, used, out)
}

/// User plus system CPU time of this process so far, from `/proc/self/stat` (Linux; in
/// clock ticks, 100 per second on Linux).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name is in parentheses and may hold spaces; utime and stime are the 12th
    // and 13th fields after it.
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks = |k: usize| fields.get(k)?.parse::<f64>().ok();
    Some((ticks(11)? + ticks(12)?) / 100.0)
}

fn report(data: &Dataset, config: &ConflictConfig) -> Result<ConflictReport, String> {
    conflict_report(data, config, &Silent).map_err(|e| e.to_string())
}

/// The largest relative difference between two reports' numbers.
fn largest_difference(a: &ConflictReport, b: &ConflictReport) -> f64 {
    let relative = |x: f64, y: f64| (x - y).abs() / x.abs().max(y.abs()).max(f64::MIN_POSITIVE);
    let dims = |r: &ConflictReport| -> Vec<DimensionConflict> {
        r.dimensions.iter().chain(&r.joint).cloned().collect()
    };
    dims(a)
        .iter()
        .zip(&dims(b))
        .flat_map(|(x, y)| {
            let points = x.point_max.iter().zip(&y.point_max);
            let means = x.point_mean.iter().zip(&y.point_mean);
            points
                .chain(means)
                .map(|(p, q)| relative(*p, *q))
                .chain([relative(x.matrix_mean, y.matrix_mean)])
                .collect::<Vec<_>>()
        })
        .fold(0.0, f64::max)
}

fn tiled_vs_naive(rows: usize) -> Result<Value, String> {
    let n = 8;
    let data = demonstrations(1, rows, n)?;
    let config = ConflictConfig::default();
    let (naive_time, naive_cpu, naive) = timed(|| naive::naive_report(&data, &config));
    let (tiled_time, tiled_cpu, tiled) = timed(|| report(&data, &config));
    let tiled = tiled?;
    Ok(json!({
        "rows": rows,
        "states": n,
        "actions": ACTIONS,
        "naive_seconds": naive_time,
        "tiled_seconds": tiled_time,
        "ratio": naive_time / tiled_time,
        "naive_cpu_seconds": naive_cpu,
        "tiled_cpu_seconds": tiled_cpu,
        "cpu_ratio": naive_cpu.zip(tiled_cpu).map(|(a, b)| a / b),
        "largest_relative_difference": largest_difference(&naive, &tiled),
    }))
}

fn exact(rows: usize) -> Result<Value, String> {
    let n = 8;
    let data = demonstrations(2, rows, n)?;
    let (seconds, cpu, r) = timed(|| report(&data, &ConflictConfig::default()));
    let r = r?;
    Ok(json!({
        "rows": rows,
        "states": n,
        "actions": ACTIONS,
        "seconds": seconds,
        "cpu_seconds": cpu,
        "pairs_per_second": r.evaluated_pairs as f64 / seconds,
        "matrix_mean": r.dimensions.iter().map(|d| d.matrix_mean).collect::<Vec<_>>(),
    }))
}

fn pruned(rows: usize, sigma: f64, tolerance: f64) -> Result<Value, String> {
    let n = 4;
    let data = demonstrations(3, rows, n)?;
    let config = ConflictConfig {
        sigma: Sigma::new(sigma).map_err(|e| e.to_string())?,
        mode: Mode::Pruned {
            tolerance: Tolerance::new(tolerance).map_err(|e| e.to_string())?,
        },
        ..ConflictConfig::default()
    };
    let (seconds, cpu, r) = timed(|| report(&data, &config));
    let r = r?;
    let all_pairs = (rows as f64) * (rows as f64 - 1.0) / 2.0;
    let bounds: Vec<_> = r.dimensions.iter().map(|d| d.error_bound).collect();
    Ok(json!({
        "rows": rows,
        "states": n,
        "actions": ACTIONS,
        "sigma": sigma,
        "tolerance": tolerance,
        "seconds": seconds,
        "cpu_seconds": cpu,
        "evaluated_pairs": r.evaluated_pairs,
        "evaluated_fraction": r.evaluated_pairs as f64 / all_pairs,
        "error_bound": bounds,
    }))
}

pub fn run(options: &Options) -> Result<Value, String> {
    let (compare, exact_rows, pruned_rows) = if options.quick {
        (2_000, 10_000, 50_000)
    } else {
        (20_000, 100_000, 1_000_000)
    };
    eprintln!("  tiled vs naive at M = {compare}");
    let comparison = tiled_vs_naive(compare)?;
    eprintln!("  exact at M = {exact_rows}");
    let exact = exact(exact_rows)?;
    eprintln!("  pruned at M = {pruned_rows}");
    let pruned = pruned(pruned_rows, 0.01, 1e-3)?;
    Ok(json!({
        "threads": rayon::current_num_threads(),
        "note": "wall times on a machine shared with other builds: expect noise; cpu_seconds \
                 / threads estimates the wall time on an idle machine",
        "load_average": std::fs::read_to_string("/proc/loadavg").ok(),
        "tiled_vs_naive": comparison,
        "exact": exact,
        "pruned": pruned,
    }))
}
