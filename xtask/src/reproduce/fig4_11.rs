//! Thesis Fig. 4.11: the Option Class algorithm with the CVA in the realistic environment:
//! Reach3D, the stand-in for the thesis' arm (Fig. 4.10), whose end-effector passes a box to
//! its left or right on the way to the goal, vertical motion locked.
//!
//! The state is drawn in the horizontal plane `(x, y)`: the height `z` never changes (the
//! arm is constrained vertically, as in the thesis, so `a_z` carries no information and is
//! not shown). Demonstrations: 20 random-side trajectories (seed 1) recorded directly, not
//! through HG-DAgger as in the thesis (its interventions only add shorter trajectories of
//! the same kind). Panels as the thesis: (a)/(b) the demonstrations' lateral and forward
//! actions, (c)/(d) the policy cloned from them, (e)/(f) the CVA's normalised conflict,
//! (g)/(h) the corrected demonstrations, (i)/(j) the policy cloned from those.

use concord_data::Dataset;
use concord_envs::{BcPolicy, Env, Reach3D, Reach3DConfig};
use concord_options::Detector;
use concord_plot::{Figure, Panel};
use serde_json::json;

use super::oc_figures::{
    self, GRID, Operation, action_panel, benchmark_data, commitment, conflict_rows, contrast,
    honest_check, prediction_panel, resolved_check, round, score_scale, state_panel,
};
use super::{Check, Options, Reproduced};

/// The CVA's state kernel width (as Fig. 4.9).
const SIGMA: f64 = 0.05;

/// The panels of `policy` over `data`'s states, one per action dimension.
fn policy_panels(
    title: &mut dyn FnMut(&str, usize) -> String,
    what: &str,
    data: &Dataset,
    policy: &BcPolicy,
) -> Result<Vec<Panel>, String> {
    (0..2)
        .map(|k| prediction_panel(&title(what, k), data, policy, k, GRID))
        .collect()
}

pub fn run(_options: &Options) -> Result<Reproduced, String> {
    let env = Reach3D::new(Reach3DConfig::default()).map_err(|e| e.to_string())?;
    let data = benchmark_data(&env, Reach3D::demonstrator)?;
    let op = Operation::new(
        env.spec(),
        data,
        oc_figures::config(Detector::CvaMax { sigma: SIGMA }),
    )?;
    let run = &op.run;
    let mut panels = Vec::new();
    let letters = ["a", "b", "c", "d", "e", "f", "g", "h", "i", "j"];
    let mut letter = letters.iter();
    let names = run.data.action_names();
    // Each panel's title: its letter, what it shows, and the action dimension.
    let mut title = |what: &str, k: usize| {
        format!(
            "({}) {what}, {}",
            letter.next().copied().unwrap_or("?"),
            names[k]
        )
    };
    for k in 0..2 {
        panels.push(action_panel(&title("demonstrations", k), &run.data, k));
    }
    panels.extend(policy_panels(
        &mut title,
        "policy cloned from (a)/(b)",
        &run.data,
        &op.dirty,
    )?);
    for k in 0..2 {
        panels.push(state_panel(
            &title("conflict value", k),
            &run.data,
            "CVA per-point maximum",
            &run.scores(k),
            score_scale("normalised conflict value"),
        ));
    }
    for k in 0..2 {
        panels.push(action_panel(
            &title("corrected demonstrations", k),
            &run.cleaned.data,
            k,
        ));
    }
    panels.extend(policy_panels(
        &mut title,
        "policy cloned from (g)/(h)",
        &run.data,
        &op.clean,
    )?);
    let lateral = &run.outcome.dimensions[0];
    let forward = &run.outcome.dimensions[1];
    let conflict = conflict_rows(&run.data, &run.rule, 0)?;
    let ratio = contrast(&run.scores(0), &conflict);
    let (dirty, clean) = (
        commitment(&op.dirty, &run.data, &conflict, 0)?,
        commitment(&op.clean, &run.data, &conflict, 0)?,
    );
    let checks = vec![
        resolved_check(
            "(g) in the first action dimension the conflicts between +1 and -1 are replaced: opposing a_x pairs before -> after",
            lateral,
        ),
        honest_check(
            "(g) the corrected rows are actions demonstrated near them: invented and stalled rows",
            &run.outcome,
        ),
        Check::new(
            "(h) the second action dimension is left without opposing conflicts: opposing a_y pairs after",
            json!({ "before": forward.pairs_before, "after": forward.remaining }),
            "after = 0",
            forward.remaining == 0,
        ),
        Check::new(
            "(e) the peak conflict values coincide with the most conflicting rows: mean score in O over the mean outside it, a_x",
            round(ratio),
            ">= 3",
            ratio >= 3.0,
        ),
        Check::new(
            "(i) vs (c): the policy cloned from the corrected data acts closer to +1 or -1 where the demonstrations conflicted: mean |a_x| over O",
            json!({ "dirty": round(dirty), "clean": round(clean) }),
            "clean > dirty (the thesis: an improvement, \"less pronounced\" and \"unoptimised\")",
            clean > dirty,
        ),
    ];
    Ok(Reproduced {
        parameters: json!({
            "environment": "Reach3D (default config: vertical gain 0)",
            "dataset": "20 random-side demonstrations, seed 1",
            "projection": "state (x, y); z is constant (vertical motion locked)",
            "option_classes": format!("OptionClassConfig::default() with Detector::CvaMax {{ sigma: {SIGMA} }}, seed 1"),
            "bc": "BcConfig::default(), seed 1",
            "grid": GRID,
        }),
        data: json!({
            "run": oc_figures::run_summary(run),
            "conflict_rows": conflict.len(),
            "score_contrast": round(ratio),
            "commitment": { "dirty": round(dirty), "clean": round(clean) },
        }),
        figure: Some(Figure {
            name: "fig4_11".into(),
            title: "Fig. 4.11: Option Classes with the CVA on Reach3D (horizontal plane)".into(),
            columns: 2,
            panels,
        }),
        checks,
    })
}
