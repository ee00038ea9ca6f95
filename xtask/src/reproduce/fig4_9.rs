//! Thesis Fig. 4.9: the Option Class algorithm with the CVA as its detector (per-point
//! maximum conflict), on the data of Fig. 4.6, lateral action `a_x`.
//!
//! The thesis: the conflicts are resolved as with the uncertainty detector, but the CVA
//! scores high over a wider area, so its option class is larger and reaches rows that did
//! not need a change; per-point maximum or mean makes little difference. The checks measure
//! each against Fig. 4.6's split-network run on the same demonstrations.

use std::collections::BTreeSet;

use concord_data::progress::Silent;
use concord_options::{Detector, OptionClassConfig, correction_outcome, option_classes};
use concord_plot::Figure;
use serde_json::json;

use super::fig4_6::{contrast_check, operation_checks};
use super::oc_figures::{
    self, Operation, both_panels, honest_check, normalised_scores, obstacle, obstacle_ue,
    outcome_json, round,
};
use super::{Check, Configuration, Options, Recorded, Reproduced};

/// The lateral action.
const K: usize = 0;

/// The CVA's state kernel width on normalised states (the Option Class benchmarks' setting).
const SIGMA: f64 = 0.05;

fn class_rows(classes: &[Option<usize>]) -> BTreeSet<usize> {
    (0..classes.len())
        .filter(|&i| classes[i].is_some())
        .collect()
}

/// Pearson's correlation of two equally long series (0 when either is constant).
fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa > 0.0 && sbb > 0.0 {
        sab / (saa * sbb).sqrt()
    } else {
        0.0
    }
}

/// One configuration's CVA pass over `ue`'s data, judged against `ue` (the split-network
/// pass of the same configuration): its checks, recorded values and data.
fn judged(
    ue: &Operation,
    op: &Operation,
    configuration: Configuration,
) -> Result<(Vec<Check>, Vec<Recorded>, serde_json::Value), String> {
    let judged = operation_checks(op, K, configuration)?;
    let mut checks = judged.checks;
    let cva_rows = class_rows(&op.run.classes(K));
    let ue_rows = class_rows(&ue.run.classes(K));
    let share = |op: &Operation| {
        let name = &op.run.data.action_names()[K];
        oc_figures::selected_rows(&op.run.cleaned.report, name) as f64 / op.run.data.len() as f64
    };
    let (cva_high, ue_high) = (share(op), share(ue));
    let over = |op: &Operation| op.run.outcome.dimensions[K].overcorrected;
    // The mean over all rows is far weaker than the maximum on the absolute scale, so its
    // threshold is adjusted as the thesis did: no strength floor.
    let mean_config = OptionClassConfig {
        min_strength: 0.0,
        ..oc_figures::configured(configuration, Detector::CvaMean { sigma: SIGMA })
    };
    let mean = option_classes(&op.run.data, &mean_config, &Silent).map_err(|e| e.to_string())?;
    let mean_rows = class_rows(&mean.report.class_of(&op.run.data.action_names()[K]));
    let correlation = pearson(&op.run.scores(K), &normalised_scores(&mean, K));
    let mean_outcome =
        correction_outcome(&op.run.data, &mean.data, &op.run.rule).map_err(|e| e.to_string())?;
    let union = cva_rows.union(&mean_rows).count();
    let jaccard = if union == 0 {
        1.0
    } else {
        cva_rows.intersection(&mean_rows).count() as f64 / union as f64
    };
    checks.extend([
        Check::new(
            "the option class the CVA selects is larger than the uncertainty detector's (rows in a_x classes)",
            json!({ "cva": cva_rows.len(), "uncertainty": ue_rows.len() }),
            "cva > uncertainty",
            cva_rows.len() > ue_rows.len(),
        )
        .of(configuration),
        Check::new(
            "the correction extends to rows that did not need it: values of a_x changed outside the conflict set O",
            json!({ "cva": over(op), "uncertainty": over(ue) }),
            "cva > uncertainty",
            over(op) > over(ue),
        )
        .of(configuration),
        Check::new(
            "(c) the CVA scores high over a larger area: share of rows the pass selects",
            json!({ "cva": round(cva_high), "uncertainty": round(ue_high) }),
            "cva > uncertainty",
            cva_high > ue_high,
        )
        .of(configuration),
        Check::new(
            "with the mean (no strength floor) the conflicts are resolved as well: opposing pairs of a_x left",
            mean_outcome.dimensions[K].remaining,
            "= 0",
            mean_outcome.dimensions[K].remaining == 0,
        )
        .of(configuration),
        honest_check(
            "with the mean the corrected rows are actions demonstrated near them: invented and stalled rows",
            &mean_outcome,
        )
        .of(configuration),
    ]);
    let mut recorded = judged.recorded;
    recorded.push(Recorded::new(
        format!(
            "[{}] correlation of the per-point max and mean score maps over the rows",
            configuration.name()
        ),
        round(correlation),
        "the thesis says \"little difference\" without a number; the old bar (0.8) was set after measuring 0.804",
    ));
    let data = json!({
        "cva": judged.data,
        "class_rows": { "cva_max": cva_rows.len(), "cva_mean": mean_rows.len(), "uncertainty": ue_rows.len() },
        "selected_share": { "cva": round(cva_high), "uncertainty": round(ue_high) },
        "changed_outside_conflict_set": { "cva": over(op), "uncertainty": over(ue) },
        "cva_mean_classes": mean.report.classes.len(),
        "max_mean_jaccard": round(jaccard),
        "max_mean_correlation": round(correlation),
        "cva_mean_outcome": outcome_json(&mean_outcome),
    });
    Ok((checks, recorded, data))
}

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let env = obstacle()?;
    let mut ops = Vec::new();
    let mut checks = Vec::new();
    let mut recorded = Vec::new();
    let mut configurations = serde_json::Map::new();
    for configuration in Configuration::BOTH {
        let ue = obstacle_ue(options, configuration)?;
        let config = oc_figures::configured(configuration, Detector::CvaMax { sigma: SIGMA });
        let op = ue.with_config(concord_envs::Env::spec(&env), config)?;
        if configuration == Configuration::Thesis {
            checks.push(contrast_check(&op, K, "conflict value")?);
        }
        let (c, r, data) = judged(&ue, &op, configuration)?;
        checks.extend(c);
        recorded.extend(r);
        configurations.insert(configuration.name().into(), data);
        ops.push(op);
    }
    Ok(Reproduced {
        parameters: json!({
            "environment": "Obstacle2D (default config)",
            "dataset": "benchmark set 1: 20 random-side demonstrations, seed 1 (as fig4_6)",
            "option_classes": format!("OptionClassConfig::thesis(1) and OptionClassConfig::default() (seed 1), each with Detector::CvaMax {{ sigma: {SIGMA} }}; comparison: CvaMean with the same sigma and min_strength 0, and fig4_6's split-network run of the same configuration"),
            "bc": "BcConfig::default(), seed 1",
            "grid": oc_figures::GRID,
        }),
        data: json!({ "configurations": configurations }),
        figure: Some(Figure {
            name: "fig4_9".into(),
            title:
                "Fig. 4.9: Option Classes with the CVA detector on Obstacle2D, lateral action a_x (thesis configuration, then default)"
                    .into(),
            columns: 3,
            panels: both_panels(&ops[0], &ops[1], K, "conflict value")?,
        }),
        checks,
        recorded,
    })
}
