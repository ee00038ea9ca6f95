//! `cargo xtask fuzz`: a mutation fuzzer for every dataset reader.
//!
//! No nightly `cargo fuzz` here (CI runs stable), so this is a plain, seeded mutation
//! fuzzer: per reader (CSV, JSON, NPY, NPZ) it starts from the repository's fixtures of that
//! format (`fixtures/*`, `fixtures/bad/*`, `fixtures/fuzz/*`), applies 1-4 random mutations
//! (bit flips, interesting bytes and numbers, insertions, deletions, duplicated or spliced
//! ranges, truncation; for `.npz` also mutations of a member's `.npy` bytes inside a
//! re-written archive), writes the result to a temporary file and reads it with
//! `concord_data::io::read` under a 32 MiB memory limit (so claims of more are refused
//! before decompressing or allocating).
//!
//! Every input must come back as `Ok` or `Err`: a panic is a **crash**, a read that takes
//! longer than [`HANG`] a **hang** (one still running after [`STALL`] ends the run); all are
//! saved to `OUT/crashes/` (copy them to
//! `fixtures/fuzz/`, where `crates/concord-data/tests/random_bytes.rs` keeps them as
//! regression tests). A run writes `OUT/fuzz.json` (runs, crashes, hangs, the slowest input
//! per reader) and fails when anything crashed or hung. The same seed and run count give the
//! same inputs.

use std::io::{Read, Write};
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use concord_data::io::{Limits, ReadOptions};
use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};
use serde::Serialize;

/// A read slower than this counts as a hang.
pub const HANG: Duration = Duration::from_secs(5);

/// The readers, by file extension.
pub const READERS: [&str; 5] = ["csv", "json", "npy", "npz", "hdf5"];

/// What one reader's run found.
#[derive(Debug, Serialize)]
pub struct ReaderRun {
    /// The reader (its extension).
    pub reader: String,
    /// Seed files it started from.
    pub seeds: usize,
    /// Inputs read.
    pub runs: u64,
    /// Inputs that were read as a dataset (the rest were errors).
    pub accepted: u64,
    /// Inputs that panicked.
    pub crashes: u64,
    /// Inputs slower than the hang limit.
    pub hangs: u64,
    /// The slowest input's time, in milliseconds.
    pub slowest_ms: f64,
    /// Seconds spent.
    pub seconds: f64,
    /// Where crashing or hanging inputs were saved.
    pub saved: Vec<String>,
}

/// How long to fuzz each reader, and with which seed.
#[derive(Clone, Debug)]
pub struct Budget {
    /// Wall time per reader.
    pub per_reader: Duration,
    /// At most this many inputs per reader (for a fixed-size run).
    pub max_runs: u64,
    /// Seed of the mutation RNG (reader `i` uses stream `i`).
    pub seed: u64,
}

/// Runs the fuzzer for `readers` (all when empty) and writes `out/fuzz.json`.
pub fn run(readers: &[String], out: &Path, budget: &Budget, root: &Path) -> Result<(), String> {
    let chosen = crate::select(&READERS, readers, |r| r, "reader")?;
    std::fs::create_dir_all(out.join("crashes")).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut results = Vec::new();
    for (i, reader) in chosen.into_iter().enumerate() {
        let seeds = seed_files(root, reader)?;
        let result = fuzz_reader(reader, &seeds, budget, i as u64, &out.join("crashes"))?;
        println!(
            "fuzz {:>4}: {:>8} runs in {:.1} s, {} accepted, {} crashes, {} hangs, slowest {:.1} ms",
            result.reader,
            result.runs,
            result.seconds,
            result.accepted,
            result.crashes,
            result.hangs,
            result.slowest_ms
        );
        results.push(result);
    }
    let text = serde_json::to_string_pretty(&results).map_err(|e| e.to_string())? + "\n";
    let report = out.join("fuzz.json");
    concord_data::io::write_with(&report, |w| w.write_all(text.as_bytes()))
        .map_err(|e| e.to_string())?;
    println!("wrote {}", report.display());
    let bad: u64 = results.iter().map(|r| r.crashes + r.hangs).sum();
    if bad > 0 {
        return Err(format!(
            "{bad} crashing or hanging input(s), saved under {}",
            out.join("crashes").display()
        ));
    }
    Ok(())
}

/// The fixtures of one format: every file with that extension in `fixtures/`,
/// `fixtures/bad/` and `fixtures/fuzz/`.
pub fn seed_files(root: &Path, ext: &str) -> Result<Vec<Vec<u8>>, String> {
    let mut seeds = Vec::new();
    for dir in ["fixtures", "fixtures/bad", "fixtures/fuzz"] {
        let Ok(entries) = std::fs::read_dir(root.join(dir)) else {
            continue;
        };
        let mut paths: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == ext))
            .collect();
        paths.sort();
        for path in paths {
            // Only small seeds: mutations of a large file spend the budget on reading it.
            let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            if bytes.len() <= 256 << 10 {
                seeds.push(bytes);
            }
        }
    }
    if seeds.is_empty() {
        seeds.push(Vec::new());
    }
    Ok(seeds)
}

fn fuzz_reader(
    reader: &str,
    seeds: &[Vec<u8>],
    budget: &Budget,
    stream: u64,
    crashes: &Path,
) -> Result<ReaderRun, String> {
    let mut rng = ChaCha8Rng::seed_from_u64(budget.seed);
    rng.set_stream(stream);
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let path = dir.path().join(format!("input.{reader}"));
    let options = ReadOptions {
        limits: Limits {
            max_memory: 32 << 20,
        },
        ..ReadOptions::default()
    };
    let mut result = ReaderRun {
        reader: reader.to_owned(),
        seeds: seeds.len(),
        runs: 0,
        accepted: 0,
        crashes: 0,
        hangs: 0,
        slowest_ms: 0.0,
        seconds: 0.0,
        saved: Vec::new(),
    };
    let watchdog = Watchdog::start(&path, crashes, reader);
    let quiet_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let started = Instant::now();
    while started.elapsed() < budget.per_reader && result.runs < budget.max_runs {
        let seed = &seeds[rng.random_range(0..seeds.len())];
        let input = if reader == "npz" && rng.random_bool(0.5) {
            mutate_npz_member(seed, seeds, &mut rng)
                .unwrap_or_else(|| mutate(seed, seeds, &mut rng))
        } else {
            mutate(seed, seeds, &mut rng)
        };
        std::fs::write(&path, &input).map_err(|e| e.to_string())?;
        let t = Instant::now();
        watchdog.reading(true);
        let outcome =
            std::panic::catch_unwind(AssertUnwindSafe(|| concord_data::io::read(&path, &options)));
        watchdog.reading(false);
        let took = t.elapsed();
        result.runs += 1;
        result.slowest_ms = result.slowest_ms.max(took.as_secs_f64() * 1e3);
        if matches!(outcome, Ok(Ok(_))) {
            result.accepted += 1;
        }
        let kind = match outcome {
            Err(_) => Some("crash"),
            Ok(_) if took > HANG => Some("hang"),
            Ok(_) => None,
        };
        if let Some(kind) = kind {
            if kind == "hang" {
                result.hangs += 1;
            } else {
                result.crashes += 1;
            }
            let name = format!("{kind}-{reader}-{}.{reader}", result.runs);
            let saved = crashes.join(name);
            std::fs::write(&saved, &input).map_err(|e| e.to_string())?;
            result.saved.push(saved.display().to_string());
        }
    }
    std::panic::set_hook(quiet_hook);
    result.seconds = started.elapsed().as_secs_f64();
    Ok(result)
}

/// A read still running after this long stops the whole run (a read cannot be
/// interrupted): the input is saved first.
const STALL: Duration = Duration::from_secs(30);

/// Watches the current read from another thread; see [`STALL`].
struct Watchdog {
    state: std::sync::Arc<std::sync::Mutex<Option<Instant>>>,
}

impl Watchdog {
    fn start(input: &Path, crashes: &Path, reader: &str) -> Self {
        let state = std::sync::Arc::new(std::sync::Mutex::new(None::<Instant>));
        let watched = std::sync::Arc::clone(&state);
        let (input, saved) = (
            input.to_path_buf(),
            crashes.join(format!("hang-{reader}-stalled.{reader}")),
        );
        std::thread::spawn(move || {
            loop {
                std::thread::sleep(Duration::from_millis(500));
                let since = *watched.lock().unwrap_or_else(|e| e.into_inner());
                if since.is_some_and(|t| t.elapsed() > STALL) {
                    let _ = std::fs::copy(&input, &saved);
                    eprintln!(
                        "xtask: a read has run for {} s; input saved as {}",
                        STALL.as_secs(),
                        saved.display()
                    );
                    std::process::exit(1);
                }
            }
        });
        Self { state }
    }

    fn reading(&self, now: bool) {
        *self.state.lock().unwrap_or_else(|e| e.into_inner()) = now.then(Instant::now);
    }
}

/// Bytes that often sit on a parser's edge.
const BYTES: &[u8] = b"\0\xff\x7f\x80\"',;\n\r\t -+.eE0019{}[]():\\";

/// Numbers that often sit on a parser's edge, written where a number was.
const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "1e308",
    "-1.7976931348623157e308",
    "1e-320",
    "NaN",
    "inf",
    "4294967295",
    "4294967296",
    "18446744073709551616",
    "-1",
    "0.5",
    "",
    "99999999999999999999999999",
];

/// 1-4 random edits of `seed`.
pub fn mutate(seed: &[u8], others: &[Vec<u8>], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut data = seed.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        edit(&mut data, others, rng);
    }
    data
}

fn edit(data: &mut Vec<u8>, others: &[Vec<u8>], rng: &mut ChaCha8Rng) {
    let len = data.len();
    let pos = |rng: &mut ChaCha8Rng| {
        if len == 0 {
            0
        } else {
            rng.random_range(0..len)
        }
    };
    match rng.random_range(0..9) {
        0 if len > 0 => {
            let i = pos(rng);
            data[i] ^= 1 << rng.random_range(0..8);
        }
        1 if len > 0 => {
            let i = pos(rng);
            data[i] = BYTES[rng.random_range(0..BYTES.len())];
        }
        2 => {
            let i = pos(rng);
            let n = rng.random_range(1..=8);
            let bytes: Vec<u8> = (0..n).map(|_| rng.random::<u8>()).collect();
            data.splice(i..i, bytes);
        }
        3 if len > 0 => {
            let i = pos(rng);
            let end = (i + rng.random_range(1..=64)).min(len);
            data.drain(i..end);
        }
        4 if len > 0 => {
            let i = pos(rng);
            let end = (i + rng.random_range(1..=256)).min(len);
            let chunk = data[i..end].to_vec();
            let at = pos(rng);
            data.splice(at..at, chunk);
        }
        5 if len > 0 => data.truncate(pos(rng)),
        6 => {
            let other = &others[rng.random_range(0..others.len())];
            let cut = pos(rng).min(data.len());
            let from = if other.is_empty() {
                0
            } else {
                rng.random_range(0..other.len())
            };
            data.truncate(cut);
            data.extend_from_slice(&other[from..]);
        }
        7 => replace_number(data, rng),
        _ => {
            let i = pos(rng);
            let b = BYTES[rng.random_range(0..BYTES.len())];
            data.splice(i..i, std::iter::repeat_n(b, rng.random_range(1..=300)));
        }
    }
}

/// Replaces one run of digits with an edge-case number.
fn replace_number(data: &mut Vec<u8>, rng: &mut ChaCha8Rng) {
    let digits: Vec<usize> = (0..data.len())
        .filter(|&i| data[i].is_ascii_digit())
        .collect();
    if digits.is_empty() {
        return;
    }
    let start = digits[rng.random_range(0..digits.len())];
    let mut end = start;
    while end < data.len() && (data[end].is_ascii_digit() || data[end] == b'.') {
        end += 1;
    }
    let number = NUMBERS[rng.random_range(0..NUMBERS.len())];
    data.splice(start..end, number.bytes());
}

/// Re-writes an `.npz` archive with one member's bytes mutated, so that mutations reach
/// the `.npy` reader behind the zip layer; `None` when `seed` is not a readable archive.
fn mutate_npz_member(seed: &[u8], others: &[Vec<u8>], rng: &mut ChaCha8Rng) -> Option<Vec<u8>> {
    let mut archive = zip::ZipArchive::new(std::io::Cursor::new(seed)).ok()?;
    let mut members = Vec::new();
    for i in 0..archive.len() {
        let mut file = archive.by_index(i).ok()?;
        let mut bytes = Vec::new();
        file.by_ref().take(1 << 20).read_to_end(&mut bytes).ok()?;
        members.push((file.name().to_owned(), bytes));
    }
    if members.is_empty() {
        return None;
    }
    let k = rng.random_range(0..members.len());
    members[k].1 = mutate(&members[k].1, others, rng);
    let mut out = std::io::Cursor::new(Vec::new());
    {
        let mut writer = zip::ZipWriter::new(&mut out);
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated);
        for (name, bytes) in &members {
            writer.start_file(name.as_str(), options).ok()?;
            writer.write_all(bytes).ok()?;
        }
        writer.finish().ok()?;
    }
    Some(out.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The short fuzz run of CI: every reader for a fixed number of inputs (so the test
    /// does the same work on any machine), no crash and no hang.
    #[test]
    fn every_reader_survives_a_short_fuzz_run() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let out = tempfile::tempdir().unwrap();
        let budget = Budget {
            per_reader: Duration::from_secs(60),
            max_runs: 400,
            seed: 17,
        };
        run(&[], out.path(), &budget, &root).unwrap();
        let report = std::fs::read_to_string(out.path().join("fuzz.json")).unwrap();
        let runs: Vec<serde_json::Value> = serde_json::from_str(&report).unwrap();
        assert_eq!(runs.len(), READERS.len());
        for r in &runs {
            assert!(r["seeds"].as_u64().unwrap() > 1, "{r}");
        }
    }

    #[test]
    fn mutations_are_seeded() {
        let seeds = vec![b"a,b\n1,2\n".to_vec()];
        let run = |s| {
            let mut rng = ChaCha8Rng::seed_from_u64(s);
            (0..20)
                .map(|_| mutate(&seeds[0], &seeds, &mut rng))
                .collect::<Vec<_>>()
        };
        assert_eq!(run(1), run(1));
        assert_ne!(run(1), run(2));
    }
}
