//! Thesis Fig. B.1: multi-modal conflicting data, the Option Class algorithm applied
//! repeatedly, each pass on the previous pass' corrected data.
//!
//! The thesis' dataset had one dominant conflict region in the centre and weaker ones to the
//! right and left. `concord-envs` has one obstacle per world, so the dataset here is built
//! from three Obstacle2D worlds that share the arena (and so one state space and spec):
//! the default centre obstacle with 12 demonstrations, and two small obstacles (half-width
//! 0.06) with 6 each, one low on the left at (0.2, 0.4) and one high on the
//! right at (0.8, 0.7), each with a narrow start interval (0.04 wide) below it, so that
//! their left- and right-going demonstrations cross. Half of every world's demonstrations
//! pass their obstacle on the left, half on the right, so each obstacle makes its own
//! conflict region, the centre one the largest.
//!
//! Panels: (a) the demonstrations; (b) the uncertainty of pass 1; (c) the data after pass 1;
//! (d) the uncertainty of pass 2 (on (c)); (e) the data after pass 2.

use concord_data::Dataset;
use concord_data::progress::Silent;
use concord_envs::{
    DemonstratorConfig, Env, Obstacle2D, Obstacle2DConfig, Side, record_demonstrations,
    trajectories_to_dataset,
};
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use concord_options::{Cleaned, OptionClassConfig, PairRule, option_classes};
use concord_plot::{Figure, Layer};
use serde_json::{Value, json};

use super::oc_figures::{
    self, action_panel, cached, changed_layer, changed_rows, conflict_rows, normalised_scores,
    round, score_scale, state_panel,
};
use super::{Check, Configuration, ConfigurationPart, Options, Recorded, Reproduced};

/// The lateral action.
pub(super) const K: usize = 0;

/// One world of the multi-modal dataset: `per_side` demonstrations pass its obstacle on the
/// left, as many on the right (so every region is sure to hold crossing, conflicting pairs).
struct Mode {
    name: &'static str,
    centre: [f64; 2],
    half_width: f64,
    start_x: [f64; 2],
    per_side: usize,
}

const MODES: [Mode; 3] = [
    Mode {
        name: "centre",
        centre: [0.5, 0.5],
        half_width: 0.1,
        start_x: [0.4, 0.6],
        per_side: 6,
    },
    Mode {
        name: "left",
        centre: [0.2, 0.4],
        half_width: 0.06,
        start_x: [0.18, 0.22],
        per_side: 3,
    },
    Mode {
        name: "right",
        centre: [0.8, 0.7],
        half_width: 0.06,
        start_x: [0.78, 0.82],
        per_side: 3,
    },
];

impl Mode {
    /// The world of this mode: the default arena with its obstacle and start interval.
    fn world(&self) -> Result<Obstacle2D, String> {
        Obstacle2D::new(Obstacle2DConfig {
            obstacle_centre: self.centre,
            obstacle_half_width: self.half_width,
            start_x: self.start_x,
            ..Obstacle2DConfig::default()
        })
        .map_err(|e| e.to_string())
    }
}

/// The multi-modal dataset, the environment whose spec it shares, and each row's mode.
pub(super) struct MultiModal {
    pub data: Dataset,
    pub env: Obstacle2D,
    pub mode: Vec<usize>,
}

/// Builds the dataset: mode `m` records its left-going demonstrations with seed `1 + 2m`,
/// its right-going ones with `2 + 2m`.
pub(super) fn multimodal() -> Result<MultiModal, String> {
    let mut trajectories = Vec::new();
    let mut modes = Vec::new();
    let mut env = None;
    for (m, mode) in MODES.iter().enumerate() {
        let world = mode.world()?;
        for (s, side) in [Side::Left, Side::Right].into_iter().enumerate() {
            let fixed = world
                .demonstrator(DemonstratorConfig::fixed(side))
                .map_err(|e| e.to_string())?;
            let seed = 1 + 2 * m as u64 + s as u64;
            for d in record_demonstrations(&world, &fixed, mode.per_side, seed)
                .map_err(|e| e.to_string())?
            {
                modes.extend(std::iter::repeat_n(m, d.trajectory.actions().len()));
                trajectories.push(d.trajectory);
            }
        }
        env.get_or_insert(world);
    }
    let env = env.ok_or("no modes")?;
    let data = trajectories_to_dataset(env.spec(), &trajectories).map_err(|e| e.to_string())?;
    if data.len() != modes.len() {
        return Err(format!(
            "{} rows but {} mode labels",
            data.len(),
            modes.len()
        ));
    }
    Ok(MultiModal {
        data,
        env,
        mode: modes,
    })
}

/// Opposing pairs of the lateral action left in `data`, per mode (conflict rows of the
/// original, judged again on `data`).
pub(super) fn pairs_per_mode(
    mm: &MultiModal,
    data: &Dataset,
    rule: &PairRule,
) -> Result<Vec<usize>, String> {
    let normaliser = concord_data::Normaliser::fit(mm.data.states()).map_err(|e| e.to_string())?;
    let pairs =
        concord_options::opposing_pairs(data, &normaliser, rule, K).map_err(|e| e.to_string())?;
    let mut per = vec![0; MODES.len()];
    // A pair across modes counts for its first row's mode.
    for (i, _) in pairs {
        per[mm.mode[i]] += 1;
    }
    Ok(per)
}

/// The mode names, in the order of [`pairs_per_mode`].
pub(super) fn mode_names() -> Vec<&'static str> {
    MODES.iter().map(|m| m.name).collect()
}

/// `passes` repeated passes, each on the previous output; returns the datasets after each.
pub(super) fn repeated(
    data: &Dataset,
    config: &OptionClassConfig,
    passes: usize,
) -> Result<Vec<Cleaned>, String> {
    let mut out: Vec<Cleaned> = Vec::new();
    for _ in 0..passes {
        let input = out.last().map_or(data, |c| &c.data);
        out.push(option_classes(input, config, &Silent).map_err(|e| e.to_string())?);
    }
    Ok(out)
}

static AUTO: OnceLock<Mutex<HashMap<bool, Arc<Vec<Cleaned>>>>> = OnceLock::new();
static THESIS: OnceLock<Mutex<HashMap<bool, Arc<Vec<Cleaned>>>>> = OnceLock::new();

/// B.1's two passes with `configuration`'s own threshold (B.2 compares its first pass with
/// them).
pub(super) fn own_passes(
    mm: &MultiModal,
    quick: bool,
    configuration: Configuration,
) -> Result<Arc<Vec<Cleaned>>, String> {
    let cell = match configuration {
        Configuration::Thesis => &THESIS,
        Configuration::Default => &AUTO,
    };
    cached(cell, quick, || {
        repeated(
            &mm.data,
            &oc_figures::split_configured(configuration, quick),
            2,
        )
    })
}

/// The three worlds' obstacles (black) and the goal line (green), for every panel.
pub(super) fn outline() -> Result<Vec<Layer>, String> {
    let mut layers = Vec::new();
    for mode in &MODES {
        let mut drawn = oc_figures::obstacle_outline(&mode.world()?);
        if !layers.is_empty() {
            drawn.truncate(1);
        }
        layers.extend(drawn);
    }
    Ok(layers)
}

pub(super) fn parameters(quick: bool, threshold: &str, passes: usize) -> Value {
    json!({
        "environment": "three Obstacle2D worlds in one arena (see the module docs)",
        "modes": MODES.iter().map(|m| json!({
            "name": m.name, "obstacle_centre": m.centre, "half_width": m.half_width,
            "start_x": m.start_x, "left_and_right_each": m.per_side,
        })).collect::<Vec<_>>(),
        "seeds": "mode m: left-going demonstrations seed 1 + 2m, right-going 2 + 2m",
        "option_classes": format!("OptionClassConfig::thesis(1) and OptionClassConfig::default() (seed 1), split network, threshold {threshold}"),
        "training": format!("{:?}", oc_figures::training(quick)),
        "passes": passes,
    })
}

/// One configuration's two passes: checks, recorded values, data and panels (b)-(e).
fn judged(
    mm: &MultiModal,
    rule: &PairRule,
    configuration: Configuration,
    quick: bool,
) -> Result<ConfigurationPart, String> {
    let c = configuration.name();
    let passes = own_passes(mm, quick, configuration)?;
    // Pass 2 runs on pass 1's output, which has the same rows: both score maps are per row
    // of `mm.data`.
    let first_scores = normalised_scores(&passes[0], K);
    let second_scores = normalised_scores(&passes[1], K);
    let after: Vec<Vec<usize>> = passes
        .iter()
        .map(|p| pairs_per_mode(mm, &p.data, rule))
        .collect::<Result<_, _>>()?;
    let weaker_left: usize = after[0][1..].iter().sum();
    let outcome = concord_options::correction_outcome(&mm.data, &passes[1].data, rule)
        .map_err(|e| e.to_string())?;
    let final_pairs: usize = after[1].iter().sum();
    let single_pass = match configuration {
        // The thesis' Appendix B: one pass with its fixed threshold fixes the dominant
        // region and leaves the weaker ones.
        Configuration::Thesis => Check::new(
            "(c) one pass corrects the dominant centre but leaves weaker regions conflicting (Appendix B's failure): opposing pairs after pass 1, centre and the two weaker regions",
            json!({ "centre": after[0][0], "weaker": weaker_left }),
            "centre = 0 and weaker > 0",
            after[0][0] == 0 && weaker_left > 0,
        ),
        // Concord's claim (SPEC §7, beyond the thesis): every region in one pass.
        Configuration::Default => Check::new(
            "(c) one pass corrects every region, the weaker ones included (Concord's claim beyond the thesis): opposing pairs after pass 1, all modes",
            json!(after[0]),
            "= 0 in every mode",
            after[0].iter().all(|&p| p == 0),
        ),
    };
    let checks = vec![
        single_pass.of(configuration).thesis("B.1 (c): the weaker regions remain after the first pass"),
        Check::new(
            "(e) applied repeatedly, the algorithm corrects every region: opposing a_x pairs left after pass 2, all modes",
            json!(after[1]),
            "= 0 in every mode",
            final_pairs == 0,
        )
        .of(configuration)
        .thesis("B.1 (e): all regions corrected after the second pass"),
        oc_figures::honest_check(
            "(e) after pass 2 the corrected rows are actions demonstrated near them: invented and stalled rows",
            &outcome,
        )
        .of(configuration),
    ];
    let recorded = vec![Recorded::new(
        format!("[{c}] a_x values changed by pass 2"),
        passes[1].report.changed_in(K),
        "shown to tell whether pass 2 had anything left to do",
    )];
    let mut after_1 = action_panel(&format!("{c}: (c) after pass 1"), &passes[0].data, K);
    after_1.layers.push(changed_layer(
        &mm.data,
        &changed_rows(&mm.data, &passes[0].data, K),
    ));
    let mut after_2 = action_panel(&format!("{c}: (e) after pass 2"), &passes[1].data, K);
    after_2.layers.push(changed_layer(
        &mm.data,
        &changed_rows(&passes[0].data, &passes[1].data, K),
    ));
    let panels = vec![
        state_panel(
            &format!("{c}: (b) uncertainty, pass 1"),
            &mm.data,
            "uncertainty",
            &first_scores,
            score_scale("normalised uncertainty"),
        ),
        after_1,
        state_panel(
            &format!("{c}: (d) uncertainty, pass 2 (on (c))"),
            &mm.data,
            "uncertainty",
            &second_scores,
            score_scale("normalised uncertainty"),
        ),
        after_2,
    ];
    let data = json!({
        "pairs_after_each_pass": after,
        "passes": passes.iter().map(|p| json!({
            "classes": p.report.classes.len(),
            "changed": p.report.changed_in(K),
            "channel": p.report.channels.get(K),
        })).collect::<Vec<_>>(),
    });
    Ok((checks, recorded, data, panels))
}

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let mm = multimodal()?;
    let rule = concord_envs::conflict_rule(mm.env.spec(), &mm.data).map_err(|e| e.to_string())?;
    let before = pairs_per_mode(&mm, &mm.data, &rule)?;
    // Where the first pass' uncertainty is (the thesis configuration runs the detector
    // itself): its mean over each mode's conflict rows.
    let first = own_passes(&mm, options.quick, Configuration::Thesis)?;
    let first_scores = normalised_scores(&first[0], K);
    let conflict = conflict_rows(&mm.data, &rule, K)?;
    let focus: Vec<f64> = (0..MODES.len())
        .map(|m| {
            oc_figures::mean_over(
                &first_scores,
                conflict.iter().copied().filter(|&i| mm.mode[i] == m),
            )
        })
        .collect();
    let centre_dominant = focus[0] > focus[1] && focus[0] > focus[2];
    let names = mode_names();
    let mut checks = vec![Check::new(
        "(b) the first uncertainty is dominated by the central region: mean normalised score of each mode's conflicting rows (centre, left, right)",
        json!(focus.iter().map(|&f| round(f)).collect::<Vec<_>>()),
        "centre highest",
        centre_dominant,
    )];
    let mut recorded = vec![Recorded::new(
        "opposing a_x pairs per mode before any pass (centre, left, right)",
        json!(before),
        "> 0 by construction: every world records as many left- as right-going demonstrations from one narrow start interval",
    )];
    let mut panels = vec![action_panel("(a) multi-modal demonstrations", &mm.data, K)];
    let mut configurations = serde_json::Map::new();
    for configuration in Configuration::BOTH {
        let (c, r, d, p) = judged(&mm, &rule, configuration, options.quick)?;
        checks.extend(c);
        recorded.extend(r);
        configurations.insert(configuration.name().into(), d);
        panels.extend(p);
    }
    oc_figures::draw_over(&mut panels, &outline()?);
    Ok(Reproduced {
        parameters: parameters(options.quick, "thesis: Fixed(0.5); default: Auto (Otsu)", 2),
        data: json!({
            "rows": mm.data.len(),
            "modes": names,
            "pairs_before": before,
            "first_pass_focus": focus.iter().map(|&f| round(f)).collect::<Vec<_>>(),
            "configurations": configurations,
        }),
        figure: Some(Figure {
            name: "figB_1".into(),
            title:
                "Fig. B.1: Option Classes applied repeatedly to multi-modal Obstacle2D data, a_x (thesis configuration, then default)"
                    .into(),
            columns: 3,
            panels,
        }),
        checks,
        recorded,
    })
}
