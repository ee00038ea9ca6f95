//! Thesis Fig. 4.6: the Option Class algorithm (split-network detector) on Obstacle2D's
//! lateral action `a_x`, single run.
//!
//! Panels as the thesis: (a) the demonstrations coloured by `a_x`, (b) the policy cloned from
//! them, (c) the detector's normalised uncertainty, (d) the option classes DBSCAN formed,
//! (e) the corrected demonstrations, (f) the policy cloned from those. The checks measure the
//! caption's claims: the uncertainty peaks on the conflicting rows, the classes resolve every
//! opposing pair, nothing outside them changes, and the clean policy commits to a side where
//! the dirty one averaged.

use concord_plot::Figure;
use serde_json::json;

use super::oc_figures::{
    self, Operation, both_panels, changed_rows, commitment, conflict_rows, contrast, honest_check,
    obstacle_ue, resolved_check, round,
};
use super::{Check, Configuration, Options, Recorded, Reproduced};

/// The lateral action.
const K: usize = 0;

/// What one configuration's six-panel run (Figs. 4.5, 4.6, 4.9) shows on dimension `k`.
pub(super) struct Judged {
    pub checks: Vec<Check>,
    pub recorded: Vec<Recorded>,
    pub data: serde_json::Value,
}

/// The detector's claim, judged once on the thesis configuration's pass (which runs the
/// detector itself): the scores peak on the conflict set.
pub(super) fn contrast_check(op: &Operation, k: usize, score: &str) -> Result<Check, String> {
    let run = &op.run;
    let name = &run.data.action_names()[k];
    let conflict = conflict_rows(&run.data, &run.rule, k)?;
    let ratio = contrast(&run.scores(k), &conflict);
    Ok(Check::new(
        format!(
            "(c) the {score} peaks on the conflicting rows: mean score in the conflict set O over the mean outside it, {name}"
        ),
        round(ratio),
        ">= 3",
        ratio >= 3.0,
    ))
}

/// The checks of one configuration's six-panel run on dimension `k`: every opposing pair
/// resolved, the correction inside O, the clean policy committing where the dirty one
/// averaged. That no row outside the classes changes holds by construction of the step, so
/// it is recorded.
pub(super) fn operation_checks(
    op: &Operation,
    k: usize,
    configuration: Configuration,
) -> Result<Judged, String> {
    let run = &op.run;
    let name = &run.data.action_names()[k];
    let conflict = conflict_rows(&run.data, &run.rule, k)?;
    let dim = &run.outcome.dimensions[k];
    let classes = run.classes(k);
    let outside: usize = changed_rows(&run.data, &run.cleaned.data, k)
        .into_iter()
        .filter(|&i| classes[i].is_none())
        .count();
    let dirty = commitment(&op.dirty, &run.data, &conflict, k)?;
    let clean = commitment(&op.clean, &run.data, &conflict, k)?;
    let checks = vec![
        resolved_check(
            format!(
                "(e) the option classes resolve every conflict: opposing pairs of {name} before -> after"
            ),
            dim,
        )
        .of(configuration),
        honest_check(
            "(e) the corrected rows are actions demonstrated near them: invented and stalled rows",
            &run.outcome,
        )
        .of(configuration),
        Check::new(
            format!(
                "(b) vs (f): the clean policy commits to a side where the dirty one averages: mean |{name}| over O"
            ),
            json!({ "dirty": round(dirty), "clean": round(clean) }),
            "clean >= dirty + 0.1",
            clean >= dirty + 0.1,
        )
        .of(configuration),
    ];
    let recorded = vec![Recorded::new(
        format!(
            "[{}] (e) rows outside the option classes whose {name} changed",
            configuration.name()
        ),
        outside,
        "0 by construction: the step writes labels only into its classes' rows",
    )];
    let data = json!({
        "run": oc_figures::run_summary(run),
        "conflict_rows": conflict.len(),
        "changed_outside_classes": outside,
        "commitment": { "dirty": round(dirty), "clean": round(clean) },
    });
    Ok(Judged {
        checks,
        recorded,
        data,
    })
}

/// The uncertainty detector's correction stays where the conflicts are.
pub(super) fn contained_check(op: &Operation, k: usize) -> Check {
    let dim = &op.run.outcome.dimensions[k];
    Check::new(
        format!(
            "(e) changes stay in the conflict region: values of {} changed outside O against |O|",
            dim.name
        ),
        json!({ "outside": dim.overcorrected, "conflict_set": dim.conflict_set }),
        "outside <= 0.25 |O|",
        4 * dim.overcorrected <= dim.conflict_set,
    )
}

/// Both configurations' checks, recorded values and data of a six-panel figure on dimension
/// `k` (the thesis' operation first), with the shared detector check first and, when
/// `contained`, the containment check per configuration.
pub(super) fn both_judged(
    ops: [&Operation; 2],
    k: usize,
    score: &str,
    contained: bool,
) -> Result<Judged, String> {
    // The thesis configuration runs the detector as such; the default's joint resolution
    // scores by its own rule.
    let mut checks = vec![contrast_check(ops[0], k, score)?];
    let mut recorded = Vec::new();
    let mut configurations = serde_json::Map::new();
    for (op, configuration) in ops.into_iter().zip(Configuration::BOTH) {
        let judged = operation_checks(op, k, configuration)?;
        checks.extend(judged.checks);
        if contained {
            checks.push(contained_check(op, k).of(configuration));
        }
        recorded.extend(judged.recorded);
        configurations.insert(configuration.name().into(), judged.data);
    }
    Ok(Judged {
        checks,
        recorded,
        data: json!({ "configurations": configurations }),
    })
}

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let thesis = obstacle_ue(options, Configuration::Thesis)?;
    let default = obstacle_ue(options, Configuration::Default)?;
    let judged = both_judged([&thesis, &default], K, "uncertainty", true)?;
    Ok(Reproduced {
        parameters: json!({
            "environment": "Obstacle2D (default config)",
            "dataset": "benchmark set 1: 20 random-side demonstrations, seed 1",
            "option_classes": {
                "thesis": "OptionClassConfig::thesis(1), split network",
                "default": "OptionClassConfig::default(), split network, seed 1",
            },
            "training": format!("{:?}", oc_figures::training(options.quick)),
            "bc": "BcConfig::default(), seed 1",
            "grid": oc_figures::GRID,
        }),
        data: judged.data,
        figure: Some(Figure {
            name: "fig4_6".into(),
            title: "Fig. 4.6: Option Classes on Obstacle2D, lateral action a_x (thesis configuration, then default)".into(),
            columns: 3,
            panels: both_panels(&thesis, &default, K, "uncertainty")?,
        }),
        checks: judged.checks,
        recorded: judged.recorded,
    })
}
