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
    self, Operation, changed_rows, commitment, conflict_rows, contrast, honest_check, obstacle_ue,
    resolved_check, round,
};
use super::{Check, Options, Reproduced};

/// The lateral action.
const K: usize = 0;

/// Checks shared by the six-panel single-run figures (4.5, 4.6 and 4.9) on dimension `k`.
pub(super) fn operation_checks(
    op: &Operation,
    k: usize,
    score: &str,
) -> Result<(Vec<Check>, serde_json::Value), String> {
    let run = &op.run;
    let name = &run.data.action_names()[k];
    let conflict = conflict_rows(&run.data, &run.rule, k)?;
    let ratio = contrast(&run.scores(k), &conflict);
    let dim = &run.outcome.dimensions[k];
    let classes = run.classes(k);
    let outside: usize = changed_rows(&run.data, &run.cleaned.data, k)
        .into_iter()
        .filter(|&i| classes[i].is_none())
        .count();
    let dirty = commitment(&op.dirty, &run.data, &conflict, k)?;
    let clean = commitment(&op.clean, &run.data, &conflict, k)?;
    let checks = vec![
        Check::new(
            format!(
                "(c) the {score} peaks on the conflicting rows: mean score in the conflict set O over the mean outside it, {name}"
            ),
            round(ratio),
            ">= 3",
            ratio >= 3.0,
        ),
        resolved_check(
            format!(
                "(e) the option classes resolve every conflict: opposing pairs of {name} before -> after"
            ),
            dim,
        ),
        honest_check(
            "(e) the corrected rows are actions demonstrated near them: invented and stalled rows",
            &run.outcome,
        ),
        Check::new(
            format!("(e) no row outside the option classes changes its {name}"),
            outside,
            "= 0",
            outside == 0,
        ),
        Check::new(
            format!(
                "(b) vs (f): the clean policy commits to a side where the dirty one averages: mean |{name}| over O"
            ),
            json!({ "dirty": round(dirty), "clean": round(clean) }),
            "clean >= dirty + 0.1",
            clean >= dirty + 0.1,
        ),
    ];
    let data = json!({
        "run": oc_figures::run_summary(run),
        "conflict_rows": conflict.len(),
        "score_contrast": round(ratio),
        "changed_outside_classes": outside,
        "commitment": { "dirty": round(dirty), "clean": round(clean) },
    });
    Ok((checks, data))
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

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let op = obstacle_ue(options.quick)?;
    let (mut checks, data) = operation_checks(&op, K, "uncertainty")?;
    checks.push(contained_check(&op, K));
    Ok(Reproduced {
        parameters: json!({
            "environment": "Obstacle2D (default config)",
            "dataset": "benchmark set 1: 20 random-side demonstrations, seed 1",
            "option_classes": "OptionClassConfig::default(), split network, seed 1",
            "training": format!("{:?}", oc_figures::training(options.quick)),
            "bc": "BcConfig::default(), seed 1",
            "grid": oc_figures::GRID,
        }),
        data,
        figure: Some(Figure {
            name: "fig4_6".into(),
            title: "Fig. 4.6: Option Classes on Obstacle2D, lateral action a_x".into(),
            columns: 3,
            panels: op.panels(K, "uncertainty")?,
        }),
        checks,
    })
}
