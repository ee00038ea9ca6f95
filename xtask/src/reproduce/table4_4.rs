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
    benchmark_suite, conflict_rule,
};
use concord_options::{
    IterativeCleaner, OptionClassConfig, Outcome, PairRule, correction_outcome, option_classes,
};
use serde::Serialize;
use serde_json::json;

use super::{Check, Options, Reproduced};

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

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let (dataset_seeds, detector_seeds): (&[u64], &[u64]) = if options.quick {
        (&BENCHMARK_SEEDS[..2], &DETECTOR_SEEDS[..2])
    } else {
        (&BENCHMARK_SEEDS, &DETECTOR_SEEDS)
    };
    let env = Obstacle2D::new(Obstacle2DConfig::default()).map_err(|e| e.to_string())?;
    let demonstrator = DemonstratorConfig::default();
    let mixed = env.demonstrator(demonstrator).map_err(|e| e.to_string())?;
    let suite = benchmark_suite(&env, &mixed).map_err(|e| e.to_string())?;
    let mut runs = Vec::new();
    for (&dataset_seed, data) in BENCHMARK_SEEDS.iter().zip(&suite) {
        if !dataset_seeds.contains(&dataset_seed) {
            continue;
        }
        let rule = conflict_rule(env.spec(), data).map_err(|e| e.to_string())?;
        for &detector_seed in detector_seeds {
            let config = OptionClassConfig {
                seed: detector_seed,
                ..OptionClassConfig::default()
            };
            let run = Run {
                dataset_seed,
                detector_seed,
                single: single(data, &config, &rule)?,
                iterative: iterative(data, &config, &rule)?,
            };
            eprintln!(
                "  set {dataset_seed} seed {detector_seed}: single {} (|O| {}, left {}, over {}, invented {}, stalled {}), iterative {} (left {}, over {}, invented {}, stalled {})",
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
    let n = runs.len();
    let bar = required(n);
    let count = |pick: fn(&Run) -> &Verdict| runs.iter().filter(|r| pick(r).success).count();
    let (single_ok, iterative_ok) = (count(|r| &r.single), count(|r| &r.iterative));
    let checks = vec![
        Check::new(
            "single-run Option Classes resolve the benchmark datasets (thesis: 14 of 25)",
            format!("{single_ok} of {n}"),
            format!(">= {bar} of {n}"),
            single_ok >= bar,
        ),
        Check::new(
            "iterative Option Classes resolve the benchmark datasets (thesis: 15 of 25)",
            format!("{iterative_ok} of {n}"),
            format!(">= {bar} of {n}"),
            iterative_ok >= bar,
        ),
    ];
    Ok(Reproduced {
        parameters: json!({
            "environment": "Obstacle2D (default config)",
            "dataset_seeds": dataset_seeds,
            "trajectories": BENCHMARK_TRAJECTORIES,
            "detector_seeds": detector_seeds,
            "demonstrator": { "choice": "random side per trajectory, 50/50", "action_noise": demonstrator.action_noise },
            "option_classes": "OptionClassConfig::default() with seed = detector seed",
            "pair_rule": "radius 1.5 x mean step length (normalised states), converging pairs, |a| >= 0.5",
            "required_rate": REQUIRED_RATE,
        }),
        data: json!({ "runs": runs, "single_successes": single_ok, "iterative_successes": iterative_ok }),
        figure: None,
        checks,
    })
}
