//! `bench pipeline`: the whole default `concord clean` at real dataset sizes, stage by stage.
//!
//! Each case generates seeded reaching demonstrations (see [`reaching`]), writes them as CSV,
//! and then runs exactly what `concord clean IN -o OUT` runs with its defaults: read the CSV,
//! [`option_classes`] with `OptionClassConfig::default()`, the before/after metric
//! ([`correction_outcome`] with the CLI's default rule), and the three output files. Every
//! stage records its wall time and the process' peak resident memory (`VmHWM` of
//! `/proc/self/status`) when it ends; the peak is reset (`/proc/self/clear_refs`, `5`)
//! before each case, so a case's peak is its own. The detector's training is timed apart
//! from the rest of `option_classes` through the progress events it reports.
//!
//! Cases (rows x state dims / action dims, 150-frame episodes): 1k, 30k and 300k x 9/7 (a
//! robomimic-like arm), 300k x 38/24 (DexMimicGen-like) and 3M x 7/7; plus one iterative pass
//! after a new 150-frame episode joins 30k x 9/7, and `30k-whole-epochs`: 30k x 9/7 with
//! the detector's schedule before its step caps (the "today" figure of the issue), measured
//! in the same run; and `30k-per-episode-scenes` (recorded, not judged): 30k x 9/7 where
//! every episode has its own scene, so no two episodes meet in the full state (see
//! [`Scenes`]). `--quick` runs 1k and 5k only. `--case NAME` (repeatable) runs only the named
//! cases: `30k-whole-epochs`, `1k`, `30k`, `300k`, `30k-38x24`, `100k-38x24`, `300k-38x24`,
//! `3M`, `iterative`, `30k-per-episode-scenes`. `30k-38x24` and `100k-38x24` (recorded, not
//! judged) show how the 38-D pass grows with rows.
//!
//! Each target of issue 16 is written beside its case with `pass: true/false`; the bars are
//! fixed here, before measuring, and never adjusted to the result.
//!
//! The Python peer (`python/peer.py` beside this file: a numpy CVA over the same rows'
//! kernel-weight neighbourhoods and scikit-learn DBSCAN) runs on the same CSV in the same
//! run when `CONCORD_BENCH_PYTHON` names an interpreter with numpy and scikit-learn (the
//! bench never installs anything); otherwise the JSON says why it was skipped.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use concord_cluster::{dbscan, mean_nn_distance};
use concord_conflict::{ConflictConfig, conflict_report};
use concord_data::io::{ReadOptions, write_with};
use concord_data::progress::Progress;
use concord_data::{ActionSpace, Dataset, Matrix, Normaliser};
use concord_options::{
    Detector, IterativeCleaner, OptionClassConfig, PairRule, correction_outcome, option_classes,
};
use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};
use rand_distr::{Distribution, Normal};
use serde_json::{Value, json};

use super::{Options, peak_rss_bytes};

/// Rows of the CVA and DBSCAN the Python peer and Concord both time (`python/peer.py` has
/// the same numbers).
const PEER_CVA_ROWS: usize = 10_000;
const PEER_DBSCAN_ROWS: usize = 300_000;

/// Frames of every generated episode.
const FRAMES: usize = 150;

/// Within this distance of its target a demonstrator's `(q0, q1)` speed falls in proportion.
const SETTLE: f64 = 0.15;

/// One benchmark case and the bars it is judged by (issue 16's targets).
struct Case {
    name: &'static str,
    rows: usize,
    state_dim: usize,
    action_dim: usize,
    /// Wall-time bar of the whole `clean`, seconds (`None`: recorded, not judged).
    max_seconds: Option<f64>,
    /// Peak-memory bar, bytes.
    max_peak_bytes: Option<u64>,
    /// Train the detector in whole epochs at any size (the schedule before the step caps:
    /// what `concord clean` did when issue 16 was filed), for the before/after comparison.
    whole_epochs: bool,
    /// Where the episodes' scenes come from.
    scenes: Scenes,
}

/// The scenes of every judged case: fixed before measuring (four layouts, 50 episodes each
/// at 30k rows).
const LAYOUTS: Scenes = Scenes::Layouts(4);

const GIB: u64 = 1 << 30;

/// A case measured and written down but judged by no bar (the shared layouts, the default
/// schedule); a judged case sets its bars over it.
const fn recorded(name: &'static str, rows: usize, state_dim: usize, action_dim: usize) -> Case {
    Case {
        name,
        rows,
        state_dim,
        action_dim,
        max_seconds: None,
        max_peak_bytes: None,
        whole_epochs: false,
        scenes: LAYOUTS,
    }
}

const CASES: &[Case] = &[
    Case {
        whole_epochs: true,
        ..recorded("30k-whole-epochs", 30_000, 9, 7)
    },
    recorded("1k", 1_000, 9, 7),
    Case {
        max_seconds: Some(10.0),
        ..recorded("30k", 30_000, 9, 7)
    },
    Case {
        scenes: Scenes::PerEpisode,
        ..recorded("30k-per-episode-scenes", 30_000, 9, 7)
    },
    Case {
        max_seconds: Some(120.0),
        max_peak_bytes: Some(4 * GIB),
        ..recorded("300k", 300_000, 9, 7)
    },
    // Recorded, not judged: how the 38-D pass grows with rows, for the 300k case's bar.
    recorded("30k-38x24", 30_000, 38, 24),
    recorded("100k-38x24", 100_000, 38, 24),
    Case {
        max_seconds: Some(300.0),
        ..recorded("300k-38x24", 300_000, 38, 24)
    },
    Case {
        max_seconds: Some(1800.0),
        ..recorded("3M", 3_000_000, 7, 7)
    },
];

const QUICK_CASES: &[Case] = &[recorded("1k", 1_000, 9, 7), recorded("5k", 5_000, 9, 7)];

/// The iterative target: one pass after a 150-frame episode joins this many rows, under 1 s.
const ITERATIVE_ROWS: usize = 30_000;
const ITERATIVE_MAX_SECONDS: f64 = 1.0;

pub fn run(options: &Options) -> Result<Value, String> {
    let dir = std::env::temp_dir().join(format!("concord-bench-pipeline-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let result = run_in(options, &dir);
    // Best effort: the directory only holds generated files.
    let _ = std::fs::remove_dir_all(&dir);
    result
}

fn run_in(options: &Options, dir: &Path) -> Result<Value, String> {
    let wanted = |name: &str| options.cases.is_empty() || options.cases.iter().any(|c| c == name);
    let all = if options.quick { QUICK_CASES } else { CASES };
    let mut cases = Vec::new();
    for case in all.iter().filter(|c| wanted(c.name)) {
        eprintln!(
            "  case {}: {} rows x {}/{}",
            case.name, case.rows, case.state_dim, case.action_dim
        );
        let figures = run_case(case, dir)?;
        eprintln!("  case {}: {}", case.name, figures);
        cases.push(figures);
    }
    let iterative = if !options.quick && wanted("iterative") {
        let figures = iterative_pass()?;
        eprintln!("  iterative: {figures}");
        Some(figures)
    } else {
        None
    };
    Ok(json!({
        "command": format!(
            "cargo xtask bench pipeline{}{}",
            if options.quick { " --quick" } else { "" },
            options.cases.iter().map(|c| format!(" --case {c}")).collect::<String>()
        ),
        "build": if cfg!(debug_assertions) { "debug" } else { "release" },
        "threads": rayon::current_num_threads(),
        "load_average_at_start": load_average(),
        "config": "OptionClassConfig::default() (what `concord clean` runs without options)",
        "generator": "reaching demonstrations: 150-frame episodes, half pass an obstacle on the left, half on the right (seeded ChaCha8); scenes per case",
        "peak_rss": "VmHWM of /proc/self/status at the end of each stage, reset before each case",
        "cases": cases,
        "iterative": iterative,
    }))
}

/// Where each episode's scene (the object's position and the arm's task pose) comes from.
#[derive(Clone, Copy, Debug)]
enum Scenes {
    /// A few fixed layouts, one drawn per episode, with small per-episode noise: as when
    /// demonstrations are recorded at one workstation, episodes of a layout share their
    /// situations, so the two sides meet in the full state.
    Layouts(usize),
    /// Every episode its own object position, start and goals (uniform): no two episodes
    /// share a situation in the full normalised state, only in the `(q0, q1)` plane.
    PerEpisode,
}

impl Scenes {
    fn describe(self) -> String {
        match self {
            Scenes::Layouts(k) => format!(
                "{k} scene layouts (object position and task pose), one per episode, per-episode noise 0.01"
            ),
            Scenes::PerEpisode => {
                "a scene of its own per episode (object, start and goals uniform)".to_owned()
            }
        }
    }
}

/// One scene: the object's 2-D position and the joints' goals.
struct Scene {
    object: [f64; 2],
    goal: Vec<f64>,
}

/// Seeded reaching demonstrations, `FRAMES` frames per episode, at least `rows` rows (cut
/// to exactly `rows`).
///
/// The first `action_dim` state coordinates are joint positions the actions move
/// (`q += 0.014 a`, actions clipped to `[-1, 1]`); the remaining `state_dim - action_dim`
/// are the episode's context (an object's 2-D position seen through a fixed random linear
/// map, plus sensor noise), so the data's intrinsic dimension stays low in a wide state, as
/// in real datasets. Every episode goes from `q0 ~ -0.8` to `q0 ~ +0.8` around an obstacle
/// at the origin of `(q0, q1)`: its demonstrator passes left or right (a coin per episode),
/// the conflict the pipeline must find; the other joints settle towards the scene's goals
/// (see [`Scenes`]).
fn reaching(
    seed: u64,
    rows: usize,
    state_dim: usize,
    action_dim: usize,
    scenes: Scenes,
) -> Dataset {
    assert!(action_dim >= 2 && state_dim >= action_dim);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let context_dim = state_dim - action_dim;
    let noise = Normal::new(0.0, 0.05).expect("valid normal");
    let sensor = Normal::new(0.0, 0.01).expect("valid normal");
    let map: Vec<[f64; 2]> = (0..context_dim)
        .map(|_| [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)])
        .collect();
    let layouts: Vec<Scene> = match scenes {
        Scenes::Layouts(k) => (0..k)
            .map(|_| Scene {
                object: [rng.random_range(-0.4..0.4), rng.random_range(-0.4..0.4)],
                goal: (0..action_dim)
                    .map(|_| rng.random_range(-0.6..0.6))
                    .collect(),
            })
            .collect(),
        Scenes::PerEpisode => Vec::new(),
    };
    let jitter = Normal::new(0.0, 0.01).expect("valid normal");
    let (mut states, mut actions) = (Vec::new(), Vec::new());
    let (mut trajectory, mut step) = (Vec::new(), Vec::new());
    let mut episode = 0u32;
    while trajectory.len() < rows {
        let side = if rng.random_range(0..2) == 0 {
            1.0
        } else {
            -1.0
        };
        let (object, mut q, goal) = match scenes {
            Scenes::PerEpisode => {
                let object = [rng.random_range(-0.4..0.4), rng.random_range(-0.4..0.4)];
                let q: Vec<f64> = (0..action_dim)
                    .map(|k| match k {
                        0 => -0.8 + noise.sample(&mut rng),
                        _ => rng.random_range(-0.3..0.3),
                    })
                    .collect();
                let goal: Vec<f64> = (0..action_dim)
                    .map(|_| rng.random_range(-0.3..0.3))
                    .collect();
                (object, q, goal)
            }
            Scenes::Layouts(_) => {
                let scene = &layouts[rng.random_range(0..layouts.len())];
                let q: Vec<f64> = (0..action_dim)
                    .map(|k| match k {
                        0 => -0.8 + noise.sample(&mut rng),
                        _ => jitter.sample(&mut rng),
                    })
                    .collect();
                let goal: Vec<f64> = scene
                    .goal
                    .iter()
                    .map(|g| g + jitter.sample(&mut rng))
                    .collect();
                (scene.object, q, goal)
            }
        };
        for t in 0..FRAMES.min(rows - trajectory.len()) {
            states.extend_from_slice(&q);
            states.extend(
                map.iter()
                    .map(|m| m[0] * object[0] + m[1] * object[1] + sensor.sample(&mut rng)),
            );
            // In the (q0, q1) plane: to the waypoint beside the obstacle, then to the goal.
            let target = if q[0] < 0.0 {
                [0.0, 0.55 * side]
            } else {
                [0.8, goal[1]]
            };
            let d = [target[0] - q[0], target[1] - q[1]];
            // Full speed until close, then in proportion to the distance: a demonstrator
            // settles at the goal instead of jittering across it at full speed.
            let norm = (d[0] * d[0] + d[1] * d[1]).sqrt().max(SETTLE);
            let mut a: Vec<f64> = (0..action_dim)
                .map(|k| match k {
                    0 | 1 => d[k] / norm,
                    _ => 3.0 * (goal[k] - q[k]),
                })
                .collect();
            for (ak, qk) in a.iter_mut().zip(q.iter_mut()) {
                *ak = (*ak + noise.sample(&mut rng)).clamp(-1.0, 1.0);
                *qk += 0.014 * *ak;
            }
            actions.extend_from_slice(&a);
            trajectory.push(episode);
            step.push(t as u32);
        }
        episode += 1;
    }
    let n = trajectory.len();
    let names = |prefix: &str, k: usize| (0..k).map(|i| format!("{prefix}{i}")).collect();
    Dataset::builder(
        Matrix::new(n, state_dim, states).expect("rows x state_dim values"),
        Matrix::new(n, action_dim, actions).expect("rows x action_dim values"),
    )
    .trajectory(trajectory)
    .step(step)
    .state_names(names("s", state_dim))
    .action_names(names("a_", action_dim))
    .action_space(ActionSpace::uniform_continuous(action_dim, -1.0, 1.0).expect("valid range"))
    .build()
    .expect("generated data is valid")
}

/// Stage timings of one run, with the peak memory at the end of each.
#[derive(Default)]
struct Stages {
    entries: Vec<Value>,
    last: Option<Instant>,
}

impl Stages {
    fn begin(&mut self) {
        self.last = Some(Instant::now());
    }

    /// Closes the stage that began at the last `begin`/`end`; returns its time.
    fn end(&mut self, name: &str) -> Duration {
        let now = Instant::now();
        let took = now - self.last.unwrap_or(now);
        self.last = Some(now);
        self.entries.push(json!({
            "stage": name,
            "seconds": took.as_secs_f64(),
            "peak_rss_bytes": peak_rss_bytes(),
        }));
        took
    }
}

/// A progress sink that records how long the detector's training tasks took.
#[derive(Default)]
struct TrainingTimer {
    state: Mutex<(Option<Instant>, Duration, Vec<String>)>,
}

impl Progress for TrainingTimer {
    fn start(&self, task: &str, _total: u64) {
        let mut s = self.state.lock().expect("not poisoned");
        s.0 = Some(Instant::now());
        if !s.2.iter().any(|t| t == task) {
            s.2.push(task.to_owned());
        }
    }

    fn advance(&self, _done: u64) {}

    fn finish(&self) {
        let mut s = self.state.lock().expect("not poisoned");
        if let Some(start) = s.0.take() {
            s.1 += start.elapsed();
        }
    }
}

fn run_case(case: &Case, dir: &Path) -> Result<Value, String> {
    let input = dir.join(format!("{}.csv", case.name));
    {
        let data = reaching(16, case.rows, case.state_dim, case.action_dim, case.scenes);
        concord_data::io::write(&input, &data).map_err(|e| e.to_string())?;
    }
    reset_peak_rss();
    let baseline = peak_rss_bytes();
    let mut stages = Stages::default();
    let total = Instant::now();
    stages.begin();
    let data =
        concord_data::io::read(&input, &ReadOptions::default()).map_err(|e| e.to_string())?;
    stages.end("read CSV");
    let config = if case.whole_epochs {
        whole_epochs()
    } else {
        OptionClassConfig::default()
    };
    let timer = TrainingTimer::default();
    let cleaned = option_classes(&data, &config, &timer).map_err(|e| e.to_string())?;
    let pass = stages.end("option_classes");
    let (_, training, tasks) = timer.state.into_inner().expect("not poisoned");
    // The judge's rule exactly as `concord clean` builds it.
    let radius = concord::pair_radius(&data).map_err(|e| e.to_string())?;
    let rule = PairRule::new(radius, vec![None; data.action_dim()]);
    let outcome = correction_outcome(&data, &cleaned.data, &rule).map_err(|e| e.to_string())?;
    stages.end("before/after metric");
    let output = dir.join(format!("{}.clean.csv", case.name));
    concord_data::io::write(&output, &cleaned.data).map_err(|e| e.to_string())?;
    write_with(&dir.join(format!("{}.changes.csv", case.name)), |out| {
        concord::schema::write_changes_csv(&cleaned.report, out)
    })
    .map_err(|e| e.to_string())?;
    write_with(&dir.join(format!("{}.report.json", case.name)), |out| {
        std::io::Write::write_all(
            out,
            concord::schema::Report::new(&cleaned.report, &concord::CleanParams::default())
                .to_json()
                .as_bytes(),
        )
    })
    .map_err(|e| e.to_string())?;
    stages.end("write outputs");
    let seconds = total.elapsed().as_secs_f64();
    let peak = peak_rss_bytes();
    let peer = python_peer(&input);
    let same_work = same_work_as_peer(&data)?;
    Ok(json!({
        "case": case.name,
        "scenes": case.scenes.describe(),
        "schedule": if case.whole_epochs { "whole epochs (before the step caps)" } else { "default" },
        "rows": data.len(),
        "state_dim": data.state_dim(),
        "action_dim": data.action_dim(),
        "input_bytes": std::fs::metadata(&input).map(|m| m.len()).ok(),
        "seconds": seconds,
        "peak_rss_bytes": peak,
        "rss_before_bytes": baseline,
        "stages": stages.entries,
        "option_classes_split": {
            "detector_training_seconds": training.as_secs_f64(),
            "detector_tasks": tasks,
            "rest_seconds": (pass - training).as_secs_f64(),
        },
        "classes": cleaned.report.classes.len(),
        "changes": cleaned.report.changes.len(),
        "before_after": {
            "pairs_before": outcome.dimensions.iter().map(|d| d.pairs_before).sum::<usize>(),
            "conflict_set": outcome.conflict_set,
            "remaining": outcome.remaining,
            "overcorrected": outcome.overcorrected,
            "invented": outcome.invented,
            "stalled": outcome.stalled,
            "success": outcome.success,
            "pairs_per_dimension": outcome
                .dimensions
                .iter()
                .map(|d| json!({"name": d.name, "before": d.pairs_before, "remaining": d.remaining}))
                .collect::<Vec<_>>(),
        },
        "targets": {
            "max_seconds": case.max_seconds,
            "seconds_pass": case.max_seconds.map(|m| seconds <= m),
            "max_peak_bytes": case.max_peak_bytes,
            "peak_pass": case.max_peak_bytes.zip(peak).map(|(m, p)| p <= m),
        },
        "python_peer": peer,
        "concord_same_work_as_peer": same_work,
    }))
}

/// What the Python peer times, done by Concord on the same rows: the exact CVA on the first
/// `PEER_CVA_ROWS` rows, the mean nearest-neighbour distance of all normalised states, and
/// DBSCAN on the first `PEER_DBSCAN_ROWS` at `eps = 6 d`, `min_pts = 3`.
fn same_work_as_peer(data: &Dataset) -> Result<Value, String> {
    let cva_rows: Vec<usize> = (0..data.len().min(PEER_CVA_ROWS)).collect();
    let head = data.select_rows(&cva_rows).map_err(|e| e.to_string())?;
    let start = Instant::now();
    conflict_report(
        &head,
        &ConflictConfig::default(),
        &concord_data::progress::Silent,
    )
    .map_err(|e| e.to_string())?;
    let cva = start.elapsed().as_secs_f64();
    let states = Normaliser::fit(data.states())
        .and_then(|n| n.apply(data.states()))
        .map_err(|e| e.to_string())?;
    let start = Instant::now();
    let d = mean_nn_distance(&states).map_err(|e| e.to_string())?;
    let nn = start.elapsed().as_secs_f64();
    let dbscan_rows: Vec<usize> = (0..data.len().min(PEER_DBSCAN_ROWS)).collect();
    let head = states.select_rows(&dbscan_rows);
    let start = Instant::now();
    let clusters = dbscan(&head, 6.0 * d, 3)
        .map_err(|e| e.to_string())?
        .clusters()
        .len();
    Ok(json!({
        "cva_rows": cva_rows.len(),
        "cva_exact_seconds": cva,
        "mean_nn": d,
        "mean_nn_seconds": nn,
        "dbscan_rows": dbscan_rows.len(),
        "dbscan_seconds": start.elapsed().as_secs_f64(),
        "dbscan_clusters": clusters,
    }))
}

/// The default configuration with the detector's step caps lifted.
fn whole_epochs() -> OptionClassConfig {
    let mut config = OptionClassConfig::default();
    if let Detector::SplitNet(training) = &mut config.detector {
        training.max_steps = usize::MAX;
        training.warm_max_steps = usize::MAX;
    }
    config
}

/// One iterative pass after a new 150-frame episode joins `ITERATIVE_ROWS` rows.
fn iterative_pass() -> Result<Value, String> {
    let data = reaching(16, ITERATIVE_ROWS + FRAMES, 9, 7, LAYOUTS);
    let mut parts = data.split_by_trajectory();
    let extra = parts.pop().ok_or("no episodes generated")?;
    let mut base = parts.remove(0);
    for p in &parts {
        base.append(p).map_err(|e| e.to_string())?;
    }
    let mut cleaner =
        IterativeCleaner::new(OptionClassConfig::default()).map_err(|e| e.to_string())?;
    let first = cleaner
        .add_trajectory(&base, &concord_data::progress::Silent)
        .map_err(|e| e.to_string())?;
    let pass = cleaner
        .add_trajectory(&extra, &concord_data::progress::Silent)
        .map_err(|e| e.to_string())?;
    let seconds = pass.elapsed.as_secs_f64();
    Ok(json!({
        "rows_before": base.len(),
        "rows_after": pass.cleaned.data.len(),
        "warm_start": pass.warm,
        "first_full_pass_seconds": first.elapsed.as_secs_f64(),
        "pass_seconds": seconds,
        "targets": {
            "max_seconds": ITERATIVE_MAX_SECONDS,
            "seconds_pass": seconds <= ITERATIVE_MAX_SECONDS,
        },
    }))
}

/// Resets the peak resident memory to the current one (Linux 4.0+); a no-op elsewhere.
fn reset_peak_rss() {
    // Best effort: on a kernel without it the peak simply covers the whole process.
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

fn load_average() -> Option<String> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
}

/// The Python a user would write, on the same CSV: see `python/peer.py`.
fn python_peer(input: &Path) -> Value {
    let Some(python) = std::env::var_os("CONCORD_BENCH_PYTHON").map(PathBuf::from) else {
        return json!({"skipped": "CONCORD_BENCH_PYTHON is not set (an interpreter with numpy and scikit-learn)"});
    };
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/bench/python/peer.py");
    let output = std::process::Command::new(&python)
        .arg(&script)
        .arg(input)
        .output();
    match output {
        Ok(out) if out.status.success() => serde_json::from_slice(&out.stdout)
            .unwrap_or_else(|e| json!({"skipped": format!("the peer printed no JSON: {e}")})),
        Ok(out) => json!({
            "skipped": format!(
                "{} failed: {}",
                python.display(),
                String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or("")
            )
        }),
        Err(e) => json!({"skipped": format!("{}: {e}", python.display())}),
    }
}
