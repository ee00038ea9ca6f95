//! Thesis Fig. B.2: Fig. B.1's multi-modal data (`fig_b1.rs`), the Option Class algorithm
//! applied four times in a row with a high fixed threshold (0.75), each pass on the previous
//! pass' output, to see whether the conflicts get corrected progressively.
//!
//! The thesis: they are not; the first pass changes a fairly large region, the later ones
//! only little. (The thesis also saw two distinct areas of very different action values
//! in the result; here the split replacement gives every class a left and a right part by
//! design, so that is not a finding and is not checked.) Panels: (a) the demonstrations, (b)-(e) the data after passes 1-4.

use concord_options::{OptionClassConfig, PairRule, Threshold};
use concord_plot::{Figure, Panel};
use serde_json::{Value, json};

use super::fig_b1::{
    K, MultiModal, multimodal, outline, own_passes, pairs_per_mode, parameters, repeated,
};
use super::oc_figures::{self, action_panel, changed_layer, changed_rows};
use super::{Check, Configuration, Options, Reproduced};

/// The thesis' raised threshold.
const THRESHOLD: f64 = 0.75;

const PASSES: usize = 4;

/// One configuration's four passes at the raised threshold: checks, data and panels.
fn judged(
    mm: &MultiModal,
    rule: &PairRule,
    configuration: Configuration,
    options: &Options,
) -> Result<(Vec<Check>, Value, Vec<Panel>), String> {
    let c = configuration.name();
    let config = OptionClassConfig {
        threshold: Threshold::Fixed(THRESHOLD),
        ..oc_figures::split_configured(configuration, options.quick)
    };
    let passes = repeated(&mm.data, &config, PASSES)?;
    let changed: Vec<usize> = passes.iter().map(|p| p.report.changed_in(K)).collect();
    let after: Vec<Vec<usize>> = passes
        .iter()
        .map(|p| pairs_per_mode(mm, &p.data, rule))
        .collect::<Result<_, _>>()?;
    let later_max = changed[1..].iter().copied().max().unwrap_or(0);
    let own = own_passes(mm, options, configuration)?;
    let name = &mm.data.action_names()[K];
    let region = |c: &concord_options::Cleaned| oc_figures::selected_rows(&c.report, name);
    let (high, lower) = (region(&passes[0]), region(&own[0]));
    let left: usize = after[PASSES - 1].iter().sum();
    let checks = vec![
        Check::new(
            "the first pass changes a fairly large region, the later ones only a little: a_x values changed per pass",
            json!(changed),
            "pass 1 > 0 and every later pass <= half of pass 1",
            changed[0] > 0 && 2 * later_max <= changed[0],
        )
        .of(configuration),
        Check::new(
            "(b) the raised threshold selects a smaller region than the configuration's own threshold (B.1) in the first pass: rows clustered",
            json!({ "threshold_0_75": high, "own_threshold": lower }),
            "0.75 < own",
            high < lower,
        )
        .of(configuration),
    ];
    let mut panels = Vec::new();
    let mut previous = &mm.data;
    for (p, pass) in passes.iter().enumerate() {
        let letter = ['b', 'c', 'd', 'e'][p];
        let mut panel = action_panel(
            &format!(
                "{c}: ({letter}) after pass {} (threshold {THRESHOLD})",
                p + 1
            ),
            &pass.data,
            K,
        );
        panel.layers.push(changed_layer(
            &mm.data,
            &changed_rows(previous, &pass.data, K),
        ));
        panels.push(panel);
        previous = &pass.data;
    }
    let data = json!({
        "changed_per_pass": changed,
        "pairs_after_each_pass": after,
        "pairs_left_after_last_pass": left,
        "selected_first_pass": { "threshold_0_75": high, "own_threshold": lower },
        "passes": passes.iter().map(|p| json!({
            "classes": p.report.classes.len(),
            "channel": p.report.channels.get(K),
        })).collect::<Vec<_>>(),
    });
    Ok((checks, data, panels))
}

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let mm = multimodal(options)?;
    let rule = concord_envs::conflict_rule(concord_envs::Env::spec(&mm.env), &mm.data)
        .map_err(|e| e.to_string())?;
    let mut checks = Vec::new();
    let mut panels = vec![action_panel("(a) multi-modal demonstrations", &mm.data, K)];
    let mut configurations = serde_json::Map::new();
    for configuration in Configuration::BOTH {
        let (c, d, p) = judged(&mm, &rule, configuration, options)?;
        checks.extend(c);
        configurations.insert(configuration.name().into(), d);
        panels.extend(p);
    }
    oc_figures::draw_over(&mut panels, &outline(mm.modes)?);
    Ok(Reproduced {
        parameters: parameters(options.quick, &format!("Fixed({THRESHOLD})"), PASSES),
        data: json!({
            "rows": mm.data.len(),
            "modes": mm.names(),
            "configurations": configurations,
        }),
        figure: Some(Figure {
            name: "figB_2".into(),
            title: "Fig. B.2: Option Classes applied repeatedly with a high threshold (0.75), multi-modal data, a_x (thesis configuration, then default)".into(),
            columns: 3,
            panels,
        }),
        checks,
        recorded: Vec::new(),
    })
}
