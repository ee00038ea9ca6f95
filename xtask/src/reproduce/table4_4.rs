//! Thesis Table 4.4: how often the Option Class step resolves every conflict of a benchmark
//! dataset, over detector seeds x datasets, in single-run and in iterative mode.
//!
//! `success` is `concord-options`' opposing-pair verdict (radius 1.5 step lengths,
//! converging pairs only): no conflicting pair left and at most a quarter of the conflict
//! set's size changed outside it. Iterative mode feeds the demonstrations one at a time to an
//! [`IterativeCleaner`] and scores its last pass against the original aggregate.

use concord_data::Dataset;
use concord_data::progress::Silent;
use concord_envs::{
    BENCHMARK_SEEDS, BENCHMARK_TRAJECTORIES, DemonstratorConfig, Env, Obstacle2D, Obstacle2DConfig,
    conflict_rule, generate_dataset,
};
use concord_options::{
    IterativeCleaner, OptionClassConfig, Outcome, PairRule, correction_outcome, option_classes,
};
use serde::Serialize;
use serde_json::json;

use super::{Check, Configuration, Options, Recorded, Reproduced};

/// The detector seeds ("runs") of the full table.
const DETECTOR_SEEDS: [u64; 5] = [1, 2, 3, 4, 5];

/// The thesis' bar raised: at least 23 of 25 runs (92 %) resolve their dataset.
const REQUIRED_RATE: f64 = 0.92;

/// One run: a dataset, a detector seed, and both modes' verdicts.
#[derive(Serialize)]
struct Run {
    dataset_seed: u64,
    detector_seed: u64,
    single: Verdict,
    iterative: Verdict,
}

#[derive(Serialize)]
struct Verdict {
    success: bool,
    conflict_set: usize,
    remaining: usize,
    overcorrected: usize,
    invented: usize,
    stalled: usize,
}

impl From<Outcome> for Verdict {
    fn from(o: Outcome) -> Self {
        Self {
            success: o.success,
            conflict_set: o.conflict_set,
            remaining: o.remaining,
            overcorrected: o.overcorrected,
            invented: o.invented,
            stalled: o.stalled,
        }
    }
}

fn single(data: &Dataset, config: &OptionClassConfig, rule: &PairRule) -> Result<Verdict, String> {
    let cleaned = option_classes(data, config, &Silent).map_err(|e| e.to_string())?;
    let outcome = correction_outcome(data, &cleaned.data, rule).map_err(|e| e.to_string())?;
    Ok(outcome.into())
}

fn iterative(
    data: &Dataset,
    config: &OptionClassConfig,
    rule: &PairRule,
) -> Result<Verdict, String> {
    let mut cleaner = IterativeCleaner::new(config.clone()).map_err(|e| e.to_string())?;
    let mut last = None;
    for trajectory in data.split_by_trajectory() {
        last = Some(
            cleaner
                .add_trajectory(&trajectory, &Silent)
                .map_err(|e| e.to_string())?,
        );
    }
    let pass = last.ok_or("the dataset has no trajectory")?;
    // The aggregate is the trajectories in the order they were added, which is the order
    // the metric must compare against (the same rows as the last pass' output).
    let original = cleaner.original().ok_or("the cleaner saw no data")?;
    let outcome =
        correction_outcome(original, &pass.cleaned.data, rule).map_err(|e| e.to_string())?;
    Ok(outcome.into())
}

fn required(runs: usize) -> usize {
    (REQUIRED_RATE * runs as f64).ceil() as usize
}

/// The thesis' Table 4.4: successes per set (of 5 detector seeds), single-run and iterative.
const THESIS_SINGLE: [usize; 5] = [4, 2, 3, 1, 4];
const THESIS_ITERATIVE: [usize; 5] = [3, 3, 3, 2, 4];

/// How far the thesis configuration's success rate may lie from the thesis' own (14/25 =
/// 0.56, 15/25 = 0.6) and still count as reproducing it: two binomial standard deviations
/// of 25 runs (2 x 0.1), fixed before measuring.
const THESIS_RATE_TOLERANCE: f64 = 0.2;

/// One configuration's runs over the selected datasets and detector seeds.
fn runs_of(
    configuration: Configuration,
    suite: &[(u64, &Dataset, PairRule)],
    detector_seeds: &[u64],
) -> Result<Vec<Run>, String> {
    let mut runs = Vec::new();
    for (dataset_seed, data, rule) in suite {
        for &detector_seed in detector_seeds {
            let config = match configuration {
                Configuration::Thesis => OptionClassConfig::thesis(detector_seed),
                Configuration::Default => OptionClassConfig {
                    seed: detector_seed,
                    ..OptionClassConfig::default()
                },
            };
            let run = Run {
                dataset_seed: *dataset_seed,
                detector_seed,
                single: single(data, &config, rule)?,
                iterative: iterative(data, &config, rule)?,
            };
            eprintln!(
                "  {} set {dataset_seed} seed {detector_seed}: single {} (|O| {}, left {}, over {}, invented {}, stalled {}), iterative {} (left {}, over {}, invented {}, stalled {})",
                configuration.name(),
                run.single.success,
                run.single.conflict_set,
                run.single.remaining,
                run.single.overcorrected,
                run.single.invented,
                run.single.stalled,
                run.iterative.success,
                run.iterative.remaining,
                run.iterative.overcorrected,
                run.iterative.invented,
                run.iterative.stalled
            );
            runs.push(run);
        }
    }
    Ok(runs)
}

/// Successes of `mode` per dataset seed, in `seeds`' order.
fn per_set(runs: &[Run], seeds: &[u64], mode: Mode) -> Vec<usize> {
    seeds
        .iter()
        .map(|&s| {
            runs.iter()
                .filter(|r| r.dataset_seed == s && mode(r).success)
                .count()
        })
        .collect()
}

/// Which mode's verdict of a run a count takes.
type Mode = fn(&Run) -> &Verdict;

fn single_mode(r: &Run) -> &Verdict {
    &r.single
}

fn iterative_mode(r: &Run) -> &Verdict {
    &r.iterative
}

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let (dataset_seeds, detector_seeds): (&[u64], &[u64]) = if options.quick {
        (&BENCHMARK_SEEDS[..2], &DETECTOR_SEEDS[..2])
    } else {
        (&BENCHMARK_SEEDS, &DETECTOR_SEEDS)
    };
    let env = Obstacle2D::new(Obstacle2DConfig::default()).map_err(|e| e.to_string())?;
    let demonstrator = DemonstratorConfig::default();
    let mixed = env.demonstrator(demonstrator).map_err(|e| e.to_string())?;
    let suite: Vec<Dataset> = dataset_seeds
        .iter()
        .map(|&s| generate_dataset(&env, &mixed, BENCHMARK_TRAJECTORIES, options.data_seed(s)))
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    let mut selected = Vec::new();
    for (&dataset_seed, data) in dataset_seeds.iter().zip(&suite) {
        let rule = conflict_rule(env.spec(), data).map_err(|e| e.to_string())?;
        selected.push((dataset_seed, data, rule));
    }
    let n = dataset_seeds.len() * detector_seeds.len();
    let bar = required(n);
    let thesis_number = |per_set: &[usize; 5]| {
        let shown: Vec<String> = dataset_seeds
            .iter()
            .map(|&s| format!("{}/5", per_set[(s - 1) as usize]))
            .collect();
        format!(
            "{} of 25; sets {}",
            per_set.iter().sum::<usize>(),
            shown.join(", ")
        )
    };
    let mut checks = Vec::new();
    let mut recorded = Vec::new();
    let mut configurations = serde_json::Map::new();
    for configuration in Configuration::BOTH {
        let runs = runs_of(configuration, &selected, detector_seeds)?;
        let modes: [(&str, Mode, &[usize; 5]); 2] = [
            ("single-run", single_mode, &THESIS_SINGLE),
            ("iterative", iterative_mode, &THESIS_ITERATIVE),
        ];
        for (mode, pick, thesis) in modes {
            let ok = runs.iter().filter(|r| pick(r).success).count();
            // What each run's verdict reads, beside the count.
            let per_run = |of: fn(&Verdict) -> usize| -> Vec<usize> {
                runs.iter().map(|r| of(pick(r))).collect()
            };
            let measured = json!({
                "resolved": format!("{ok} of {n}"),
                "pairs_left": per_run(|v| v.remaining),
                "changed_outside": per_run(|v| v.overcorrected),
                "invented": per_run(|v| v.invented),
                "stalled": per_run(|v| v.stalled),
            });
            let claim = format!("{mode} Option Classes resolve the benchmark datasets");
            let check = match configuration {
                Configuration::Thesis => {
                    let rate = ok as f64 / n as f64;
                    let target = thesis.iter().sum::<usize>() as f64 / 25.0;
                    Check::new(
                        format!("{claim} about as often as in the thesis"),
                        measured,
                        format!(
                            "success rate within {THESIS_RATE_TOLERANCE} of the thesis' {target}"
                        ),
                        (rate - target).abs() <= THESIS_RATE_TOLERANCE,
                    )
                }
                Configuration::Default => {
                    Check::new(claim, measured, format!(">= {bar} of {n}"), ok >= bar)
                }
            };
            checks.push(check.of(configuration).thesis(thesis_number(thesis)));
            recorded.push(Recorded::new(
                format!(
                    "[{}] {mode} successes per set {dataset_seeds:?} (thesis' pattern: {})",
                    configuration.name(),
                    thesis_number(thesis)
                ),
                json!(per_set(&runs, dataset_seeds, pick)),
                "the thesis' per-set counts come from its own datasets; ours are other draws of the same world, so a per-set match is not a claim",
            ));
        }
        configurations.insert(
            configuration.name().into(),
            json!({
                "runs": runs,
                "single_successes": runs.iter().filter(|r| r.single.success).count(),
                "iterative_successes": runs.iter().filter(|r| r.iterative.success).count(),
                "single_per_set": per_set(&runs, dataset_seeds, single_mode),
                "iterative_per_set": per_set(&runs, dataset_seeds, iterative_mode),
            }),
        );
    }
    Ok(Reproduced {
        parameters: json!({
            "environment": "Obstacle2D (default config)",
            "dataset_seeds": dataset_seeds,
            "trajectories": BENCHMARK_TRAJECTORIES,
            "detector_seeds": detector_seeds,
            "demonstrator": { "choice": "random side per trajectory, 50/50", "action_noise": demonstrator.action_noise },
            "option_classes": {
                "thesis": "OptionClassConfig::thesis(detector seed)",
                "default": "OptionClassConfig::default() with seed = detector seed",
            },
            "pair_rule": "radius 1.5 x mean step length (normalised states), converging pairs, |a| >= 0.5",
            "required_rate": REQUIRED_RATE,
            "thesis_rate_tolerance": THESIS_RATE_TOLERANCE,
        }),
        data: json!({ "configurations": configurations }),
        figure: None,
        checks,
        recorded,
    })
}
