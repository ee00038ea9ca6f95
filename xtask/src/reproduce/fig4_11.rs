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

use concord_envs::{Env, Reach3D, Reach3DConfig};
use concord_options::Detector;
use concord_plot::{Figure, Panel};
use serde_json::json;

use super::oc_figures::{
    self, GRID, Operation, action_panel, benchmark_data, changed_layer, changed_rows, commitment,
    conflict_rows, contrast, honest_check, prediction_panel, reach_outline, resolved_check, round,
    score_scale, state_panel,
};
use super::{Check, Configuration, Options, Recorded, Reproduced};

/// The CVA's state kernel width (as Fig. 4.9).
const SIGMA: f64 = 0.05;

/// Each panel's title: its letter, what it shows, and the action dimension.
fn title(letter: &str, what: &str, name: &str) -> String {
    format!("({letter}) {what}, {name}")
}

/// The panels the configurations share ((a)-(f): the demonstrations, the dirty policy and
/// the CVA's conflict, which both configurations compute alike), then (g)-(j) of each.
fn panels(ops: [&Operation; 2]) -> Result<Vec<Panel>, String> {
    let run = &ops[0].run;
    let names = run.data.action_names();
    let mut panels = Vec::new();
    for k in 0..2 {
        panels.push(action_panel(
            &title(["a", "b"][k], "demonstrations", &names[k]),
            &run.data,
            k,
        ));
    }
    for k in 0..2 {
        panels.push(prediction_panel(
            &title(["c", "d"][k], "policy cloned from (a)/(b)", &names[k]),
            &run.data,
            &ops[0].dirty,
            k,
            GRID,
        )?);
    }
    for k in 0..2 {
        panels.push(state_panel(
            &title(["e", "f"][k], "conflict value", &names[k]),
            &run.data,
            "CVA per-point maximum",
            &run.scores(k),
            score_scale("normalised conflict value"),
        ));
    }
    for (op, configuration) in ops.into_iter().zip(Configuration::BOTH) {
        let c = configuration.name();
        for k in 0..2 {
            let mut corrected = action_panel(
                &format!(
                    "{c}: {}",
                    title(["g", "h"][k], "corrected demonstrations", &names[k])
                ),
                &op.run.cleaned.data,
                k,
            );
            corrected.layers.push(changed_layer(
                &run.data,
                &changed_rows(&run.data, &op.run.cleaned.data, k),
            ));
            panels.push(corrected);
        }
        for k in 0..2 {
            panels.push(prediction_panel(
                &format!(
                    "{c}: {}",
                    title(["i", "j"][k], "policy cloned from (g)/(h)", &names[k])
                ),
                &run.data,
                &op.clean,
                k,
                GRID,
            )?);
        }
    }
    oc_figures::draw_over(&mut panels, &ops[0].outline);
    Ok(panels)
}

/// One configuration's checks, recorded values and data.
fn judged(
    op: &Operation,
    configuration: Configuration,
) -> Result<(Vec<Check>, Vec<Recorded>, serde_json::Value), String> {
    let run = &op.run;
    let lateral = &run.outcome.dimensions[0];
    let forward = &run.outcome.dimensions[1];
    let conflict = conflict_rows(&run.data, &run.rule, 0)?;
    let (dirty, clean) = (
        commitment(&op.dirty, &run.data, &conflict, 0)?,
        commitment(&op.clean, &run.data, &conflict, 0)?,
    );
    let checks = vec![
        resolved_check(
            "(g) in the first action dimension the conflicts between +1 and -1 are replaced: opposing a_x pairs before -> after",
            lateral,
        )
        .of(configuration),
        honest_check(
            "(g) the corrected rows are actions demonstrated near them: invented and stalled rows",
            &run.outcome,
        )
        .of(configuration),
        Check::new(
            "(i) vs (c): the policy cloned from the corrected data acts closer to +1 or -1 where the demonstrations conflicted: mean |a_x| over O",
            json!({ "dirty": round(dirty), "clean": round(clean) }),
            "clean > dirty (the thesis: an improvement, \"less pronounced\" and \"unoptimised\")",
            clean > dirty,
        )
        .of(configuration),
    ];
    let recorded = vec![Recorded::new(
        format!(
            "[{}] (h) opposing a_y pairs before -> after",
            configuration.name()
        ),
        json!({ "before": forward.pairs_before, "after": forward.remaining }),
        "0 by construction of the world: every demonstrator moves towards the goal (a_y > 0), and a label is one of the class's own values",
    )];
    let data = json!({
        "run": oc_figures::run_summary(run),
        "conflict_rows": conflict.len(),
        "commitment": { "dirty": round(dirty), "clean": round(clean) },
    });
    Ok((checks, recorded, data))
}

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let env = Reach3D::new(Reach3DConfig::default()).map_err(|e| e.to_string())?;
    let data = benchmark_data(options, &env, Reach3D::demonstrator)?;
    let detector = Detector::CvaMax { sigma: SIGMA };
    let default = Operation::new(
        env.spec(),
        data,
        oc_figures::configured(Configuration::Default, detector.clone()),
    )?
    .outlined(reach_outline(&env));
    let thesis = default.with_config(
        env.spec(),
        oc_figures::configured(Configuration::Thesis, detector),
    )?;
    // The detector's claim, on the thesis configuration's pass (which runs the CVA itself).
    let conflict = conflict_rows(&thesis.run.data, &thesis.run.rule, 0)?;
    let ratio = contrast(&thesis.run.scores(0), &conflict);
    let mut checks = vec![Check::new(
        "(e) the peak conflict values coincide with the most conflicting rows: mean score in O over the mean outside it, a_x",
        round(ratio),
        ">= 3",
        ratio >= 3.0,
    )];
    let mut recorded = Vec::new();
    let mut configurations = serde_json::Map::new();
    for (op, configuration) in [&thesis, &default].into_iter().zip(Configuration::BOTH) {
        let (c, r, data) = judged(op, configuration)?;
        checks.extend(c);
        recorded.extend(r);
        configurations.insert(configuration.name().into(), data);
    }
    Ok(Reproduced {
        parameters: json!({
            "environment": "Reach3D (default config: vertical gain 0)",
            "dataset": "20 random-side demonstrations, seed 1",
            "projection": "state (x, y); z is constant (vertical motion locked)",
            "option_classes": format!("OptionClassConfig::thesis(1) and OptionClassConfig::default() (seed 1), each with Detector::CvaMax {{ sigma: {SIGMA} }}"),
            "bc": "BcConfig::default(), seed 1",
            "grid": GRID,
        }),
        data: json!({ "score_contrast": round(ratio), "configurations": configurations }),
        figure: Some(Figure {
            name: "fig4_11".into(),
            title: "Fig. 4.11: Option Classes with the CVA on Reach3D (horizontal plane; thesis configuration, then default)".into(),
            columns: 2,
            panels: panels([&thesis, &default])?,
        }),
        checks,
        recorded,
    })
}
