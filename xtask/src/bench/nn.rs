//! `bench nn`: the small-network engine at the sizes Concord trains.
//!
//! Four figures, on seeded synthetic regression data (`y = sin(3 x0) + x1^2` on
//! `[-1, 1]^2`):
//! - training throughput (samples x epochs per second) of a 2x64 leaky-relu MLP on 2-D
//!   inputs, batch 64, at N = 2,000 and N = 20,000;
//! - the matrix kernels of one 64 -> 64 dense layer at batch 64 (forward `X W^T`, weight
//!   gradient `G^T X`, input gradient `G W`): faer with `Par::Seq`, as the engine runs
//!   them, against hand-written loops in the shapes the compiler vectorises best;
//! - wall time of a full two-stage split-network fit (500 + 500 epochs) on 2,000 points;
//! - an ensemble of 4 members trained on 1 rayon thread and on 2: the speed-up, and
//!   whether both give bitwise the same predictions.
//!
//! `--quick` shrinks epochs and repetitions so the whole run takes seconds.

use std::time::Instant;

use concord_data::Matrix;
use concord_data::progress::Silent;
use concord_nn::{
    Activation, Architecture, Init, Network, Table, TrainConfig, Trainer, seeded_rng,
};
use concord_uncertainty::{
    Ensemble, EnsembleConfig, SplitConfig, SplitNetwork, Training, UncertaintyEstimator,
};
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use rand::RngExt;
use serde_json::{Value, json};

use super::{Options, best_of};

/// CPU time of the calling thread so far (Linux `schedstat`, nanoseconds), if available.
/// The machine is shared: CPU time shows the work done where wall time shows the queue.
fn thread_cpu_seconds() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// Wall and calling-thread CPU seconds of `f`.
fn timed<T>(f: impl FnOnce() -> T) -> (f64, Option<f64>, T) {
    let (cpu, start) = (thread_cpu_seconds(), Instant::now());
    let out = f();
    let cpu = thread_cpu_seconds().zip(cpu).map(|(b, a)| b - a);
    (start.elapsed().as_secs_f64(), cpu, out)
}

/// `n` rows of 2-D inputs and 1-D targets, row-major.
fn data(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = seeded_rng(seed, 0);
    let x: Vec<f64> = (0..2 * n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let y = x
        .chunks(2)
        .map(|p| (3.0 * p[0]).sin() + p[1] * p[1])
        .collect();
    (x, y)
}

fn table(values: &[f64], cols: usize) -> Result<Table<f32>, String> {
    let data = values.iter().map(|&v| v as f32).collect();
    Table::new(values.len() / cols, cols, data).map_err(|e| e.to_string())
}

fn matrix(values: Vec<f64>, cols: usize) -> Result<Matrix, String> {
    Matrix::new(values.len() / cols, cols, values).map_err(|e| e.to_string())
}

/// Samples x epochs per second of one `Trainer::fit` call on `n` rows.
fn throughput(n: usize, epochs: usize, repeats: usize) -> Result<Value, String> {
    let (x, y) = data(n, 1);
    let (x, y) = (table(&x, 2)?, table(&y, 1)?);
    let arch = Architecture::mlp(2, &[64, 64], Activation::LeakyRelu, 1);
    let (time, result) = best_of(repeats, || -> Result<_, String> {
        let mut net: Network<f32> =
            Network::new(arch.clone(), Init::KaimingUniform, &mut seeded_rng(2, 0))
                .map_err(|e| e.to_string())?;
        let mut trainer = Trainer::new(&net, TrainConfig::default(), seeded_rng(2, 1))
            .map_err(|e| e.to_string())?;
        let (_, cpu, report) = timed(|| trainer.fit(&mut net, &x, &y, epochs, &Silent));
        Ok((cpu, report.map_err(|e| e.to_string())?.train_loss))
    });
    let (cpu, loss) = result?;
    let samples = (n * epochs) as f64;
    Ok(json!({
        "rows": n,
        "epochs": epochs,
        "seconds": time.as_secs_f64(),
        "samples_epochs_per_second": samples / time.as_secs_f64(),
        "samples_epochs_per_cpu_second": cpu.map(|c| samples / c),
        "final_train_loss": loss,
    }))
}

/// `z = x w^T` with `x: rows x k`, `w: m x k`: row-by-row dot products with eight
/// independent accumulators, so the compiler can vectorise the reduction.
fn hand_forward(x: &[f32], w: &[f32], z: &mut [f32], k: usize, m: usize) {
    for (xr, zr) in x.chunks_exact(k).zip(z.chunks_exact_mut(m)) {
        for (wr, zv) in w.chunks_exact(k).zip(zr.iter_mut()) {
            let mut acc = [0.0f32; 8];
            let (xc, wc) = (xr.chunks_exact(8), wr.chunks_exact(8));
            let tail: f32 = xc
                .remainder()
                .iter()
                .zip(wc.remainder())
                .map(|(a, b)| a * b)
                .sum();
            for (a, b) in xc.zip(wc) {
                for l in 0..8 {
                    acc[l] += a[l] * b[l];
                }
            }
            *zv = acc.iter().sum::<f32>() + tail;
        }
    }
}

/// `out (+)= a^T b` for `a: rows x m`, `b: rows x k` (`out: m x k`), as axpy rows.
fn hand_at_b(a: &[f32], b: &[f32], out: &mut [f32], m: usize, k: usize) {
    out.fill(0.0);
    for (ar, br) in a.chunks_exact(m).zip(b.chunks_exact(k)) {
        for (&s, or) in ar.iter().zip(out.chunks_exact_mut(k)) {
            for (o, &v) in or.iter_mut().zip(br) {
                *o += s * v;
            }
        }
    }
}

/// `out = a b` for `a: rows x m`, `b: m x k`, as axpy rows.
fn hand_ab(a: &[f32], b: &[f32], out: &mut [f32], m: usize, k: usize) {
    out.fill(0.0);
    for (ar, or) in a.chunks_exact(m).zip(out.chunks_exact_mut(k)) {
        for (&s, br) in ar.iter().zip(b.chunks_exact(k)) {
            for (o, &v) in or.iter_mut().zip(br) {
                *o += s * v;
            }
        }
    }
}

fn view(data: &[f32], rows: usize, cols: usize) -> MatRef<'_, f32> {
    MatRef::from_row_major_slice(data, rows, cols)
}

fn view_mut(data: &mut [f32], rows: usize, cols: usize) -> MatMut<'_, f32> {
    MatMut::from_row_major_slice_mut(data, rows, cols)
}

/// The three products of one dense layer's training step, faer against hand-written.
fn kernels(repeats: usize) -> Value {
    let (rows, k, m) = (64, 64, 64);
    let mut rng = seeded_rng(3, 0);
    let mut values =
        |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-1.0..1.0)).collect() };
    let (x, w, g) = (values(rows * k), values(m * k), values(rows * m));
    let (mut z, mut dw, mut dx) = (vec![0.0; rows * m], vec![0.0; m * k], vec![0.0; rows * k]);
    let inner = 2000;
    let (faer_time, ()) = best_of(repeats, || {
        for _ in 0..inner {
            matmul(
                view_mut(&mut z, rows, m),
                Accum::Replace,
                view(&x, rows, k),
                view(&w, m, k).transpose(),
                1.0,
                Par::Seq,
            );
            matmul(
                view_mut(&mut dw, m, k),
                Accum::Replace,
                view(&g, rows, m).transpose(),
                view(&x, rows, k),
                1.0,
                Par::Seq,
            );
            matmul(
                view_mut(&mut dx, rows, k),
                Accum::Replace,
                view(&g, rows, m),
                view(&w, m, k),
                1.0,
                Par::Seq,
            );
        }
    });
    let faer_out = (z.clone(), dw.clone(), dx.clone());
    let (hand_time, ()) = best_of(repeats, || {
        for _ in 0..inner {
            hand_forward(&x, &w, &mut z, k, m);
            hand_at_b(&g, &x, &mut dw, m, k);
            hand_ab(&g, &w, &mut dx, m, k);
        }
    });
    let max_diff = [(&faer_out.0, &z), (&faer_out.1, &dw), (&faer_out.2, &dx)]
        .iter()
        .flat_map(|(a, b)| a.iter().zip(b.iter()).map(|(p, q)| (p - q).abs()))
        .fold(0.0f32, f32::max);
    let per_step = |t: std::time::Duration| t.as_secs_f64() * 1e6 / f64::from(inner);
    json!({
        "shape": "batch 64, 64 -> 64 layer: X W^T, G^T X, G W",
        "faer_microseconds_per_layer_step": per_step(faer_time),
        "hand_written_microseconds_per_layer_step": per_step(hand_time),
        "hand_over_faer_time": hand_time.as_secs_f64() / faer_time.as_secs_f64(),
        "max_abs_difference": max_diff,
    })
}

/// One full two-stage split-network fit on `n` points, `epochs` per stage.
fn split_fit(n: usize, epochs: usize) -> Result<Value, String> {
    let (x, y) = data(n, 4);
    let (x, y) = (matrix(x, 2)?, matrix(y, 1)?);
    let training = Training {
        epochs,
        min_steps: 0,
        ..Training::default()
    };
    let mut split = SplitNetwork::new(SplitConfig {
        training,
        ..SplitConfig::default()
    });
    let (seconds, cpu_seconds, fitted) = timed(|| split.fit(&x, &y, &Silent));
    fitted.map_err(|e| e.to_string())?;
    let variance = split.predict(&x).map_err(|e| e.to_string())?.variance;
    let mean_variance = variance.as_slice().iter().sum::<f64>() / n as f64;
    Ok(json!({
        "rows": n,
        "epochs_per_stage": epochs,
        "hidden": [64, 64],
        "seconds": seconds,
        "cpu_seconds": cpu_seconds,
        "mean_predicted_variance": mean_variance,
    }))
}

/// An ensemble fitted inside a rayon pool of `threads` threads: wall time and predictions.
fn ensemble_fit(
    threads: usize,
    x: &Matrix,
    y: &Matrix,
    epochs: usize,
) -> Result<(f64, Matrix), String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| e.to_string())?;
    let mut ensemble = Ensemble::new(EnsembleConfig {
        members: 4,
        training: Training {
            epochs,
            min_steps: 0,
            ..Training::default()
        },
        ..EnsembleConfig::default()
    });
    let start = Instant::now();
    pool.install(|| ensemble.fit(x, y, &Silent))
        .map_err(|e| e.to_string())?;
    let seconds = start.elapsed().as_secs_f64();
    let prediction = ensemble.predict(x).map_err(|e| e.to_string())?;
    Ok((seconds, prediction.variance))
}

fn ensemble_speedup(n: usize, epochs: usize) -> Result<Value, String> {
    let (x, y) = data(n, 5);
    let (x, y) = (matrix(x, 2)?, matrix(y, 1)?);
    let (sequential, var_1) = ensemble_fit(1, &x, &y, epochs)?;
    let (parallel, var_2) = ensemble_fit(2, &x, &y, epochs)?;
    Ok(json!({
        "members": 4,
        "rows": n,
        "epochs": epochs,
        "one_thread_seconds": sequential,
        "two_threads_seconds": parallel,
        "speedup": sequential / parallel,
        "identical_predictions": var_1 == var_2,
    }))
}

pub fn run(options: &Options) -> Result<Value, String> {
    let (quick, repeats) = (options.quick, if options.quick { 1 } else { 3 });
    let epochs = |full: usize, short: usize| if quick { short } else { full };
    // Other processes' demand for the 2 cores: a parallel speed-up needs an idle core.
    let load_average = std::fs::read_to_string("/proc/loadavg").ok().and_then(|t| {
        t.split_whitespace()
            .next()
            .and_then(|v| v.parse::<f64>().ok())
    });
    Ok(json!({
        "machine_note": "shared by several engineers, 2 cores: absolute times are noisy",
        "load_average_at_start": load_average,
        "throughput": [
            throughput(2_000, epochs(50, 5), repeats)?,
            throughput(20_000, epochs(10, 1), repeats)?,
        ],
        "kernels": kernels(repeats),
        "split_fit": split_fit(2_000, epochs(500, 20))?,
        "ensemble": ensemble_speedup(2_000, epochs(50, 5))?,
    }))
}
