//! Thesis Fig. B.2: Fig. B.1's multi-modal data (`fig_b1.rs`), the Option Class algorithm
//! applied four times in a row with a high fixed threshold (0.75), each pass on the previous
//! pass' output, to see whether the conflicts get corrected progressively.
//!
//! The thesis: they are not; the first pass changes a fairly large region, the later ones
//! only little. (The thesis also saw two distinct areas of very different action values
//! in the result; here the split replacement gives every class a left and a right part by
//! design, so that is not a finding and is not checked.) Panels: (a) the demonstrations, (b)-(e) the data after passes 1-4.

use concord_options::{OptionClassConfig, Threshold};
use concord_plot::Figure;
use serde_json::json;

use super::fig_b1::{K, auto_passes, mode_names, multimodal, pairs_per_mode, parameters, repeated};
use super::oc_figures::{self, action_panel};
use super::{Check, Options, Reproduced};

/// The thesis' raised threshold.
const THRESHOLD: f64 = 0.75;

const PASSES: usize = 4;

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let mm = multimodal()?;
    let config = OptionClassConfig {
        threshold: Threshold::Fixed(THRESHOLD),
        ..oc_figures::split_config(options.quick)
    };
    let rule = concord_envs::conflict_rule(concord_envs::Env::spec(&mm.env), &mm.data)
        .map_err(|e| e.to_string())?;
    let passes = repeated(&mm.data, &config, PASSES)?;
    let changed: Vec<usize> = passes.iter().map(|p| p.report.changed_in(K)).collect();
    let after: Vec<Vec<usize>> = passes
        .iter()
        .map(|p| pairs_per_mode(&mm, &p.data, &rule))
        .collect::<Result<_, _>>()?;
    let later_max = changed[1..].iter().copied().max().unwrap_or(0);
    let auto = auto_passes(&mm, options.quick)?;
    let region = |c: &concord_options::Cleaned| {
        let ch = &c.report.channels[K];
        ch.clustered_rows()
    };
    let (high, automatic) = (region(&passes[0]), region(&auto[0]));
    let left: usize = after[PASSES - 1].iter().sum();
    let checks = vec![
        Check::new(
            "the first pass changes a fairly large region, the later ones only a little: a_x values changed per pass",
            json!(changed),
            "pass 1 > 0 and every later pass <= half of pass 1",
            changed[0] > 0 && 2 * later_max <= changed[0],
        ),
        Check::new(
            "(b) the raised threshold selects a smaller region than the automatic one (B.1) in the first pass: rows selected with hysteresis",
            json!({ "threshold_0_75": high, "automatic": automatic }),
            "0.75 < automatic",
            high < automatic,
        ),
    ];
    let mut panels = vec![action_panel("(a) multi-modal demonstrations", &mm.data, K)];
    for (p, pass) in passes.iter().enumerate() {
        let letter = ['b', 'c', 'd', 'e'][p];
        panels.push(action_panel(
            &format!("({letter}) after pass {} (threshold {THRESHOLD})", p + 1),
            &pass.data,
            K,
        ));
    }
    Ok(Reproduced {
        parameters: parameters(options.quick, &format!("Fixed({THRESHOLD})"), PASSES),
        data: json!({
            "rows": mm.data.len(),
            "modes": mode_names(),
            "changed_per_pass": changed,
            "pairs_after_each_pass": after,
            "pairs_left_after_last_pass": left,
            "selected_first_pass": { "threshold_0_75": high, "automatic": automatic },
            "passes": passes.iter().map(|p| json!({
                "classes": p.report.classes.len(),
                "channel": p.report.channels[K],
            })).collect::<Vec<_>>(),
        }),
        figure: Some(Figure {
            name: "figB_2".into(),
            title: "Fig. B.2: Option Classes applied repeatedly with a high threshold (0.75), multi-modal data, a_x".into(),
            columns: 3,
            panels,
        }),
        checks,
        recorded: Vec::new(),
    })
}
