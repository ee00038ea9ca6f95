//! Thesis Figs 3.6, A.3 and A.4: conflict values and aleatoric uncertainty on sparse,
//! randomly drawn two-dimensional data (thesis §3.3.2 and Appendix A).
//!
//! Every figure has four panels: (a) the training data coloured by target, (b) the CVA's
//! per-point maximum conflict, (c) the split network's prediction and (d) its aleatoric
//! variance, all drawn at the training points as the thesis' scatter plots are.
//!
//! - Fig. 3.6: border points are 0; every point in the central square appears twice, once
//!   labelled -1 and once +1 (the thesis draws the -1 copies on top of the +1 ones).
//! - Fig. A.3: border points 0, the central square in three vertical stripes +1, -1, +1.
//! - Fig. A.4: border points 0, the central square a 2 x 2 chequerboard of +1 and -1.

use concord_plot::{Figure, Panel};
use concord_uncertainty::{SplitConfig, SplitNetwork};
use rand::RngExt;
use serde_json::{Value, json};

use super::figkit::{
    Estimate, estimate, fit, matrix, median, pick, point_max_conflicts, rms_error, round,
    shaded_panel, training,
};
use super::{Check, Options, Reproduced};

const SEED: u64 = 3;

/// The variance ratio a claim of "high uncertainty here" is held to.
const HIGH: f64 = 10.0;
/// The same for a transition between two labels that a network can fit, unlike duplicated
/// states with contradicting labels: its variance peak is lower (measured 8.8 to 19 times
/// the interior median), and the thesis sees it in only one of the transitions.
const TRANSITION_HIGH: f64 = 5.0;

/// A target pattern on the unit square.
#[derive(Clone, Copy)]
enum Pattern {
    /// Centre duplicated with -1 and +1 (Fig. 3.6).
    Conflicting,
    /// Vertical stripes +1, -1, +1 (Fig. A.3).
    Stripes,
    /// A 2 x 2 chequerboard (Fig. A.4).
    Chequerboard,
}

impl Pattern {
    /// Half the side of the central square.
    fn half_width(self) -> f64 {
        match self {
            Pattern::Conflicting => 0.2,
            Pattern::Stripes | Pattern::Chequerboard => 0.35,
        }
    }

    fn points(self, quick: bool) -> usize {
        match (self, quick) {
            (Pattern::Conflicting, _) => 200,
            (_, true) => 250,
            (_, false) => 350,
        }
    }

    fn central(self, p: [f64; 2]) -> bool {
        let h = self.half_width();
        (p[0] - 0.5).abs() <= h && (p[1] - 0.5).abs() <= h
    }

    /// The target at `p` (for [`Pattern::Conflicting`] the -1 copy).
    fn label(self, p: [f64; 2]) -> f64 {
        if !self.central(p) {
            return 0.0;
        }
        let h = self.half_width();
        match self {
            Pattern::Conflicting => -1.0,
            Pattern::Stripes => {
                let third = (p[0] - (0.5 - h)) / (2.0 * h / 3.0);
                if (1.0..2.0).contains(&third) {
                    -1.0
                } else {
                    1.0
                }
            }
            Pattern::Chequerboard => {
                if (p[0] < 0.5) == (p[1] < 0.5) {
                    1.0
                } else {
                    -1.0
                }
            }
        }
    }

    /// The segments along which the target jumps between +1 and -1, as `(from, to)`.
    fn transitions(self) -> Vec<([f64; 2], [f64; 2])> {
        let h = self.half_width();
        let (lo, hi) = (0.5 - h, 0.5 + h);
        match self {
            Pattern::Conflicting => Vec::new(),
            Pattern::Stripes => [lo + 2.0 * h / 3.0, lo + 4.0 * h / 3.0]
                .iter()
                .map(|&x| ([x, lo], [x, hi]))
                .collect(),
            Pattern::Chequerboard => vec![([0.5, lo], [0.5, hi]), ([lo, 0.5], [hi, 0.5])],
        }
    }

    /// Whether every point within `r` (probed at 8 compass offsets) has `p`'s target: far
    /// from any jump of the target.
    fn interior(self, p: [f64; 2], r: f64) -> bool {
        let here = self.label(p);
        (0..8).all(|k| {
            let angle = std::f64::consts::FRAC_PI_4 * f64::from(k);
            self.label([p[0] + r * angle.cos(), p[1] + r * angle.sin()]) == here
        })
    }
}

fn segment_distance(p: [f64; 2], (a, b): ([f64; 2], [f64; 2])) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let t = (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / (d[0] * d[0] + d[1] * d[1]))
        .clamp(0.0, 1.0);
    let (x, y) = (a[0] + t * d[0] - p[0], a[1] + t * d[1] - p[1]);
    (x * x + y * y).sqrt()
}

/// Uniform points on the unit square and their targets; for the conflicting pattern each
/// central point is followed by its +1 copy.
fn dataset(pattern: Pattern, options: &Options) -> (Vec<[f64; 2]>, Vec<f64>) {
    let quick = options.quick;
    let mut rng = concord_nn::seeded_rng(options.data_seed(SEED), pattern as u64);
    let mut states = Vec::new();
    let mut targets = Vec::new();
    for _ in 0..pattern.points(quick) {
        let p = [rng.random::<f64>(), rng.random::<f64>()];
        states.push(p);
        targets.push(pattern.label(p));
        if matches!(pattern, Pattern::Conflicting) && pattern.central(p) {
            states.push(p);
            targets.push(1.0);
        }
    }
    (states, targets)
}

struct Analysis {
    states: Vec<[f64; 2]>,
    targets: Vec<f64>,
    conflict: Vec<f64>,
    fit: Estimate,
    steps: usize,
}

fn analyse(pattern: Pattern, options: &Options) -> Result<Analysis, String> {
    let (states, targets) = dataset(pattern, options);
    let x = matrix(2, states.iter().flatten().copied().collect())?;
    let y = matrix(1, targets.clone())?;
    let conflict = point_max_conflicts(&x, &y)?.remove(0);
    let steps = if options.quick { 1500 } else { 3000 };
    let mut net = SplitNetwork::new(SplitConfig {
        training: concord_uncertainty::Training {
            batch_size: 1024,
            ..training(SEED, steps)
        },
        ..SplitConfig::default()
    });
    fit(&mut net, &x, &y)?;
    let fit = estimate(&net, &x, 0)?;
    Ok(Analysis {
        states,
        targets,
        conflict,
        fit,
        steps,
    })
}

impl Analysis {
    fn xs(&self) -> (Vec<f64>, Vec<f64>) {
        self.states.iter().map(|p| (p[0], p[1])).unzip()
    }

    fn panels(&self) -> Vec<Panel> {
        let (x, y) = self.xs();
        let axes = ("state x1", "state x2");
        // The +1 copies first, so the -1 copies lie on top as in the thesis' Fig. 3.6a.
        let mut order: Vec<usize> = (0..x.len()).collect();
        order.sort_by(|&i, &j| self.targets[j].total_cmp(&self.targets[i]));
        let ordered = |v: &[f64]| -> Vec<f64> { order.iter().map(|&i| v[i]).collect() };
        vec![
            shaded_panel(
                "(a) training data",
                axes,
                (&ordered(&x), &ordered(&y)),
                &ordered(&self.targets),
                ("target value", Some((-1.0, 1.0))),
            ),
            shaded_panel(
                "(b) conflict values (CVA)",
                axes,
                (&x, &y),
                &self.conflict,
                ("conflict value", Some((0.0, 1.0))),
            ),
            shaded_panel(
                "(c) split network prediction",
                axes,
                (&x, &y),
                &self.fit.mean,
                ("predicted value", Some((-1.0, 1.0))),
            ),
            shaded_panel(
                "(d) aleatoric UE, split network",
                axes,
                (&x, &y),
                &self.fit.variance,
                ("aleatoric variance", None),
            ),
        ]
    }

    fn parameters(&self, pattern: Pattern) -> Value {
        json!({
            "seed": SEED,
            "points": pattern.points(false),
            "points_quick": pattern.points(true),
            "central_square": [0.5 - pattern.half_width(), 0.5 + pattern.half_width()],
            "split_network": "2 hidden layers of 32 per branch, leaky relu, Adam 1e-3, full batch, SplitConfig::default()",
            "steps_per_stage": self.steps,
            "cva": "ConflictConfig::default() (sigma 0.1, per-column min/max normalisation)",
        })
    }

    fn figure(&self, name: &str, title: &str) -> Figure {
        Figure {
            name: name.into(),
            title: title.into(),
            columns: 2,
            panels: self.panels(),
        }
    }
}

fn ratio_check(claim: &str, ratio: f64, bar: f64) -> Check {
    Check::new(claim, round(ratio), format!(">= {bar}"), ratio >= bar)
}

/// Fig. 3.6: high conflict and high aleatoric variance in the centre, prediction ~ 0.
pub fn fig3_6(options: &Options) -> Result<Reproduced, String> {
    let pattern = Pattern::Conflicting;
    let a = analyse(pattern, options)?;
    let central: Vec<bool> = a.states.iter().map(|&p| pattern.central(p)).collect();
    let border: Vec<bool> = central.iter().map(|c| !c).collect();
    let central_conflict = median(&pick(&a.conflict, &central));
    let border_conflict = median(&pick(&a.conflict, &border));
    let variance =
        median(&pick(&a.fit.variance, &central)) / median(&pick(&a.fit.variance, &border));
    let zeros = vec![0.0; a.targets.len()];
    let off_zero = rms_error(&a.fit.mean, &zeros);
    let checks = vec![
        Check::new(
            "(b) the CVA gives the central points a high conflict and the remaining points a low one",
            json!({ "median_central": round(central_conflict), "median_border": round(border_conflict) }),
            "median central >= 0.9 and median border <= 0.2 (conflict values lie in [0, 1])",
            central_conflict >= 0.9 && border_conflict <= 0.2,
        ),
        Check::new(
            "(c) the network's prediction is approximately zero throughout",
            round(off_zero),
            "RMS prediction over all training points <= 0.2",
            off_zero <= 0.2,
        ),
        ratio_check(
            "(d) the aleatoric variance is high in the central region (median central / median border)",
            variance,
            HIGH,
        ),
    ];
    Ok(Reproduced {
        parameters: a.parameters(pattern),
        data: json!({
            "rows": a.targets.len(),
            "central_rows": central.iter().filter(|c| **c).count(),
            "conflict_median": { "central": round(central_conflict), "border": round(border_conflict) },
            "variance_central_over_border": round(variance),
            "rms_prediction": round(off_zero),
        }),
        figure: Some(a.figure(
            "fig3_6",
            "Fig. 3.6: conflict values and aleatoric uncertainty, conflicting 2-D data",
        )),
        checks,
        recorded: Vec::new(),
    })
}

/// Figs A.3 and A.4: contrasting (not duplicated) targets; conflicts and uncertainty at
/// the +1/-1 transitions.
fn contrasting(
    options: &Options,
    pattern: Pattern,
    name: &str,
    title: &str,
) -> Result<Reproduced, String> {
    let a = analyse(pattern, options)?;
    let near = |segment| -> Vec<bool> {
        a.states
            .iter()
            .map(|&p| pattern.central(p) && segment_distance(p, segment) <= 0.05)
            .collect()
    };
    let transitions = pattern.transitions();
    let near_any: Vec<bool> = a
        .states
        .iter()
        .map(|&p| pattern.central(p) && transitions.iter().any(|&s| segment_distance(p, s) <= 0.05))
        .collect();
    let border: Vec<bool> = a.states.iter().map(|&p| !pattern.central(p)).collect();
    let interior: Vec<bool> = a.states.iter().map(|&p| pattern.interior(p, 0.1)).collect();
    let near_conflict = median(&pick(&a.conflict, &near_any));
    let interior_conflict = median(&pick(&a.conflict, &interior));
    let interior_variance = median(&pick(&a.fit.variance, &interior));
    let per_transition: Vec<f64> = transitions
        .iter()
        .map(|&s| median(&pick(&a.fit.variance, &near(s))) / interior_variance)
        .collect();
    let peak = per_transition.iter().copied().fold(0.0, f64::max);
    let interior_error = rms_error(&pick(&a.fit.mean, &interior), &pick(&a.targets, &interior));
    let share_above_half = |v: &[f64]| {
        let top = v.iter().copied().fold(0.0, f64::max);
        v.iter().filter(|&&x| x >= 0.5 * top).count() as f64 / v.len() as f64
    };
    let (wide, narrow) = (
        share_above_half(&a.conflict),
        share_above_half(&a.fit.variance),
    );
    let checks = vec![
        Check::new(
            "(b) the CVA marks the points close to the +1/-1 transitions as conflicting",
            json!({ "median_near_transition": round(near_conflict), "median_interior": round(interior_conflict) }),
            "median within 0.05 of a transition >= 0.75 and >= 2 x median at points >= 0.1 from any change of target",
            near_conflict >= 0.75 && near_conflict >= 2.0 * interior_conflict,
        ),
        Check::new(
            "(c) the network's prediction is accurate away from the transitions",
            round(interior_error),
            "RMS error at points >= 0.1 from any change of target <= 0.2",
            interior_error <= 0.2,
        ),
        ratio_check(
            "(d) high aleatoric variance in (at least) one of the +1/-1 transition regions (median within 0.05 of the transition / median at points >= 0.1 from any change of target, best transition)",
            peak,
            TRANSITION_HIGH,
        ),
        Check::new(
            "the high-conflict area is wider than the high-uncertainty area",
            json!({ "conflict_share": round(wide), "variance_share": round(narrow) }),
            "share of points above half the maximum: conflict >= 1.5 x variance",
            wide >= 1.5 * narrow,
        ),
    ];
    Ok(Reproduced {
        parameters: a.parameters(pattern),
        data: json!({
            "rows": a.targets.len(),
            "near_transition_rows": near_any.iter().filter(|c| **c).count(),
            "medians": {
                "conflict": { "near_transition": round(near_conflict), "interior": round(interior_conflict), "border": round(median(&pick(&a.conflict, &border))) },
                "variance": { "near_transition": round(median(&pick(&a.fit.variance, &near_any))), "interior": round(interior_variance), "border": round(median(&pick(&a.fit.variance, &border))) },
            },
            "variance_transition_over_interior": per_transition.iter().map(|&v| round(v)).collect::<Vec<_>>(),
            "rms_error_interior": round(interior_error),
            "share_above_half_max": { "conflict": round(wide), "variance": round(narrow) },
        }),
        figure: Some(a.figure(name, title)),
        checks,
        recorded: Vec::new(),
    })
}

/// Fig. A.3: three vertical stripes.
pub fn fig_a3(options: &Options) -> Result<Reproduced, String> {
    contrasting(
        options,
        Pattern::Stripes,
        "figA_3",
        "Fig. A.3: conflict values and aleatoric uncertainty, striped 2-D targets",
    )
}

/// Fig. A.4: a chequerboard.
pub fn fig_a4(options: &Options) -> Result<Reproduced, String> {
    contrasting(
        options,
        Pattern::Chequerboard,
        "figA_4",
        "Fig. A.4: conflict values and aleatoric uncertainty, chequerboard 2-D targets",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_label_and_locate_their_transitions() {
        let s = Pattern::Stripes;
        assert_eq!(s.label([0.05, 0.5]), 0.0);
        assert_eq!(s.label([0.2, 0.5]), 1.0);
        assert_eq!(s.label([0.5, 0.5]), -1.0);
        assert_eq!(s.label([0.8, 0.5]), 1.0);
        assert!(s.interior([0.5, 0.5], 0.1));
        assert!(!s.interior([0.4, 0.5], 0.1));
        let c = Pattern::Chequerboard;
        assert_eq!(c.label([0.3, 0.3]), 1.0);
        assert_eq!(c.label([0.7, 0.3]), -1.0);
        assert_eq!(c.transitions().len(), 2);
        assert!((segment_distance([0.6, 0.5], c.transitions()[0]) - 0.1).abs() < 1e-12);
        assert!((segment_distance([0.5, 0.95], c.transitions()[0]) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn conflicting_centre_points_come_in_opposite_pairs() {
        let (states, targets) = dataset(Pattern::Conflicting, &Options::new(true));
        let central: Vec<usize> = (0..states.len())
            .filter(|&i| Pattern::Conflicting.central(states[i]))
            .collect();
        assert!(central.len() >= 20);
        let sum: f64 = central.iter().map(|&i| targets[i]).sum();
        assert_eq!(sum, 0.0);
    }
}
