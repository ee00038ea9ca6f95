//! Thesis Fig. 4.5: the Option Class algorithm (split-network detector) on TwoGoal1D, where
//! demonstrators run to either end of a line from the same start interval.
//!
//! Panels as the thesis: (a) the demonstrations (state `x` against action `a_x`), (b) the
//! policy cloned from them over the line, (c) the uncertainty, (d) the option classes, (e)
//! the corrected demonstrations, (f) the policy cloned from those. The thesis: the conflicts
//! make the cloned policy act weakly where they are, the uncertainty marks them, the classes
//! cover them and the corrected set has none left.

use concord_data::Dataset;
use concord_envs::{BcPolicy, Env, TwoGoal1D, TwoGoal1DConfig};
use concord_plot::{Axis, Colour, Figure, Layer, Panel};
use serde_json::json;

use super::fig4_6::both_judged;
use super::figkit::linspace;
use super::oc_figures::{
    self, Operation, benchmark_data, conflict_rows, points, round, score_scale,
};
use super::{Check, Configuration, Options, Reproduced};

const K: usize = 0;

/// Points of a policy curve over the line.
const CURVE: usize = 201;

fn state(data: &Dataset) -> Vec<f64> {
    data.states().column(0).collect()
}

fn action(data: &Dataset) -> Vec<f64> {
    data.actions().column(K).collect()
}

fn axes(y: &str) -> (Axis, Axis) {
    (Axis::fixed("state x", -1.0, 1.0), Axis::fixed(y, -1.1, 1.1))
}

fn data_panel(title: &str, data: &Dataset) -> Panel {
    let (x, y) = axes("action a_x");
    Panel {
        title: title.into(),
        x,
        y,
        layers: vec![points(
            "demonstrations",
            &state(data),
            &action(data),
            Colour::Blue,
        )],
    }
}

fn policy_panel(title: &str, policy: &BcPolicy, data: &Dataset) -> Result<Panel, String> {
    let xs = linspace(-1.0, 1.0, CURVE);
    let ys = xs
        .iter()
        .map(|&x| {
            policy
                .predict(&[x])
                .map(|a| round(a[K]))
                .map_err(|e| e.to_string())
        })
        .collect::<Result<Vec<f64>, String>>()?;
    let (x, y) = axes("action a_x");
    Ok(Panel {
        title: title.into(),
        x,
        y,
        layers: vec![
            Layer::Curve {
                label: "cloned policy".into(),
                x: xs,
                y: ys,
                colour: Colour::Blue,
            },
            points("training data", &state(data), &action(data), Colour::Red),
        ],
    })
}

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let env = TwoGoal1D::new(TwoGoal1DConfig::default()).map_err(|e| e.to_string())?;
    let data = benchmark_data(options, &env, TwoGoal1D::demonstrator)?;
    let default = Operation::new(env.spec(), data, oc_figures::split_config(options.quick))?;
    let thesis = default.with_config(
        env.spec(),
        oc_figures::split_configured(Configuration::Thesis, options.quick),
    )?;
    let mut judged = both_judged([&thesis, &default], K, "uncertainty", true)?;
    let mut panels = Vec::new();
    for (op, configuration) in [&thesis, &default].into_iter().zip(Configuration::BOTH) {
        let (check, cover) = cover_check(op)?;
        judged.checks.push(check.of(configuration));
        judged.data["configurations"][configuration.name()]["conflict_covered"] = json!(cover);
        let mut drawn = six_panels(op)?;
        if configuration == Configuration::Default {
            drawn.drain(..2);
        }
        for p in drawn
            .iter_mut()
            .filter(|p| !p.title.starts_with("(a)") && !p.title.starts_with("(b)"))
        {
            p.title = format!("{}: {}", configuration.name(), p.title);
        }
        panels.extend(drawn);
    }
    Ok(Reproduced {
        parameters: json!({
            "environment": "TwoGoal1D (default config)",
            "dataset": "20 random-goal demonstrations, seed 1",
            "option_classes": {
                "thesis": "OptionClassConfig::thesis(1), split network",
                "default": "OptionClassConfig::default(), split network, seed 1",
            },
            "training": format!("{:?}", oc_figures::training(options.quick)),
            "bc": "BcConfig::default(), seed 1",
        }),
        data: judged.data,
        figure: Some(Figure {
            name: "fig4_5".into(),
            title: "Fig. 4.5: Option Classes on TwoGoal1D (thesis configuration, then default)"
                .into(),
            columns: 3,
            panels,
        }),
        checks: judged.checks,
        recorded: judged.recorded,
    })
}

/// (d): the share of the conflict set inside a class.
fn cover_check(op: &Operation) -> Result<(Check, f64), String> {
    let run = &op.run;
    let conflict = conflict_rows(&run.data, &run.rule, K)?;
    let classes = run.classes(K);
    let covered = conflict.iter().filter(|&&i| classes[i].is_some()).count();
    let cover = round(covered as f64 / conflict.len().max(1) as f64);
    let check = Check::new(
        "(d) the option classes cover the conflicting rows: share of O inside a class",
        json!({ "covered": covered, "conflict_set": conflict.len(), "share": cover }),
        ">= 0.9",
        cover >= 0.9,
    );
    Ok((check, cover))
}

/// The thesis' panels (a)-(f) of one operation.
fn six_panels(op: &Operation) -> Result<Vec<Panel>, String> {
    let run = &op.run;
    let classes = run.classes(K);
    let scores = run.scores(K);
    let xs = state(&run.data);
    let (x, y) = (
        Axis::fixed("state x", -1.0, 1.0),
        Axis::fixed("normalised uncertainty", 0.0, 1.0),
    );
    let panels = vec![
        data_panel("(a) demonstrations", &run.data),
        policy_panel("(b) policy cloned from (a)", &op.dirty, &run.data)?,
        Panel {
            title: "(c) uncertainty".into(),
            x,
            y,
            layers: vec![Layer::Shaded {
                label: "split-network variance".into(),
                x: xs.iter().map(|&v| round(v)).collect(),
                y: scores.iter().map(|&v| round(v)).collect(),
                value: scores.iter().map(|&v| round(v)).collect(),
                scale: score_scale("normalised uncertainty"),
            }],
        },
        {
            let (x, y) = axes("action a_x");
            Panel {
                title: "(d) DBSCAN option classes".into(),
                x,
                y,
                layers: vec![Layer::Clusters {
                    label: "option classes (grey: no class)".into(),
                    x: xs.iter().map(|&v| round(v)).collect(),
                    y: action(&run.data).iter().map(|&v| round(v)).collect(),
                    cluster: classes,
                }],
            }
        },
        data_panel("(e) corrected demonstrations", &run.cleaned.data),
        policy_panel("(f) policy cloned from (e)", &op.clean, &run.cleaned.data)?,
    ];
    Ok(panels)
}
