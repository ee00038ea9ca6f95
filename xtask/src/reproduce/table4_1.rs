//! Thesis Table 4.1: the CVA's mean and peak conflict of the five Obstacle2D benchmark
//! datasets before (dirty) and after (clean) the Option Class step, lateral action `a_x`.
//! Table 4.2 (`table4_2.rs`) is the same computation's forward action.
//!
//! The conflicts are the thesis' CVA setting (`sigma = 0.1`, data normalised to `[0, 1]`
//! per column): the mean of the whole matrix and the largest per-point maximum. Each dataset
//! is cleaned twice with the split-network detector (seed 1): with the thesis' one label per
//! class (`Replacement::Single`), on which the thesis' claims are checked, and with the
//! default `OptionClassConfig` (`Replacement::Split`). The CVA scores every opposite pair
//! of nearby rows, diverging ones included, and Split keeps a left-going and a right-going
//! part on either side of its cut: the pairs across the cut keep the maximum near 1 and a
//! few per cent more of the mean than one label does.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use concord_conflict::{ConflictConfig, conflict_report};
use concord_data::Dataset;
use concord_data::progress::Silent;
use concord_envs::{BENCHMARK_SEEDS, BENCHMARK_TRAJECTORIES, DemonstratorConfig, generate_dataset};
use concord_options::{OptionClassConfig, Replacement, option_classes};
use serde::Serialize;
use serde_json::json;

use super::oc_figures::{self, cached, obstacle, obstacle_ue, round};
use super::{Check, Options, Reproduced};

/// One dataset's row of both tables: per action dimension, dirty and clean.
#[derive(Clone, Serialize)]
pub(super) struct Row {
    pub set: u64,
    pub rows: usize,
    /// Per action dimension.
    pub dirty: Vec<Cva>,
    /// Per action dimension, cleaned with the default configuration (`Split`).
    pub clean: Vec<Cva>,
    /// Per action dimension, cleaned with one label per class (`Single`, the thesis).
    pub clean_single: Vec<Cva>,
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

static ROWS: OnceLock<Mutex<HashMap<bool, Arc<Vec<Row>>>>> = OnceLock::new();

/// Both tables' rows (computed once per process).
pub(super) fn rows(quick: bool) -> Result<Arc<Vec<Row>>, String> {
    cached(&ROWS, quick, || {
        let env = obstacle()?;
        let mixed = env
            .demonstrator(DemonstratorConfig::default())
            .map_err(|e| e.to_string())?;
        let config = oc_figures::split_config(quick);
        // Always the full detector schedule: with the quick one set 2's class spreads
        // over sidesteps far from the conflict, one label flips them, and the mean rises
        // (x1.39). Split's cut is not thrown by that.
        let single_config = OptionClassConfig {
            replacement: Replacement::Single,
            ..oc_figures::split_config(false)
        };
        sets(quick)
            .iter()
            .map(|&set| {
                let data = generate_dataset(&env, &mixed, BENCHMARK_TRAJECTORIES, set).map_err(|e| e.to_string())?;
                // Set 1 with this configuration is the run of Figs. 4.6/4.7: reuse it.
                let cleaned = if set == 1 {
                    obstacle_ue(quick)?.run.cleaned.data.clone()
                } else {
                    option_classes(&data, &config, &Silent).map_err(|e| e.to_string())?.data
                };
                let single = option_classes(&data, &single_config, &Silent).map_err(|e| e.to_string())?.data;
                let row = Row {
                    set,
                    rows: data.len(),
                    dirty: cva(&data)?,
                    clean: cva(&cleaned)?,
                    clean_single: cva(&single)?,
                };
                eprintln!(
                    "  set {set}: a_x mean {:.5} -> {:.5} (Single) / {:.5} (Split), max {:.5} -> {:.5} / {:.5}; a_y mean {:.5} -> {:.5} / {:.5}",
                    row.dirty[0].mean, row.clean_single[0].mean, row.clean[0].mean,
                    row.dirty[0].max, row.clean_single[0].max, row.clean[0].max,
                    row.dirty[1].mean, row.clean_single[1].mean, row.clean[1].mean
                );
                Ok(row)
            })
            .collect()
    })
}

/// The table of one action dimension as JSON rows.
pub(super) fn table(rows: &[Row], k: usize) -> serde_json::Value {
    json!(
        rows.iter()
            .map(|r| json!({
                "set": r.set,
                "rows": r.rows,
                "dirty": { "mean": r.dirty[k].mean, "max": r.dirty[k].max },
                "clean_single": { "mean": r.clean_single[k].mean, "max": r.clean_single[k].max },
                "clean": { "mean": r.clean[k].mean, "max": r.clean[k].max },
            }))
            .collect::<Vec<_>>()
    )
}

/// What both tables record as their parameters.
pub(super) fn parameters(quick: bool) -> serde_json::Value {
    json!({
        "environment": "Obstacle2D (default config)",
        "dataset_seeds": sets(quick),
        "trajectories": BENCHMARK_TRAJECTORIES,
        "cva": "ConflictConfig::default(): sigma 0.1, exact, normalised to the data",
        "option_classes": "split network, seed 1: clean_single with Replacement::Single (the thesis' rule), clean with OptionClassConfig::default() (Replacement::Split)",
        "training": format!("{:?}", oc_figures::training(quick)),
        "training_single": format!("{:?}", oc_figures::training(false)),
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
type Cleaning = fn(&Row) -> &[Cva];

fn single(row: &Row) -> &[Cva] {
    &row.clean_single
}

fn split(row: &Row) -> &[Cva] {
    &row.clean
}

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let rows = rows(options.quick)?;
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
    let checks = vec![
        every_set(
            "one label per class (the thesis' rule): the clean datasets' mean conflict in a_x is lower than the dirty one's (the thesis saw about half; the ratio is measured)",
            lower(single, mean),
            ("clean_over_dirty", &ratios(single)),
            "clean < dirty",
        ),
        every_set(
            "one label per class: the maximum conflict in a_x also decreases (thesis: 1.0 -> 0.93-0.98)",
            lower(single, max),
            ("clean_max", &maxima(single)),
            "clean max < dirty max",
        ),
        every_set(
            "the default cleaning (Split) lowers the mean conflict in a_x too; its cut keeps diverging pairs, which the CVA also scores (the maximum is in the rows)",
            lower(split, mean),
            ("clean_over_dirty", &ratios(split)),
            "clean < dirty",
        ),
    ];
    Ok(Reproduced {
        parameters: parameters(options.quick),
        data: json!({ "dimension": "a_x", "rows": table(&rows, 0) }),
        figure: None,
        checks,
        recorded: Vec::new(),
    })
}
