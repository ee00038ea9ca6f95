//! Thesis Fig. 4.7: the same single run as Fig. 4.6, on Obstacle2D's forward action `a_y`.
//!
//! The forward action hardly conflicts (everyone moves up; sidesteps only differ in how fast),
//! so the thesis expects, and saw, the selected rows to be a very small share and the data to
//! stay unchanged. Panels (a)-(f) as in Fig. 4.6.

use concord_plot::Figure;
use serde_json::json;

use super::oc_figures::{self, obstacle_ue, round};
use super::{Check, Options, Reproduced};

/// The forward action.
const K: usize = 1;

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let op = obstacle_ue(options.quick)?;
    let run = &op.run;
    let rows = run.data.len();
    let channel = &run.cleaned.report.channels[K];
    let selected = channel.clustered_rows();
    let share = selected as f64 / rows as f64;
    let changed = run.cleaned.report.changed_in(K);
    let changed_share = changed as f64 / rows as f64;
    let dim = &run.outcome.dimensions[K];
    let checks = vec![
        Check::new(
            "the forward action presents minimal conflicts: opposing pairs of a_y",
            dim.pairs_before,
            "= 0",
            dim.pairs_before == 0,
        ),
        Check::new(
            "(c)/(d) the selected uncertain rows form a very small proportion of the set (a_y, with hysteresis)",
            json!({ "selected": selected, "rows": rows, "share": round(share) }),
            "share <= 0.05",
            share <= 0.05,
        ),
        Check::new(
            "(e) the dataset remains (almost) unchanged in a_y: share of rows changed",
            json!({ "changed": changed, "share": round(changed_share) }),
            "share <= 0.01",
            changed_share <= 0.01,
        ),
    ];
    Ok(Reproduced {
        parameters: json!({
            "environment": "Obstacle2D (default config)",
            "dataset": "benchmark set 1: 20 random-side demonstrations, seed 1 (the run of fig4_6)",
            "option_classes": "OptionClassConfig::default(), split network, seed 1",
            "training": format!("{:?}", oc_figures::training(options.quick)),
            "bc": "BcConfig::default(), seed 1",
            "grid": oc_figures::GRID,
        }),
        data: json!({
            "run": oc_figures::run_summary(run),
            "selected_share": round(share),
            "changed_in_a_y": changed,
        }),
        figure: Some(Figure {
            name: "fig4_7".into(),
            title: "Fig. 4.7: Option Classes on Obstacle2D, forward action a_y".into(),
            columns: 3,
            panels: op.panels(K, "uncertainty")?,
        }),
        checks,
        recorded: Vec::new(),
    })
}
