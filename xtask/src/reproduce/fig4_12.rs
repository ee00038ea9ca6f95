//! Thesis Fig. 4.12 and the per-set pattern of Table 4.4: a dataset whose conflicts form one
//! region is resolved more often than one with a lone conflicting trajectory apart from the
//! main region, because the uncertainty network gives the lone trajectory's conflicts a
//! lower uncertainty and the threshold misses them (thesis §4.4, sets 4 and 5).
//!
//! Both datasets share the arena of Fig. B.1 ([`super::fig_b1::worlds`]): the default centre
//! obstacle with 6 demonstrations passing on each side (the main conflict region), and a
//! small obstacle at (0.8, 0.7) whose 6 demonstrations start below it: 5 pass it on the
//! left from starts in [0.8, 0.82], the sixth starts left of them, in [0.78, 0.79]. In
//! **set 4** the sixth passes on the right, across the others' paths: a lone conflicting
//! trajectory. In **set 5** it passes on the left with them: the conflicts form one region. Each set is cleaned once
//! per detector seed with both configurations and judged by `correction_outcome`.
//!
//! Panels: (a)/(b) the two sets' lateral actions; (c)/(d) the thesis configuration's
//! normalised uncertainty (detector seed 1); (e)-(h) each configuration's result on each set
//! (seed 1), changed rows marked.

use std::collections::BTreeSet;

use concord_data::progress::Silent;
use concord_envs::Env;
use concord_options::{Cleaned, OptionClassConfig, Outcome, PairRule, correction_outcome};
use concord_plot::{Figure, Panel};
use serde_json::{Value, json};

use super::fig_b1::{CENTRE, K, Mode, MultiModal, outline, worlds};
use super::oc_figures::{
    self, action_panel, changed_layer, changed_rows, conflict_rows, honest_check, mean_over, round,
    score_scale, state_panel,
};
use super::{Check, Configuration, Options, Recorded, Reproduced};

/// The second obstacle, apart from the centre: 5 demonstrations pass it on the left,
/// starting in the right part of the interval below it.
const APART: Mode = apart("apart", [0.8, 0.82], [5, 0]);

/// The second obstacle's world named `name`, with starts in `start_x` and `sides` (left,
/// right) demonstrations.
const fn apart(name: &'static str, start_x: [f64; 2], sides: [usize; 2]) -> Mode {
    Mode {
        name,
        centre: [0.8, 0.7],
        half_width: 0.06,
        start_x,
        sides,
        speed: 1.0,
    }
}

/// The sixth demonstration below the second obstacle, starting left of the other five and
/// passing on `sides`' side: in set 4 on the right, across their paths.
const fn sixth(sides: [usize; 2]) -> Mode {
    apart("lone", [0.78, 0.79], sides)
}

/// Set 4: one trajectory apart from the main region conflicts with its 5 neighbours.
const LONE: [Mode; 3] = [CENTRE, APART, sixth([0, 1])];
/// Set 5: the same worlds, the sixth trajectory on its neighbours' side: the conflicts form
/// one region.
const ONE_REGION: [Mode; 3] = [CENTRE, APART, sixth([1, 0])];

/// The detector seeds ("runs") of the full reproduction, as in Table 4.4.
const DETECTOR_SEEDS: [u64; 5] = [1, 2, 3, 4, 5];

/// The thesis' Table 4.4, single-run: set 4 (a lone trajectory) 1 of 5, set 5 (one region)
/// 4 of 5.
const THESIS_PATTERN: &str = "set 4 (lone trajectory) 1/5, set 5 (one region) 4/5";

/// One set's passes, one per detector seed, and their verdicts.
struct Runs<'a> {
    set: &'a MultiModal,
    /// The set's judge.
    rule: &'a PairRule,
    passes: Vec<Cleaned>,
    outcomes: Vec<Outcome>,
}

/// What the checks on both sets read: successes and pairs left per run, of the verdicts
/// `set4` and `set5`.
fn tally(set4: &[Outcome], set5: &[Outcome]) -> (usize, usize, Value) {
    let successes = |o: &[Outcome]| o.iter().filter(|o| o.success).count();
    let left = |o: &[Outcome]| o.iter().map(|o| o.remaining).collect::<Vec<_>>();
    let (s4, s5) = (successes(set4), successes(set5));
    let n = set4.len();
    let value = json!({
        "set4": format!("{s4} of {n}"),
        "set5": format!("{s5} of {n}"),
        "set4_pairs_left": left(set4),
        "set5_pairs_left": left(set5),
    });
    (s4, s5, value)
}

/// [`tally`] of the uncleaned data, once per run: nothing resolved, every pair left.
fn uncleaned(runs: &Runs<'_>) -> Result<Vec<Outcome>, String> {
    let outcome =
        correction_outcome(&runs.set.data, &runs.set.data, runs.rule).map_err(|e| e.to_string())?;
    Ok(vec![outcome; runs.outcomes.len()])
}

/// `set`'s passes under `configuration`, one per seed, judged by `rule` (the set's).
fn runs<'a>(
    set: &'a MultiModal,
    rule: &'a PairRule,
    configuration: Configuration,
    seeds: &[u64],
    options: &Options,
) -> Result<Runs<'a>, String> {
    let mut passes = Vec::new();
    let mut outcomes = Vec::new();
    for &seed in seeds {
        let config = OptionClassConfig {
            seed,
            ..oc_figures::split_configured(configuration, options.quick)
        };
        let cleaned = concord_options::option_classes(&set.data, &config, &Silent)
            .map_err(|e| e.to_string())?;
        outcomes
            .push(correction_outcome(&set.data, &cleaned.data, rule).map_err(|e| e.to_string())?);
        passes.push(cleaned);
    }
    Ok(Runs {
        set,
        rule,
        passes,
        outcomes,
    })
}

fn rule(set: &MultiModal) -> Result<PairRule, String> {
    concord_envs::conflict_rule(set.env.spec(), &set.data).map_err(|e| e.to_string())
}

/// The mean normalised uncertainty of the centre's and of the lone trajectory's
/// conflicting rows (`conflict`, of `set`) in `cleaned`'s pass, and how many of the lone
/// trajectory's rows conflict (`None` means when there are none).
fn focus(set: &MultiModal, conflict: &BTreeSet<usize>, cleaned: &Cleaned) -> Value {
    let scores = oc_figures::normalised_scores(cleaned, K);
    let of = |m: usize| conflict.iter().copied().filter(move |&i| set.mode[i] == m);
    let lone = of(2).count();
    let mean = |m: usize| (lone > 0 || m == 0).then(|| round(mean_over(&scores, of(m))));
    json!({ "centre": mean(0), "lone": mean(2), "lone_rows_in_conflict": lone })
}

/// Whether a [`focus`] shows the lone trajectory in conflict and scored below the centre.
fn lower_for_the_lone(focus: &Value) -> bool {
    match (focus["centre"].as_f64(), focus["lone"].as_f64()) {
        (Some(centre), Some(lone)) => lone < centre,
        _ => false,
    }
}

/// An after-panel of `runs`' first pass with its changed rows.
fn after_panel(title: &str, runs: &Runs<'_>) -> Panel {
    let data = &runs.passes[0].data;
    let mut panel = action_panel(title, data, K);
    panel.layers.push(changed_layer(
        &runs.set.data,
        &changed_rows(&runs.set.data, data, K),
    ));
    panel
}

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let seeds: &[u64] = if options.quick {
        &DETECTOR_SEEDS[..2]
    } else {
        &DETECTOR_SEEDS
    };
    let n = seeds.len();
    // Each set drawn (and its judge made) once; both configurations and every seed see the
    // same data.
    let lone = worlds(&LONE, options)?;
    let one_region = worlds(&ONE_REGION, options)?;
    let (lone_rule, one_region_rule) = (rule(&lone)?, rule(&one_region)?);
    let before = super::fig_b1::pairs_per_mode(&lone, &lone.data, &lone_rule)?;
    let mut checks = Vec::new();
    let mut recorded = vec![Recorded::new(
        "set 4: opposing a_x pairs before cleaning (centre, apart, lone; a pair counts for its first row's world)",
        json!(before),
        "shown, not judged: the worlds are built so that the centre's and the lone trajectory's demonstrations cross",
    )];
    let mut panels = vec![
        action_panel("(a) set 4: a lone conflicting trajectory", &lone.data, K),
        action_panel("(b) set 5: one conflict region", &one_region.data, K),
    ];
    let mut configurations = serde_json::Map::new();
    for configuration in Configuration::BOTH {
        let c = configuration.name();
        let set4 = runs(&lone, &lone_rule, configuration, seeds, options)?;
        let set5 = runs(&one_region, &one_region_rule, configuration, seeds, options)?;
        let (s4, s5, measured) = tally(&set4.outcomes, &set5.outcomes);
        let (_, _, uncorrected) = tally(&uncleaned(&set4)?, &uncleaned(&set5)?);
        let check = match configuration {
            Configuration::Thesis => Check::new(
                "the set with a lone conflicting trajectory is resolved less often than the set whose conflicts form one region: single-run successes over detector seeds",
                measured,
                "set 4 < set 5",
                s4 < s5,
            ),
            Configuration::Default => Check::new(
                "both sets are resolved in every run, the lone trajectory's included (Concord's claim beyond the thesis): single-run successes over detector seeds",
                measured,
                format!("set 4 = set 5 = {n} of {n}"),
                s4 == n && s5 == n,
            ),
        };
        checks.push(
            check
                .uncorrected(uncorrected)
                .of(configuration)
                .thesis(THESIS_PATTERN),
        );
        checks.push(
            honest_check(
                "set 4: the corrected rows are actions demonstrated near them (detector seed 1): invented and stalled rows",
                &set4.outcomes[0],
            )
            .of(configuration),
        );
        if configuration == Configuration::Thesis {
            // The mechanism the thesis gives: the lone trajectory's conflicts score lower.
            let conflict = conflict_rows(&lone.data, &lone_rule, K)?;
            let per_seed: Vec<Value> = set4
                .passes
                .iter()
                .map(|p| focus(&lone, &conflict, p))
                .collect();
            let lower = per_seed.iter().filter(|f| lower_for_the_lone(f)).count();
            checks.push(Check::new(
                "set 4: the uncertainty network gives the lone trajectory's conflicts a lower uncertainty than the main region's: mean normalised score of the conflicting rows per detector seed",
                json!(per_seed),
                format!("lone rows in conflict > 0 and lone < centre in {n} of {n}"),
                lower == n,
            ));
            panels.push(state_panel(
                "(c) set 4: normalised uncertainty (seed 1)",
                &set4.set.data,
                "uncertainty",
                &oc_figures::normalised_scores(&set4.passes[0], K),
                score_scale("normalised uncertainty"),
            ));
            panels.push(state_panel(
                "(d) set 5: normalised uncertainty (seed 1)",
                &set5.set.data,
                "uncertainty",
                &oc_figures::normalised_scores(&set5.passes[0], K),
                score_scale("normalised uncertainty"),
            ));
        }
        let leaving = |r: &Runs<'_>| r.outcomes.iter().filter(|o| o.remaining > 0).count();
        recorded.push(Recorded::new(
            format!("[{c}] runs that leave opposing pairs (the thesis' own notion of a failure), set 4 and set 5"),
            json!({ "set4": format!("{} of {n}", leaving(&set4)), "set5": format!("{} of {n}", leaving(&set5)) }),
            "the thesis' success reads pairs only; the check above reads Concord's judge (pairs, invented, stalled, changes outside), and this view was chosen after seeing the quick run, so it is not judged",
        ));
        recorded.push(Recorded::new(
            format!("[{c}] a_x values changed per run, set 4 and set 5"),
            json!({
                "set4": set4.passes.iter().map(|p| p.report.changed_in(K)).collect::<Vec<_>>(),
                "set5": set5.passes.iter().map(|p| p.report.changed_in(K)).collect::<Vec<_>>(),
            }),
            "shown to tell a run that changed nothing from one that changed the wrong rows",
        ));
        panels.push(after_panel(&format!("{c}: set 4 after (seed 1)"), &set4));
        panels.push(after_panel(&format!("{c}: set 5 after (seed 1)"), &set5));
        configurations.insert(
            c.into(),
            json!({
                "set4": runs_json(&set4),
                "set5": runs_json(&set5),
            }),
        );
    }
    oc_figures::draw_over(&mut panels, &outline(&LONE)?);
    Ok(Reproduced {
        parameters: json!({
            "worlds": "Fig. B.1's arena: the default obstacle (6 left, 6 right) and one at (0.8, 0.7), half-width 0.06: 5 demonstrations from x in [0.8, 0.82] pass it on the left, a sixth from [0.78, 0.79]",
            "set4_sixth": "passes on the right",
            "set5_sixth": "passes on the left",
            "seeds": "world m: left-going demonstrations seed 1 + 2m, right-going 2 + 2m",
            "detector_seeds": seeds,
            "option_classes": "OptionClassConfig::thesis and ::default(), split network, seed = detector seed",
            "training": format!("{:?}", oc_figures::training(options.quick)),
        }),
        data: json!({
            "rows": { "set4": lone.data.len() },
            "pairs_before_set4": before,
            "configurations": configurations,
        }),
        figure: Some(Figure {
            name: "fig4_12".into(),
            title: "Fig. 4.12: a lone conflicting trajectory (set 4) against one conflict region (set 5), a_x".into(),
            columns: 2,
            panels,
        }),
        checks,
        recorded,
    })
}

fn runs_json(runs: &Runs<'_>) -> Value {
    json!({
        "rows": runs.set.data.len(),
        "outcomes": runs.outcomes.iter().map(oc_figures::outcome_json).collect::<Vec<_>>(),
    })
}
