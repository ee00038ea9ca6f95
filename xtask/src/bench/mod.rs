//! The benchmark registry and the helpers every benchmark shares.

mod cluster;
mod conflict;
mod data;
mod nn;
mod options;
mod pipeline;

use std::path::Path;
use std::time::{Duration, Instant};

use serde_json::Value;

/// A benchmark: its name and the function that runs it and returns its figures as JSON.
struct Bench {
    name: &'static str,
    about: &'static str,
    run: fn(&Options) -> Result<Value, String>,
}

/// What every benchmark receives.
pub struct Options {
    /// Smaller sizes for a smoke run.
    pub quick: bool,
    /// Only these cases, for benchmarks that have named cases (`pipeline`); empty: all.
    pub cases: Vec<String>,
}

const BENCHES: &[Bench] = &[
    Bench {
        name: "data",
        about: "streaming CSV read of 1,000,000 x 8 values: time and peak memory",
        run: data::run,
    },
    Bench {
        name: "conflict",
        about: "CVA: tiled vs naive at M=20,000; exact at 100,000 x 8; pruned at 1,000,000 x 4",
        run: conflict::run,
    },
    Bench {
        name: "cluster",
        about: "DBSCAN at 100,000 / 1,000,000 2-D points, mean NN of 1,000,000 3-D, KDE, vs kiddo",
        run: cluster::run,
    },
    Bench {
        name: "nn",
        about: "network training throughput, faer vs hand-written kernels, split-net fit, ensemble speed-up",
        run: nn::run,
    },
    Bench {
        name: "options",
        about: "Option Class step: single run on 2,000 / 20,000 rows, one iterative pass on 2,000",
        run: options::run,
    },
    Bench {
        name: "pipeline",
        about: "the whole default `clean` at 1k/30k/300k x 9/7, 300k x 38/24, 3M x 7/7 and one iterative pass: time and peak memory per stage",
        run: pipeline::run,
    },
];

/// Runs the named benchmarks (all when `names` is empty) and writes `out/<name>.json`.
pub fn run(names: &[String], out: &Path, options: Options, list: bool) -> Result<(), String> {
    if list {
        for b in BENCHES {
            println!("{:<12} {}", b.name, b.about);
        }
        return Ok(());
    }
    let selected = crate::select(BENCHES, names, |b| b.name, "benchmark")?;
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    for b in selected {
        eprintln!("bench {}: {}", b.name, b.about);
        let figures = (b.run)(&options)?;
        let path = out.join(format!("{}.json", b.name));
        let text = serde_json::to_string_pretty(&figures).map_err(|e| e.to_string())?;
        std::fs::write(&path, format!("{text}\n"))
            .map_err(|e| format!("{}: {e}", path.display()))?;
        println!("{text}");
        eprintln!("bench {}: wrote {}", b.name, path.display());
    }
    Ok(())
}

/// Runs `f` `repeats` times and returns the fastest wall time with the last result.
pub fn best_of<T>(repeats: usize, mut f: impl FnMut() -> T) -> (Duration, T) {
    let mut best = Duration::MAX;
    let mut last = None;
    for _ in 0..repeats.max(1) {
        // Drop the previous result first, so memory measurements see one result at a time.
        drop(last.take());
        let start = Instant::now();
        let out = f();
        best = best.min(start.elapsed());
        last = Some(out);
    }
    // `repeats.max(1)` iterations ran, so `last` is set.
    (best, last.expect("at least one repeat"))
}

/// Peak resident memory of this process so far, in bytes (Linux `VmHWM`), if available.
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}
