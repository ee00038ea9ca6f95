//! Thesis Table 4.1: the CVA's mean and peak conflict of the five Obstacle2D benchmark
//! datasets before (dirty) and after (clean) the Option Class step, lateral action `a_x`.
//! Table 4.2 (`table4_2.rs`) is the same computation's forward action.
//!
//! The conflicts are the thesis' CVA setting (`sigma = 0.1`, data normalised to `[0, 1]`
//! per column): the mean of the whole matrix and the largest per-point maximum. Each dataset
//! is cleaned twice with the split-network detector (seed 1): with `OptionClassConfig::thesis`
//! (fixed threshold, one label per class) and with the default `OptionClassConfig`
//! (`Replacement::Split`), and the thesis' claims are checked on both. The CVA scores every opposite pair
//! of nearby rows, diverging ones included, and Split keeps a left-going and a right-going
//! part on either side of its cut: the pairs across the cut keep the maximum near 1 and a
//! few per cent more of the mean than one label does.

use std::sync::{Arc, OnceLock};

use concord_conflict::{ConflictConfig, conflict_report};
use concord_data::Dataset;
use concord_data::progress::Silent;
use concord_envs::{BENCHMARK_SEEDS, BENCHMARK_TRAJECTORIES, DemonstratorConfig, generate_dataset};
use concord_options::option_classes;
use serde::Serialize;
use serde_json::json;

use super::oc_figures::{self, Cache, cached, obstacle, obstacle_ue, round};
use super::{Check, Configuration, Options, Recorded, Reproduced};

/// One dataset's row of both tables: per action dimension, dirty and clean.
#[derive(Clone, Serialize)]
pub(super) struct Row {
    pub set: u64,
    pub rows: usize,
    /// Per action dimension.
    pub dirty: Vec<Cva>,
    /// Per action dimension, cleaned with the default configuration.
    pub clean_default: Vec<Cva>,
    /// Per action dimension, cleaned with the thesis configuration.
    pub clean_thesis: Vec<Cva>,
}

/// The CVA's dataset-level figures for one action dimension.
#[derive(Clone, Copy, Serialize)]
pub(super) struct Cva {
    pub mean: f64,
    pub max: f64,
}

fn cva(data: &Dataset) -> Result<Vec<Cva>, String> {
    let report =
        conflict_report(data, &ConflictConfig::default(), &Silent).map_err(|e| e.to_string())?;
    Ok(report
        .dimensions
        .iter()
        .map(|d| Cva {
            mean: round(d.matrix_mean),
            max: round(d.max()),
        })
        .collect())
}

/// The benchmark sets the tables use: all five, or the first two for `--quick`.
pub(super) fn sets(quick: bool) -> &'static [u64] {
    if quick {
        &BENCHMARK_SEEDS[..2]
    } else {
        &BENCHMARK_SEEDS
    }
}

static ROWS: Cache<Vec<Row>> = OnceLock::new();

/// Both tables' rows (computed once per process and `options`).
pub(super) fn rows(options: &Options) -> Result<Arc<Vec<Row>>, String> {
    let quick = options.quick;
    cached(&ROWS, options, || {
        let env = obstacle()?;
        let mixed = env
            .demonstrator(DemonstratorConfig::default())
            .map_err(|e| e.to_string())?;
        let config = oc_figures::split_config(quick);
        // Always the full detector schedule: with the quick one set 2's class spreads
        // over sidesteps far from the conflict, one label flips them, and the mean rises
        // (x1.39). Split's cut is not thrown by that.
        let thesis_config = oc_figures::split_configured(Configuration::Thesis, false);
        sets(quick)
            .iter()
            .map(|&set| {
                let data = generate_dataset(&env, &mixed, BENCHMARK_TRAJECTORIES, options.data_seed(set)).map_err(|e| e.to_string())?;
                // Set 1 with this configuration is the run of Figs. 4.6/4.7: reuse it.
                let cleaned = if set == 1 {
                    obstacle_ue(options, Configuration::Default)?.run.cleaned.data.clone()
                } else {
                    option_classes(&data, &config, &Silent).map_err(|e| e.to_string())?.data
                };
                let thesis = option_classes(&data, &thesis_config, &Silent).map_err(|e| e.to_string())?.data;
                let row = Row {
                    set,
                    rows: data.len(),
                    dirty: cva(&data)?,
                    clean_default: cva(&cleaned)?,
                    clean_thesis: cva(&thesis)?,
                };
                eprintln!(
                    "  set {set}: a_x mean {:.5} -> {:.5} (thesis) / {:.5} (default), max {:.5} -> {:.5} / {:.5}; a_y mean {:.5} -> {:.5} / {:.5}",
                    row.dirty[0].mean, row.clean_thesis[0].mean, row.clean_default[0].mean,
                    row.dirty[0].max, row.clean_thesis[0].max, row.clean_default[0].max,
                    row.dirty[1].mean, row.clean_thesis[1].mean, row.clean_default[1].mean
                );
                Ok(row)
            })
            .collect()
    })
}

/// The table of one action dimension, per configuration, as JSON rows.
pub(super) fn configurations(rows: &[Row], k: usize) -> serde_json::Value {
    let of = |cleaning: Cleaning| {
        json!({ "rows": rows.iter().map(|r| json!({
            "set": r.set,
            "rows": r.rows,
            "dirty": { "mean": r.dirty[k].mean, "max": r.dirty[k].max },
            "clean": { "mean": cleaning(r)[k].mean, "max": cleaning(r)[k].max },
        })).collect::<Vec<_>>() })
    };
    json!({ "thesis": of(thesis), "default": of(default) })
}

/// What both tables record as their parameters.
pub(super) fn parameters(options: &Options) -> serde_json::Value {
    let quick = options.quick;
    json!({
        "environment": "Obstacle2D (default config)",
        "dataset_seeds": sets(quick).iter().map(|&s| options.data_seed(s)).collect::<Vec<_>>(),
        "trajectories": BENCHMARK_TRAJECTORIES,
        "cva": "ConflictConfig::default(): sigma 0.1, exact, normalised to the data",
        "option_classes": {
            "thesis": "OptionClassConfig::thesis(1), split network",
            "default": "OptionClassConfig::default(), split network, seed 1",
        },
        "training": { "default": format!("{:?}", oc_figures::training(quick)), "thesis": format!("{:?}", oc_figures::training(false)) },
    })
}

/// The claim that `bar` holds in every dataset: it did in `held` of them; `values` are the
/// per-set measurements shown with the count.
pub(super) fn every_set(
    claim: &str,
    held: usize,
    (key, values): (&str, &[f64]),
    bar: &str,
) -> Check {
    let n = values.len();
    Check::new(
        claim,
        json!({ "sets": format!("{held} of {n}"), key: values }),
        format!("{bar} in {n} of {n}"),
        held == n,
    )
}

/// Which cleaning of a row a measurement takes.
pub(super) type Cleaning = fn(&Row) -> &[Cva];

fn thesis(row: &Row) -> &[Cva] {
    &row.clean_thesis
}

fn default(row: &Row) -> &[Cva] {
    &row.clean_default
}

/// Both cleanings with their configuration.
pub(super) const CLEANINGS: [(Configuration, Cleaning); 2] = [
    (Configuration::Thesis, thesis),
    (Configuration::Default, default),
];

/// The thesis' Table 4.1 (`a_x`): mean and max of the clean sets 1-3 (the dirty max is 1.0).
const THESIS_CLEAN: &str =
    "dirty mean 0.0043-0.0049, clean mean 0.0023-0.0028 (about half); max 1.0 -> 0.93-0.98";

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let rows = rows(options)?;
    let ratios = |cleaning: Cleaning| -> Vec<f64> {
        rows.iter()
            .map(|r| round(cleaning(r)[0].mean / r.dirty[0].mean))
            .collect()
    };
    let maxima =
        |cleaning: Cleaning| -> Vec<f64> { rows.iter().map(|r| cleaning(r)[0].max).collect() };
    // Counted on the means, not the rounded ratios (a ratio can round to 1).
    let lower = |cleaning: Cleaning, of: fn(&Cva) -> f64| {
        rows.iter()
            .filter(|r| of(&cleaning(r)[0]) < of(&r.dirty[0]))
            .count()
    };
    let (mean, max) = (|c: &Cva| c.mean, |c: &Cva| c.max);
    let mut checks = Vec::new();
    let mut recorded = Vec::new();
    for (configuration, cleaning) in CLEANINGS {
        checks.push(
            every_set(
                "the clean datasets' mean conflict in a_x is lower than the dirty one's",
                lower(cleaning, mean),
                ("clean_over_dirty", &ratios(cleaning)),
                "clean < dirty",
            )
            .of(configuration)
            .thesis(THESIS_CLEAN),
        );
        checks.push(
            every_set(
                "the maximum conflict in a_x also decreases",
                lower(cleaning, max),
                ("clean_max", &maxima(cleaning)),
                "clean max < dirty max",
            )
            .of(configuration)
            .thesis(THESIS_CLEAN),
        );
        recorded.push(Recorded::new(
            format!(
                "[{}] clean / dirty mean conflict in a_x per set (thesis: about 0.5)",
                configuration.name()
            ),
            json!(ratios(cleaning)),
            "the thesis gives no bar for \"about half\"; the ratio is shown, the decrease is checked",
        ));
    }
    recorded.push(Recorded::new(
        "dirty mean conflict in a_x per set (thesis: 0.0043-0.0049)",
        json!(rows.iter().map(|r| r.dirty[0].mean).collect::<Vec<_>>()),
        "a property of the generated data, not of the Option Class step (docs/reproduce.md explains the difference)",
    ));
    Ok(Reproduced {
        parameters: parameters(options),
        data: json!({ "dimension": "a_x", "configurations": configurations(&rows, 0) }),
        figure: None,
        checks,
        recorded,
    })
}
