//! Thesis Fig. 4.7: the same single run as Fig. 4.6, on Obstacle2D's forward action `a_y`.
//!
//! The forward action hardly conflicts (everyone moves up; sidesteps only differ in how fast),
//! so the thesis expects, and saw, the selected rows to be a very small share and the data to
//! stay unchanged. Panels (a)-(f) as in Fig. 4.6.

use concord_plot::Figure;
use serde_json::json;

use super::oc_figures::{self, Operation, both_panels, obstacle_ue, round};
use super::{Check, Configuration, Options, Recorded, Reproduced};

/// The forward action.
const K: usize = 1;

/// One configuration's checks and data on `a_y`.
fn judged(op: &Operation, configuration: Configuration) -> (Vec<Check>, serde_json::Value) {
    let run = &op.run;
    let rows = run.data.len();
    let selected = oc_figures::selected_rows(&run.cleaned.report, &run.data.action_names()[K]);
    let share = selected as f64 / rows as f64;
    let changed = run.cleaned.report.changed_in(K);
    let changed_share = changed as f64 / rows as f64;
    let checks = vec![
        Check::new(
            "(c)/(d) the selected uncertain rows form a very small proportion of the set (a_y)",
            json!({ "selected": selected, "rows": rows, "share": round(share) }),
            "share <= 0.05",
            share <= 0.05,
        )
        .of(configuration),
        Check::new(
            "(e) the dataset remains (almost) unchanged in a_y: share of rows changed",
            json!({ "changed": changed, "share": round(changed_share) }),
            "share <= 0.01",
            changed_share <= 0.01,
        )
        .of(configuration),
    ];
    let data = json!({
        "run": oc_figures::run_summary(run),
        "selected_share": round(share),
        "changed_in_a_y": changed,
    });
    (checks, data)
}

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let thesis = obstacle_ue(options, Configuration::Thesis)?;
    let default = obstacle_ue(options, Configuration::Default)?;
    let mut checks = Vec::new();
    let mut configurations = serde_json::Map::new();
    for (op, configuration) in [&thesis, &default].into_iter().zip(Configuration::BOTH) {
        let (c, data) = judged(op, configuration);
        checks.extend(c);
        configurations.insert(configuration.name().into(), data);
    }
    let pairs = default.run.outcome.dimensions[K].pairs_before;
    let recorded = vec![Recorded::new(
        "opposing pairs of a_y in the demonstrations",
        pairs,
        "0 by construction of the world: every demonstrator moves up (a_y > 0), so no two a_y have opposite signs",
    )];
    Ok(Reproduced {
        parameters: json!({
            "environment": "Obstacle2D (default config)",
            "dataset": "benchmark set 1: 20 random-side demonstrations, seed 1 (the run of fig4_6)",
            "option_classes": {
                "thesis": "OptionClassConfig::thesis(1), split network",
                "default": "OptionClassConfig::default(), split network, seed 1",
            },
            "training": format!("{:?}", oc_figures::training(options.quick)),
            "bc": "BcConfig::default(), seed 1",
            "grid": oc_figures::GRID,
        }),
        data: json!({ "configurations": configurations }),
        figure: Some(Figure {
            name: "fig4_7".into(),
            title: "Fig. 4.7: Option Classes on Obstacle2D, forward action a_y (thesis configuration, then default)".into(),
            columns: 3,
            panels: both_panels(&thesis, &default, K, "uncertainty")?,
        }),
        checks,
        recorded,
    })
}
