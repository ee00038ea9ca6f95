//! Thesis Fig. 4.8: the Option Class algorithm in iterative mode on Obstacle2D's lateral
//! action: after every new demonstration the whole aggregate is corrected again from its
//! original labels (label reset), the detector warm-started from the previous pass.
//!
//! Panels: (a) the complete dataset before any correction; (b)-(e) the corrected aggregate
//! after 5, 10, 15 and 20 demonstrations; (f) the policy cloned from the last one. The
//! thesis: early passes may correct imperfectly, later ones repair that, and the final data
//! give a consistent policy.

use concord_data::Dataset;
use concord_data::progress::Silent;
use concord_envs::{Env, Obstacle2D};
use concord_options::{IterativeCleaner, correction_outcome};
use concord_plot::{Figure, Panel};
use serde_json::{Value, json};

use super::oc_figures::{
    self, GRID, action_panel, benchmark_data, changed_layer, changed_rows, clone_policy,
    commitment, conflict_rows, honest_check, obstacle, obstacle_outline, outcome_json,
    prediction_panel, resolved_check, round,
};
use super::{Check, Configuration, Options, Recorded, Reproduced};

/// The lateral action.
const K: usize = 0;

/// Aggregate sizes (demonstrations) shown in panels (b)-(e).
const SNAPSHOTS: [usize; 4] = [5, 10, 15, 20];

/// One configuration's iterative run: its checks, recorded values, data and panels
/// (b)-(f).
fn iterated(
    env: &Obstacle2D,
    data: &Dataset,
    configuration: Configuration,
    quick: bool,
) -> Result<(Vec<Check>, Recorded, Value, Vec<Panel>), String> {
    let c = configuration.name();
    let config = oc_figures::split_configured(configuration, quick);
    let mut cleaner = IterativeCleaner::new(config).map_err(|e| e.to_string())?;
    let mut panels = Vec::new();
    let mut passes = Vec::new();
    let mut last = None;
    let mut outside_classes = 0;
    for (n, trajectory) in data.split_by_trajectory().iter().enumerate() {
        let pass = cleaner
            .add_trajectory(trajectory, &Silent)
            .map_err(|e| e.to_string())?;
        let original = cleaner.original().ok_or("the cleaner saw no data")?;
        let classes = pass.cleaned.report.class_of(&original.action_names()[K]);
        outside_classes += changed_rows(original, &pass.cleaned.data, K)
            .into_iter()
            .filter(|&i| classes[i].is_none())
            .count();
        let shown = n + 1;
        if SNAPSHOTS.contains(&shown) {
            let rule =
                concord_envs::conflict_rule(env.spec(), original).map_err(|e| e.to_string())?;
            let outcome = correction_outcome(original, &pass.cleaned.data, &rule)
                .map_err(|e| e.to_string())?;
            let letter = ['b', 'c', 'd', 'e'][passes.len()];
            let mut panel = action_panel(
                &format!("{c}: ({letter}) corrected after {shown} demonstrations"),
                &pass.cleaned.data,
                K,
            );
            panel.layers.push(changed_layer(
                &pass.cleaned.data,
                &changed_rows(original, &pass.cleaned.data, K),
            ));
            panels.push(panel);
            passes.push(json!({
                "demonstrations": shown,
                "rows": original.len(),
                "classes": pass.cleaned.report.classes.len(),
                "changed": pass.cleaned.report.changed_in(K),
                "warm": pass.warm,
                "outcome": outcome_json(&outcome),
            }));
        }
        last = Some(pass);
    }
    let last = last.ok_or("no demonstrations")?;
    let original = cleaner.original().ok_or("the cleaner saw no data")?;
    let rule = concord_envs::conflict_rule(env.spec(), original).map_err(|e| e.to_string())?;
    let outcome =
        correction_outcome(original, &last.cleaned.data, &rule).map_err(|e| e.to_string())?;
    let dim = &outcome.dimensions[K];
    let clean = clone_policy(&last.cleaned.data)?;
    let dirty = clone_policy(original)?;
    let conflict = conflict_rows(original, &rule, K)?;
    let (dirty_c, clean_c) = (
        commitment(&dirty, original, &conflict, K)?,
        commitment(&clean, original, &conflict, K)?,
    );
    panels.push(prediction_panel(
        &format!("{c}: (f) policy cloned from (e)"),
        original,
        &clean,
        K,
        GRID,
    )?);
    let checks = vec![
        resolved_check(
            "after all demonstrations the corrections are consistent: opposing pairs of a_x in the aggregate, before -> after the last pass",
            dim,
        )
        .of(configuration),
        honest_check(
            "the last pass' corrected rows are actions demonstrated near them: invented and stalled rows",
            &outcome,
        )
        .of(configuration),
        Check::new(
            "the last pass changes values only where the conflicts are: a_x values changed outside O against |O|",
            json!({ "outside": dim.overcorrected, "conflict_set": dim.conflict_set }),
            "outside <= 0.25 |O|",
            4 * dim.overcorrected <= dim.conflict_set,
        )
        .of(configuration),
        Check::new(
            "(f) the policy cloned after the last pass is consistent: mean |a_x| over O, dirty aggregate vs last pass",
            json!({ "dirty": round(dirty_c), "clean": round(clean_c) }),
            "clean >= dirty + 0.1",
            clean_c >= dirty_c + 0.1,
        )
        .of(configuration),
    ];
    let recorded = Recorded::new(
        format!("[{c}] values changed outside a pass' own option classes, over all 20 passes"),
        outside_classes,
        "0 by construction: each pass corrects the original labels (label reset) and writes only into its classes",
    );
    let data = json!({
        "snapshots": passes,
        "final": outcome_json(&outcome),
        "changed_outside_classes": outside_classes,
        "commitment": { "dirty": round(dirty_c), "clean": round(clean_c) },
    });
    Ok((checks, recorded, data, panels))
}

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let env = obstacle()?;
    let data = benchmark_data(options, &env, Obstacle2D::demonstrator)?;
    let mut panels = vec![action_panel(
        "(a) all demonstrations, before correction",
        &data,
        K,
    )];
    let mut checks = Vec::new();
    let mut recorded = Vec::new();
    let mut configurations = serde_json::Map::new();
    for configuration in Configuration::BOTH {
        let (c, r, d, p) = iterated(&env, &data, configuration, options.quick)?;
        checks.extend(c);
        recorded.push(r);
        configurations.insert(configuration.name().into(), d);
        panels.extend(p);
    }
    oc_figures::draw_over(&mut panels, &obstacle_outline(&env));
    Ok(Reproduced {
        parameters: json!({
            "environment": "Obstacle2D (default config)",
            "dataset": "benchmark set 1: 20 random-side demonstrations, seed 1, added one at a time",
            "option_classes": {
                "thesis": "OptionClassConfig::thesis(1), split network, warm start",
                "default": "OptionClassConfig::default(), split network, seed 1, warm start",
            },
            "training": format!("{:?}", oc_figures::training(options.quick)),
            "snapshots": SNAPSHOTS,
            "bc": "BcConfig::default(), seed 1",
        }),
        data: json!({ "configurations": configurations }),
        figure: Some(Figure {
            name: "fig4_8".into(),
            title: "Fig. 4.8: iterative Option Classes on Obstacle2D, lateral action a_x (thesis configuration, then default)".into(),
            columns: 3,
            panels,
        }),
        checks,
        recorded,
    })
}
