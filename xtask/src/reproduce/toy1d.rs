//! Thesis Figs 3.3, 3.4, 3.5, A.1 and A.2: epistemic and aleatoric uncertainty on about
//! twenty points of `x sin x` (thesis §3.3.1), each figure with the claims its caption makes.
//!
//! The inputs live on `[-1, 1]` as in the thesis' plots (Fig. A.1 puts its conflicting
//! points at 0.75 and 0.9); every estimator has two hidden layers of 32 leaky-relu units
//! and trains full-batch with Adam. The settings and data follow
//! `concord-uncertainty/tests/thesis_claims.rs`, which checks the same claims over several
//! seeds; here one fixed seed draws the figure.

use concord_conflict::Sigma;
use concord_data::Matrix;
use concord_plot::{Figure, Panel};
use concord_uncertainty::{
    DropoutConfig, Ensemble, EnsembleConfig, McDropout, ObservationNoise, SplitConfig,
    SplitNetwork, UncertaintyEstimator,
};
use rand::RngExt;
use serde_json::{Value, json};

use super::figkit::{
    Estimate, band_panel, estimate, fit, linspace, matrix, mean, median, point_max_conflicts,
    population_variance, rms_error, round, rounded, shaded_panel, training,
};
use super::{Check, Options, Reproduced};

const SEED: u64 = 1;

/// Fig. A.1's conflicting inputs: labels +1 and -1 at both 0.75 and 0.9.
const CONFLICT_X: [f64; 4] = [0.75, 0.75, 0.9, 0.9];
const CONFLICT_Y: [f64; 4] = [1.0, -1.0, 1.0, -1.0];
/// Fig. A.2: the same labels moved apart so that one function fits them all.
const SHIFTED_X: [f64; 4] = [0.7, 0.75, 0.9, 0.95];
const SHIFTED_Y: [f64; 4] = [1.0, 1.0, -1.0, -1.0];

/// Estimator sizes: the full run uses the settings of `concord-uncertainty`'s thesis tests,
/// `--quick` fewer ensemble members and dropout passes.
struct Setup {
    steps: usize,
    /// The split network fitting Fig. A.2's steep step needs more steps.
    steep_steps: usize,
    members: usize,
    passes: usize,
}

impl Setup {
    fn new(options: &Options) -> Self {
        if options.quick {
            Self {
                steps: 2000,
                steep_steps: 4000,
                members: 3,
                passes: 30,
            }
        } else {
            Self {
                steps: 2000,
                steep_steps: 4000,
                members: 5,
                passes: 50,
            }
        }
    }

    fn json(&self) -> Value {
        json!({
            "seed": SEED,
            "network": "2 hidden layers of 32, leaky relu, Adam 1e-3, full batch",
            "steps": self.steps,
            "split_steps_fig_a2": self.steep_steps,
            "anchored_ensemble": { "members": self.members, "anchoring": "Anchoring::default()" },
            "mc_dropout": { "rate": 0.1, "passes": self.passes, "noise": "none: variance of the passes only (1/tau = 0)" },
            "split_network": "SplitConfig::default() (diagonal, variance floor 1e-3)",
            "band": "mean ± 2 standard deviations",
        })
    }

    fn anchored(&self) -> Ensemble {
        Ensemble::anchored(EnsembleConfig {
            members: self.members,
            training: training(SEED, self.steps),
            ..EnsembleConfig::default()
        })
    }

    fn dropout(&self) -> McDropout {
        McDropout::new(DropoutConfig {
            training: training(SEED, self.steps),
            passes: self.passes,
            // The thesis' dropout uncertainty is the variance of the sampled predictions
            // alone (§3.2.2), without Eq. 2.16's homoscedastic term, which on conflicting
            // data is large everywhere and would hide where the model lacks data.
            noise: ObservationNoise::Fixed(0.0),
            ..DropoutConfig::default()
        })
    }

    fn split(&self, steps: usize) -> SplitNetwork {
        SplitNetwork::new(SplitConfig {
            training: training(SEED, steps),
            ..SplitConfig::default()
        })
    }
}

/// How far the sensitivity run ([`Options::data_shift`]) moves each input: a tenth of the
/// spacing of Fig. 3.3's points.
const JITTER: f64 = 0.01;

/// The training inputs `xs` as the run draws them: as given, or (the sensitivity run) each
/// moved by up to [`JITTER`], seeded by the shift. The figures' data are fixed points, so
/// this is how other data are drawn from them.
fn drawn(mut xs: Vec<f64>, options: &Options) -> Vec<f64> {
    if options.data_shift != 0 {
        let mut rng = concord_nn::seeded_rng(options.data_shift, xs.len() as u64);
        for x in &mut xs {
            *x += rng.random_range(-JITTER..=JITTER);
        }
    }
    xs
}

fn x_sin_x(xs: &[f64]) -> Vec<f64> {
    xs.iter().map(|x| x * x.sin()).collect()
}

fn column(xs: &[f64]) -> Result<Matrix, String> {
    matrix(1, xs.to_vec())
}

/// An estimator fitted on `(xs, ys)`, queried anywhere.
struct Fitted {
    estimator: Box<dyn UncertaintyEstimator>,
}

impl Fitted {
    fn new(
        mut estimator: Box<dyn UncertaintyEstimator>,
        xs: &[f64],
        ys: &[f64],
    ) -> Result<Self, String> {
        fit(estimator.as_mut(), &column(xs)?, &column(ys)?)?;
        Ok(Self { estimator })
    }

    fn at(&self, xs: &[f64]) -> Result<Estimate, String> {
        estimate(self.estimator.as_ref(), &column(xs)?, 0)
    }

    /// Mean variance at `at` over the mean (or median) variance at `reference`.
    fn ratio(&self, at: &[f64], reference: &[f64], median_reference: bool) -> Result<f64, String> {
        let r = self.at(reference)?.variance;
        let base = if median_reference {
            median(&r)
        } else {
            mean(&r)
        };
        Ok(mean(&self.at(at)?.variance) / base)
    }

    /// RMS error of the mean at the training points, over the targets' standard deviation.
    fn relative_error(&self, xs: &[f64], ys: &[f64]) -> Result<f64, String> {
        Ok(rms_error(&self.at(xs)?.mean, ys) / population_variance(ys).sqrt())
    }

    /// Mean predicted variance at the four extra points over the variance of their labels:
    /// about 1 for an estimator that recovers the contradicting labels' spread.
    fn share_of_label_spread(&self, extra: ([f64; 4], [f64; 4])) -> Result<f64, String> {
        Ok(mean(&self.at(&extra.0)?.variance) / population_variance(&extra.1))
    }

    fn panel(&self, title: &str, grid: &[f64], xs: &[f64], ys: &[f64]) -> Result<Panel, String> {
        Ok(band_panel(title, grid, &self.at(grid)?, xs, ys))
    }
}

fn figure(name: &str, title: &str, panels: Vec<Panel>) -> Figure {
    Figure {
        name: name.into(),
        title: title.into(),
        columns: panels.len(),
        panels,
    }
}

fn dataset_json(xs: &[f64], ys: &[f64], grid: &[f64]) -> Value {
    json!({
        "train_x": rounded(xs),
        "train_y": rounded(ys),
        "grid": { "from": grid[0], "to": grid[grid.len() - 1], "points": grid.len() },
    })
}

/// The fixed bar a claim of "uncertainty is high here" is held to: a variance ratio.
const HIGH: f64 = 10.0;
/// Relative RMS error of the mean at the training points that counts as "accurate" (MC
/// dropout's averaged passes measured 0.07 to 0.1, the ensembles 0.03).
const ACCURATE: f64 = 0.15;

fn accuracy_check(name: &str, relative_error: f64) -> Check {
    Check::new(
        format!("{name}: predictions close to the training data are accurate"),
        round(relative_error),
        format!("RMS error at the training points / sd of the targets <= {ACCURATE}"),
        relative_error <= ACCURATE,
    )
}

fn high_check(claim: String, ratio: f64) -> Check {
    Check::new(claim, round(ratio), format!(">= {HIGH}"), ratio >= HIGH)
}

/// Epistemic estimators see data at the conflicting points and so must not report the
/// labels' spread there: at most this share of it.
const UNFLAGGED: f64 = 0.1;

fn unflagged_check(claim: String, share: f64) -> Check {
    Check::new(
        claim,
        round(share),
        format!("mean variance there / variance of the labels there (1) <= {UNFLAGGED}"),
        share <= UNFLAGGED,
    )
}

/// The split network should recover most of the contradicting labels' spread.
fn recovered_check(share: f64) -> Check {
    Check::new(
        "split network: its variance on the conflicting points recovers the spread of their labels",
        round(share),
        "mean variance there / variance of the labels there (1) >= 0.5",
        share >= 0.5,
    )
}

/// Fig. 3.3: 20 training points on `[-1, 1]`, predictions on `[-2, 2]`.
pub fn fig3_3(options: &Options) -> Result<Reproduced, String> {
    let setup = Setup::new(options);
    let xs = drawn(linspace(-1.0, 1.0, 20), options);
    let ys = x_sin_x(&xs);
    let grid = linspace(-2.0, 2.0, 161);
    let far: Vec<f64> = grid.iter().copied().filter(|x| x.abs() >= 1.6).collect();
    let methods = [
        (
            "anchored ensemble",
            Fitted::new(Box::new(setup.anchored()), &xs, &ys)?,
        ),
        (
            "MC dropout",
            Fitted::new(Box::new(setup.dropout()), &xs, &ys)?,
        ),
    ];
    let mut checks = Vec::new();
    let mut data = serde_json::Map::new();
    let mut panels = Vec::new();
    for ((name, fitted), letter) in methods.iter().zip(["a", "b"]) {
        let ratio = fitted.ratio(&far, &xs, false)?;
        let error = fitted.relative_error(&xs, &ys)?;
        checks.push(high_check(
            format!(
                "{name}: uncertain away from the data (|x| >= 1.6) against the training points"
            ),
            ratio,
        ));
        checks.push(accuracy_check(name, error));
        data.insert(
            (*name).into(),
            json!({ "far_over_data_variance": round(ratio), "relative_rms_error": round(error) }),
        );
        panels.push(fitted.panel(&format!("({letter}) epistemic UE, {name}"), &grid, &xs, &ys)?);
    }
    data.insert("dataset".into(), dataset_json(&xs, &ys, &grid));
    Ok(Reproduced {
        parameters: setup.json(),
        data: Value::Object(data),
        figure: Some(figure(
            "fig3_3",
            "Fig. 3.3: epistemic uncertainty away from the data",
            panels,
        )),
        checks,
        recorded: Vec::new(),
    })
}

/// Fig. 3.4: training points on `[-1, -0.25]` and `[0.25, 1]`, a gap between.
pub fn fig3_4(options: &Options) -> Result<Reproduced, String> {
    let setup = Setup::new(options);
    let mut xs = linspace(-1.0, -0.25, 10);
    xs.extend(linspace(0.25, 1.0, 10));
    let xs = drawn(xs, options);
    let ys = x_sin_x(&xs);
    let grid = linspace(-1.5, 1.5, 121);
    // Inside the gap, clear of its edges (which are training points).
    let gap = linspace(-0.2, 0.2, 9);
    let anchored = Fitted::new(Box::new(setup.anchored()), &xs, &ys)?;
    let dropout = Fitted::new(Box::new(setup.dropout()), &xs, &ys)?;
    let a = anchored.ratio(&gap, &xs, false)?;
    let d = dropout.ratio(&gap, &xs, false)?;
    let (ea, ed) = (
        anchored.relative_error(&xs, &ys)?,
        dropout.relative_error(&xs, &ys)?,
    );
    let checks = vec![
        high_check(
            "(a) the anchored ensemble is uncertain in the gap [-0.25, 0.25] against the training points".into(),
            a,
        ),
        Check::new(
            "(b) MC dropout fails to flag the gap: its gap variance rises less than a tenth as much as the anchored ensemble's",
            json!({ "dropout_ratio": round(d), "anchored_ratio": round(a) }),
            "dropout ratio - 1 < (anchored ratio - 1) / 10",
            d - 1.0 < (a - 1.0) / 10.0,
        ),
        accuracy_check("anchored ensemble", ea),
        accuracy_check("MC dropout", ed),
    ];
    Ok(Reproduced {
        parameters: setup.json(),
        data: json!({
            "dataset": dataset_json(&xs, &ys, &grid),
            "gap_query": gap,
            "anchored_ensemble": { "gap_over_data_variance": round(a), "relative_rms_error": round(ea) },
            "mc_dropout": { "gap_over_data_variance": round(d), "relative_rms_error": round(ed) },
        }),
        figure: Some(figure(
            "fig3_4",
            "Fig. 3.4: epistemic uncertainty with a gap in the data",
            vec![
                anchored.panel("(a) epistemic UE, anchored ensemble", &grid, &xs, &ys)?,
                dropout.panel("(b) epistemic UE, MC dropout", &grid, &xs, &ys)?,
            ],
        )),
        checks,
        recorded: Vec::new(),
    })
}

/// 16 points of `x sin x` on `[-1, 0.6]`, then four more at `extra_x` labelled `extra_y`
/// (every input [`drawn`]); returns the clean inputs and the whole dataset.
fn with_extra(
    extra_x: [f64; 4],
    extra_y: [f64; 4],
    options: &Options,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut xs = linspace(-1.0, 0.6, 16);
    xs.extend(extra_x);
    let mut xs = drawn(xs, options);
    let extra = xs.split_off(16);
    let clean = xs.clone();
    let mut ys = x_sin_x(&clean);
    xs.extend(extra);
    ys.extend(extra_y);
    (clean, xs, ys)
}

/// Fig. 3.5: conflict values, anchored ensemble and split network on conflicting labels.
pub fn fig3_5(options: &Options) -> Result<Reproduced, String> {
    let setup = Setup::new(options);
    let (clean, xs, ys) = with_extra(CONFLICT_X, CONFLICT_Y, options);
    let grid = linspace(-1.1, 1.0, 106);
    let conflict = point_max_conflicts(&column(&xs)?, &column(&ys)?)?.remove(0);
    let n = xs.len();
    let rightmost = conflict[n - 4..]
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let others = conflict[..n - 4].iter().copied().fold(0.0, f64::max);
    let anchored = Fitted::new(Box::new(setup.anchored()), &xs, &ys)?;
    let split = Fitted::new(Box::new(setup.split(setup.steps)), &xs, &ys)?;
    let a = anchored.ratio(&CONFLICT_X, &clean, true)?;
    let s = split.ratio(&CONFLICT_X, &clean, true)?;
    let anchored_share = anchored.share_of_label_spread((CONFLICT_X, CONFLICT_Y))?;
    let split_share = split.share_of_label_spread((CONFLICT_X, CONFLICT_Y))?;
    let checks = vec![
        Check::new(
            "(a) the CVA marks the four right-most points as highly conflicting, the rest much less",
            json!({ "min_rightmost": round(rightmost), "max_others": round(others) }),
            "min over the four right-most >= 1.5 x max over the others",
            rightmost >= 1.5 * others,
        ),
        unflagged_check(
            "(b) the anchored ensemble does not associate the conflicting points with high uncertainty".into(),
            anchored_share,
        ),
        recovered_check(split_share),
        high_check(
            "(c) the split network's aleatoric variance is large on the conflicting points (mean there / median over the clean points)".into(),
            s,
        ),
        Check::new(
            "the split network flags the conflict far more than the anchored ensemble",
            json!({ "split_ratio": round(s), "anchored_ratio": round(a) }),
            "split ratio >= 10 x anchored ratio",
            s >= 10.0 * a,
        ),
    ];
    let cva = shaded_panel(
        "(a) conflict values (CVA)",
        ("state x", "action y"),
        (&xs, &ys),
        &conflict,
        ("conflict value", Some((0.0, 1.0))),
    );
    Ok(Reproduced {
        parameters: json!({ "estimators": setup.json(), "cva": { "sigma": Sigma::DEFAULT.get(), "normalisation": "per-column min/max" } }),
        data: json!({
            "dataset": dataset_json(&xs, &ys, &grid),
            "conflict_point_max": rounded(&conflict),
            "anchored_conflict_over_clean_variance": round(a),
            "split_conflict_over_clean_variance": round(s),
            "share_of_label_variance_at_conflicts": { "anchored": round(anchored_share), "split": round(split_share) },
        }),
        figure: Some(figure(
            "fig3_5",
            "Fig. 3.5: conflict values, epistemic and aleatoric uncertainty on conflicting data",
            vec![
                cva,
                anchored.panel("(b) epistemic UE, anchored ensemble", &grid, &xs, &ys)?,
                split.panel("(c) aleatoric UE, split network", &grid, &xs, &ys)?,
            ],
        )),
        checks,
        recorded: Vec::new(),
    })
}

/// Figs A.1 and A.2: the three estimators on data whose left part is untrained.
fn appendix(
    options: &Options,
    name: &str,
    extra: ([f64; 4], [f64; 4]),
    conflicting: bool,
) -> Result<Reproduced, String> {
    let setup = Setup::new(options);
    let (clean, xs, ys) = with_extra(extra.0, extra.1, options);
    let grid = linspace(-2.5, 1.1, 145);
    let left: Vec<f64> = grid.iter().copied().filter(|&x| x <= -2.0).collect();
    let split_steps = if conflicting {
        setup.steps
    } else {
        setup.steep_steps
    };
    let anchored = Fitted::new(Box::new(setup.anchored()), &xs, &ys)?;
    let dropout = Fitted::new(Box::new(setup.dropout()), &xs, &ys)?;
    let split = Fitted::new(Box::new(setup.split(split_steps)), &xs, &ys)?;
    let mut checks = Vec::new();
    let mut data = serde_json::Map::new();
    for (label, fitted) in [("anchored ensemble", &anchored), ("MC dropout", &dropout)] {
        let l = fitted.ratio(&left, &clean, false)?;
        let c = fitted.ratio(&extra.0, &clean, true)?;
        let share = fitted.share_of_label_spread(extra)?;
        checks.push(high_check(
            format!("{label}: uncertain on the untrained left-most points of the plot (x <= -2) against the clean training points"),
            l,
        ));
        data.insert(
            label.into(),
            json!({ "left_over_data_variance": round(l), "extra_over_clean_variance": round(c), "share_of_label_variance_at_extra": round(share) }),
        );
        if conflicting {
            checks.push(unflagged_check(
                format!("{label}: no data uncertainty on the conflicting right-most points"),
                share,
            ));
        }
    }
    let s = split.ratio(&extra.0, &clean, true)?;
    data.insert("split_extra_over_clean_variance".into(), round(s).into());
    if conflicting {
        checks.push(high_check(
            "split network: aleatoric variance high on the conflicting points (mean there / median over the clean points)".into(),
            s,
        ));
        checks.push(recovered_check(split.share_of_label_spread(extra)?));
    } else {
        let fit_error = split
            .at(&extra.0)?
            .mean
            .iter()
            .zip(extra.1)
            .map(|(m, y)| (m - y).abs())
            .fold(0.0, f64::max);
        data.insert("split_max_error_on_shifted".into(), round(fit_error).into());
        checks.push(Check::new(
            "split network: the displaced points are predicted accurately",
            round(fit_error),
            "max |prediction - label| on the four displaced points <= 0.25",
            fit_error <= 0.25,
        ));
        checks.push(Check::new(
            "split network: aleatoric variance stays low on the displaced, non-conflicting points (mean there / median over the clean points)",
            round(s),
            "< 3",
            s < 3.0,
        ));
    }
    data.insert("dataset".into(), dataset_json(&xs, &ys, &grid));
    let title = if conflicting {
        "Fig. A.1: model and data uncertainty, conflicting right-most points"
    } else {
        "Fig. A.2: model and data uncertainty, displaced (non-conflicting) right-most points"
    };
    Ok(Reproduced {
        parameters: setup.json(),
        data: Value::Object(data),
        figure: Some(figure(
            name,
            title,
            vec![
                anchored.panel("(a) epistemic UE, anchored ensemble", &grid, &xs, &ys)?,
                dropout.panel("(b) epistemic UE, MC dropout", &grid, &xs, &ys)?,
                split.panel("(c) aleatoric UE, split network", &grid, &xs, &ys)?,
            ],
        )),
        checks,
        recorded: Vec::new(),
    })
}

/// Fig. A.1: labels +1 and -1 at both 0.75 and 0.9.
pub fn fig_a1(options: &Options) -> Result<Reproduced, String> {
    appendix(options, "figA_1", (CONFLICT_X, CONFLICT_Y), true)
}

/// Fig. A.2: the same labels displaced so that no two contradict.
pub fn fig_a2(options: &Options) -> Result<Reproduced, String> {
    appendix(options, "figA_2", (SHIFTED_X, SHIFTED_Y), false)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_extra_points_follow_the_clean_ones() {
        let (clean, xs, ys) = with_extra(CONFLICT_X, CONFLICT_Y, &Options::new(true));
        assert_eq!((clean.len(), xs.len(), ys.len()), (16, 20, 20));
        assert_eq!(&xs[16..], &CONFLICT_X);
        assert_eq!(&ys[16..], &CONFLICT_Y);
        assert!((ys[15] - 0.6 * 0.6f64.sin()).abs() < 1e-12);
    }

    #[test]
    fn other_data_move_every_input_by_at_most_the_jitter() {
        let xs = linspace(-1.0, 1.0, 20);
        assert_eq!(drawn(xs.clone(), &Options::new(true)), xs);
        let shifted = Options {
            data_shift: 1000,
            ..Options::new(true)
        };
        let moved = drawn(xs.clone(), &shifted);
        assert!(
            moved
                .iter()
                .zip(&xs)
                .all(|(m, x)| m != x && (m - x).abs() <= JITTER)
        );
    }

    #[test]
    fn only_fig_a1_labels_one_input_two_ways() {
        let two_labels = |xs: &[f64; 4], ys: &[f64; 4]| {
            (0..4).any(|i| (0..4).any(|j| xs[i] == xs[j] && ys[i] != ys[j]))
        };
        assert!(two_labels(&CONFLICT_X, &CONFLICT_Y));
        assert!(!two_labels(&SHIFTED_X, &SHIFTED_Y));
    }
}
