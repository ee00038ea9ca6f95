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
//! The weaker regions are weaker in kind, as the thesis describes them (§4.4: a region of
//! `+1` against `-1` is found, one of smaller actions may be ignored): their demonstrators
//! move at [`WEAK_SPEED`] of the centre's (the same paths in smaller steps), so their
//! conflicting lateral actions are about `±0.6` against the centre's `±1` and their
//! aleatoric variance about a third of the centre's. (Until 22 Dec 2026 every world moved at
//! full speed; one pass of the thesis' threshold then cleared all three regions, and
//! Appendix B's failure did not occur.)
//!
//! Panels: (a) the demonstrations; (b) the uncertainty of pass 1; (c) the data after pass 1;
//! (d) the uncertainty of pass 2 (on (c)); (e) the data after pass 2.

use concord_data::Dataset;
use concord_data::progress::Silent;
use concord_envs::{
    Demonstrator, DemonstratorConfig, Env, EnvSpec, Expert, Obstacle2D, Obstacle2DConfig,
    ObstacleExpert, Side, record_demonstrations, trajectories_to_dataset,
};
use std::sync::{Arc, OnceLock};

use concord_options::{Cleaned, OptionClassConfig, PairRule, option_classes};
use concord_plot::{Figure, Layer};
use serde_json::{Value, json};

use super::oc_figures::{
    self, Cache, action_panel, cached, changed_layer, changed_rows, conflict_rows,
    normalised_scores, round, score_scale, state_panel,
};
use super::{Check, Configuration, ConfigurationPart, Options, Recorded, Reproduced};

/// The lateral action.
pub(super) const K: usize = 0;

/// One world of a multi-modal dataset: `sides[0]` demonstrations pass its obstacle on the
/// left, `sides[1]` on the right (B.1: as many on each, so every region is sure to hold
/// crossing, conflicting pairs).
pub(super) struct Mode {
    pub name: &'static str,
    pub centre: [f64; 2],
    pub half_width: f64,
    pub start_x: [f64; 2],
    pub sides: [usize; 2],
    /// Its demonstrators' speed, a fraction of the expert's.
    pub speed: f64,
}

/// The weaker worlds' demonstrators' speed (fixed before measuring: below the judge's
/// magnitude bar of 0.5 their pairs would not count; at 0.6 their lateral actions' variance
/// is 0.36 of the centre's, under the thesis' threshold of 0.5 on the normalised scores).
const WEAK_SPEED: f64 = 0.6;

/// The main conflict region: the default obstacle, 6 demonstrations passing on each side
/// (Fig. 4.12's too).
pub(super) const CENTRE: Mode = Mode {
    name: "centre",
    centre: [0.5, 0.5],
    half_width: 0.1,
    start_x: [0.4, 0.6],
    sides: [6, 6],
    speed: 1.0,
};

const MODES: [Mode; 3] = [
    CENTRE,
    Mode {
        name: "left",
        centre: [0.2, 0.4],
        half_width: 0.06,
        start_x: [0.18, 0.22],
        sides: [3, 3],
        speed: WEAK_SPEED,
    },
    Mode {
        name: "right",
        centre: [0.8, 0.7],
        half_width: 0.06,
        start_x: [0.78, 0.82],
        sides: [3, 3],
        speed: WEAK_SPEED,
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

/// An expert moving at `speed` times its own: the same path in smaller steps.
struct Paced {
    expert: ObstacleExpert,
    speed: f64,
}

impl Expert for Paced {
    fn spec(&self) -> &EnvSpec {
        self.expert.spec()
    }

    fn action(&self, state: &[f64], side: Side) -> Vec<f64> {
        let action = self.expert.action(state, side);
        action.into_iter().map(|a| a * self.speed).collect()
    }
}

/// A multi-modal dataset, the environment whose spec it shares, its worlds and each row's
/// world (mode).
pub(super) struct MultiModal {
    pub data: Dataset,
    pub env: Obstacle2D,
    pub modes: &'static [Mode],
    pub mode: Vec<usize>,
}

impl MultiModal {
    /// The mode names, in the order of [`pairs_per_mode`].
    pub fn names(&self) -> Vec<&'static str> {
        self.modes.iter().map(|m| m.name).collect()
    }
}

/// B.1's dataset ([`MODES`]).
pub(super) fn multimodal(options: &Options) -> Result<MultiModal, String> {
    worlds(&MODES, options)
}

/// The dataset of `modes`: mode `m` records its left-going demonstrations with seed
/// `1 + 2m`, its right-going ones with `2 + 2m`.
pub(super) fn worlds(modes: &'static [Mode], options: &Options) -> Result<MultiModal, String> {
    let mut trajectories = Vec::new();
    let mut labels = Vec::new();
    let mut env = None;
    for (m, mode) in modes.iter().enumerate() {
        let world = mode.world()?;
        for (s, side) in [Side::Left, Side::Right].into_iter().enumerate() {
            let config = DemonstratorConfig::fixed(side);
            let expert = world.demonstrator(config).map_err(|e| e.to_string())?;
            let paced = Paced {
                expert: expert.expert().clone(),
                speed: mode.speed,
            };
            let fixed = Demonstrator::new(paced, config).map_err(|e| e.to_string())?;
            let seed = 1 + 2 * m as u64 + s as u64;
            let recorded =
                record_demonstrations(&world, &fixed, mode.sides[s], options.data_seed(seed))
                    .map_err(|e| e.to_string())?;
            for d in recorded {
                labels.extend(std::iter::repeat_n(m, d.trajectory.actions().len()));
                trajectories.push(d.trajectory);
            }
        }
        env.get_or_insert(world);
    }
    let env = env.ok_or("no modes")?;
    let data = trajectories_to_dataset(env.spec(), &trajectories).map_err(|e| e.to_string())?;
    if data.len() != labels.len() {
        return Err(format!(
            "{} rows but {} mode labels",
            data.len(),
            labels.len()
        ));
    }
    Ok(MultiModal {
        data,
        env,
        modes,
        mode: labels,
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
    let mut per = vec![0; mm.modes.len()];
    // A pair across modes counts for its first row's mode.
    for (i, _) in pairs {
        per[mm.mode[i]] += 1;
    }
    Ok(per)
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

static AUTO: Cache<Vec<Cleaned>> = OnceLock::new();
static THESIS: Cache<Vec<Cleaned>> = OnceLock::new();

/// B.1's two passes with `configuration`'s own threshold (B.2 compares its first pass with
/// them).
pub(super) fn own_passes(
    mm: &MultiModal,
    options: &Options,
    configuration: Configuration,
) -> Result<Arc<Vec<Cleaned>>, String> {
    let cell = match configuration {
        Configuration::Thesis => &THESIS,
        Configuration::Default => &AUTO,
    };
    cached(cell, options, || {
        repeated(
            &mm.data,
            &oc_figures::split_configured(configuration, options.quick),
            2,
        )
    })
}

/// The worlds' obstacles (black) and the goal line (green), for every panel.
pub(super) fn outline(modes: &[Mode]) -> Result<Vec<Layer>, String> {
    let mut layers = Vec::new();
    for mode in modes {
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
            "start_x": m.start_x, "left_and_right": m.sides, "speed": m.speed,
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
    before: &[usize],
    rule: &PairRule,
    configuration: Configuration,
    options: &Options,
) -> Result<ConfigurationPart, String> {
    let c = configuration.name();
    let passes = own_passes(mm, options, configuration)?;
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
        )
        .uncorrected(json!({ "centre": before[0], "weaker": before[1..].iter().sum::<usize>() })),
        // Concord's claim (SPEC §7, beyond the thesis): every region in one pass.
        Configuration::Default => Check::new(
            "(c) one pass corrects every region, the weaker ones included (Concord's claim beyond the thesis): opposing pairs after pass 1, all modes",
            json!(after[0]),
            "= 0 in every mode",
            after[0].iter().all(|&p| p == 0),
        )
        .uncorrected(before),
    };
    let checks = vec![
        single_pass.of(configuration).thesis("B.1 (c): the weaker regions remain after the first pass"),
        Check::new(
            "(e) applied repeatedly, the algorithm corrects every region: opposing a_x pairs left after pass 2, all modes",
            json!(after[1]),
            "= 0 in every mode",
            final_pairs == 0,
        )
        .uncorrected(before)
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
    let mm = multimodal(options)?;
    let rule = concord_envs::conflict_rule(mm.env.spec(), &mm.data).map_err(|e| e.to_string())?;
    let before = pairs_per_mode(&mm, &mm.data, &rule)?;
    // Where the first pass' uncertainty is (the thesis configuration runs the detector
    // itself): its mean over each mode's conflict rows.
    let first = own_passes(&mm, options, Configuration::Thesis)?;
    let first_scores = normalised_scores(&first[0], K);
    let conflict = conflict_rows(&mm.data, &rule, K)?;
    let focus: Vec<f64> = (0..mm.modes.len())
        .map(|m| {
            oc_figures::mean_over(
                &first_scores,
                conflict.iter().copied().filter(|&i| mm.mode[i] == m),
            )
        })
        .collect();
    let centre_dominant = focus[0] > focus[1] && focus[0] > focus[2];
    let names = mm.names();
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
        let (c, r, d, p) = judged(&mm, &before, &rule, configuration, options)?;
        checks.extend(c);
        recorded.extend(r);
        configurations.insert(configuration.name().into(), d);
        panels.extend(p);
    }
    oc_figures::draw_over(&mut panels, &outline(mm.modes)?);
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
