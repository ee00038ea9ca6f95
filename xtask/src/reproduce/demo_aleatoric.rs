//! Thesis Figs 3.7 and 3.8: demonstrations recorded in the two validation environments and
//! the aleatoric uncertainty a split network learns on them (thesis §3.3.2).
//!
//! 20 demonstrations (seed 1) from the default random-side demonstrator: in TwoGoal1D each
//! runs to a goal it picks at random, so left- and right-going demonstrations overlap
//! across the start interval; in Obstacle2D each passes the obstacle on a random side, so
//! their lateral actions contradict where the sidesteps begin. The figures show the
//! lateral action (`a_x`) only, as the thesis' Fig. 3.8 does.

use concord_data::Dataset;
use concord_envs::{
    Demonstrator, DemonstratorConfig, Env, EnvError, Expert, Obstacle2D, Obstacle2DConfig,
    TwoGoal1D, TwoGoal1DConfig, generate_dataset,
};
use concord_plot::{Axis, Colour, Figure, Layer, Panel};
use concord_uncertainty::{SplitConfig, SplitNetwork, Training};
use serde_json::{Value, json};

use super::figkit::{
    Estimate, estimate, fit, linspace, matrix, median, pick, point_max_conflicts, round, rounded,
    shaded_panel, training, training_points,
};
use super::{Check, Options, Reproduced};

const DATASET_SEED: u64 = 1;
const TRAJECTORIES: usize = 20;
const NETWORK_SEED: u64 = 1;
/// The variance (and conflict) ratio a claim of "high here" is held to.
const HIGH: f64 = 10.0;

fn steps(options: &Options) -> usize {
    if options.quick { 1500 } else { 3000 }
}

/// The split network of both figures: two hidden layers of 32 per branch, batches of 256.
fn split_network(options: &Options) -> SplitNetwork {
    SplitNetwork::new(SplitConfig {
        training: Training {
            batch_size: 256,
            ..training(NETWORK_SEED, steps(options))
        },
        ..SplitConfig::default()
    })
}

fn parameters(options: &Options, environment: &str) -> Value {
    json!({
        "environment": environment,
        "dataset_seed": options.data_seed(DATASET_SEED),
        "trajectories": TRAJECTORIES,
        "demonstrator": "DemonstratorConfig::default() (random side per trajectory, action noise 0.05)",
        "split_network": { "seed": NETWORK_SEED, "hidden": [32, 32], "batch_size": 256, "steps_per_stage": steps(options) },
        "cva": "ConflictConfig::default() (sigma 0.1, per-column min/max normalisation)",
    })
}

/// The dataset, its per-dimension conflicts and the split network's fit at its states.
struct Fitted {
    data: Dataset,
    conflict: Vec<Vec<f64>>,
    net: SplitNetwork,
    at_data: Estimate,
}

/// Records the demonstrations of `env`'s default demonstrator, which `demonstrator` (e.g.
/// `TwoGoal1D::demonstrator`) builds, then fits.
fn fitted<E, X>(
    env: Result<E, EnvError>,
    demonstrator: impl Fn(&E, DemonstratorConfig) -> Result<Demonstrator<X>, EnvError>,
    options: &Options,
) -> Result<Fitted, String>
where
    E: Env + Sync,
    X: Expert + Sync,
{
    let env = env.map_err(|e| e.to_string())?;
    let demonstrator =
        demonstrator(&env, DemonstratorConfig::default()).map_err(|e| e.to_string())?;
    let data = generate_dataset(
        &env,
        &demonstrator,
        TRAJECTORIES,
        options.data_seed(DATASET_SEED),
    )
    .map_err(|e| e.to_string())?;
    let conflict = point_max_conflicts(data.states(), data.actions())?;
    let mut net = split_network(options);
    fit(&mut net, data.states(), data.actions())?;
    let at_data = estimate(&net, data.states(), 0)?;
    Ok(Fitted {
        data,
        conflict,
        net,
        at_data,
    })
}

impl Fitted {
    /// State column `k` of the demonstrations.
    fn state(&self, k: usize) -> Vec<f64> {
        self.data.states().column(k).collect()
    }

    /// Action column `k` of the demonstrations.
    fn action(&self, k: usize) -> Vec<f64> {
        self.data.actions().column(k).collect()
    }
}

fn ratio_check(claim: &str, ratio: f64) -> Check {
    Check::new(claim, round(ratio), format!(">= {HIGH}"), ratio >= HIGH)
}

/// Fig. 3.7: TwoGoal1D; the conflicts lie across the start interval.
pub fn fig3_7(options: &Options) -> Result<Reproduced, String> {
    let config = TwoGoal1DConfig::default();
    let f = fitted(TwoGoal1D::new(config), TwoGoal1D::demonstrator, options)?;
    let x = f.state(0);
    let a = f.action(0);
    // The start interval, and the rest of the line beyond one step of slack.
    let w = config.start_half_width;
    let centre: Vec<bool> = x.iter().map(|x| x.abs() <= w).collect();
    let outside: Vec<bool> = x.iter().map(|x| x.abs() > w + 0.1).collect();
    let conflict = median(&pick(&f.conflict[0], &centre)) / median(&pick(&f.conflict[0], &outside));
    let variance =
        median(&pick(&f.at_data.variance, &centre)) / median(&pick(&f.at_data.variance, &outside));
    let grid = linspace(-1.0, 1.0, 101);
    let on_grid = estimate(&f.net, &matrix(1, grid.clone())?, 0)?;
    let peak_in = |keep: &dyn Fn(f64) -> bool| {
        grid.iter()
            .zip(&on_grid.variance)
            .filter(|(x, _)| keep(**x))
            .map(|(_, v)| *v)
            .fold(0.0, f64::max)
    };
    let (inside_peak, far_peak) = (
        peak_in(&|x: f64| x.abs() <= w),
        peak_in(&|x: f64| x.abs() >= 0.5),
    );
    let checks = vec![
        ratio_check(
            "(a) the demonstrations conflict in the central region, the start interval |x| <= 0.25 (median CVA point maximum there / median at |x| > 0.35)",
            conflict,
        ),
        ratio_check(
            "(b) the split network's aleatoric variance is high in the central region (median at training states |x| <= 0.25 / median at |x| > 0.35)",
            variance,
        ),
        Check::new(
            "(b) low uncertainty in the remainder of the space",
            json!({ "peak_central": round(inside_peak), "peak_beyond_0_5": round(far_peak) }),
            "largest variance on the grid at |x| >= 0.5 <= 0.1 x largest at |x| <= 0.25",
            far_peak <= 0.1 * inside_peak,
        ),
    ];
    let panels = vec![
        Panel {
            title: "(a) training data".into(),
            x: Axis::new("state x"),
            y: Axis::new("action a_x"),
            layers: vec![training_points(&x, &a)],
        },
        Panel {
            title: "(b) aleatoric UE, split network".into(),
            x: Axis::new("state x"),
            y: Axis::new("aleatoric variance of a_x"),
            layers: vec![
                Layer::Curve {
                    label: "predicted variance".into(),
                    x: rounded(&grid),
                    y: rounded(&on_grid.variance),
                    colour: Colour::Blue,
                },
                Layer::Points {
                    label: "at the training states".into(),
                    x: rounded(&x),
                    y: rounded(&f.at_data.variance),
                    colour: Colour::Red,
                },
            ],
        },
    ];
    Ok(Reproduced {
        parameters: parameters(options, "TwoGoal1D (default config)"),
        data: json!({
            "rows": x.len(),
            "conflict_central_over_outside": round(conflict),
            "variance_central_over_outside": round(variance),
            "grid_peak_variance": { "central": round(inside_peak), "beyond_0_5": round(far_peak) },
        }),
        figure: Some(Figure {
            name: "fig3_7".into(),
            title: "Fig. 3.7: TwoGoal1D demonstrations and aleatoric uncertainty".into(),
            columns: 2,
            panels,
        }),
        checks,
        recorded: Vec::new(),
    })
}

/// Fig. 3.8: Obstacle2D; the lateral actions contradict where the sidesteps begin.
pub fn fig3_8(options: &Options) -> Result<Reproduced, String> {
    let config = Obstacle2DConfig::default();
    let f = fitted(Obstacle2D::new(config), Obstacle2D::demonstrator, options)?;
    let x = f.state(0);
    let y = f.state(1);
    let a = f.action(0);
    let variance = &f.at_data.variance;
    let conflicting: Vec<bool> = f.conflict[0].iter().map(|&c| c >= 0.5).collect();
    let calm: Vec<bool> = f.conflict[0].iter().map(|&c| c < 0.1).collect();
    let ratio = median(&pick(variance, &conflicting)) / median(&pick(variance, &calm));
    let peak = variance.iter().copied().fold(0.0, f64::max);
    let low_share =
        variance.iter().filter(|&&v| v <= 0.1 * peak).count() as f64 / variance.len() as f64;
    // Where the most uncertain tenth of the rows lies, laterally.
    let mut order: Vec<usize> = (0..variance.len()).collect();
    order.sort_by(|&i, &j| variance[j].total_cmp(&variance[i]));
    let top = &order[..order.len().div_ceil(10)];
    let top_x = top.iter().map(|&i| x[i]).sum::<f64>() / top.len() as f64;
    let [lo, hi] = config.start_x;
    let central = top_x >= lo && top_x <= hi;
    let second = estimate(&f.net, f.data.states(), 1)?;
    let peak_y = second.variance.iter().copied().fold(0.0, f64::max);
    let checks = vec![
        ratio_check(
            "(b) high aleatoric variance where adjacent lateral actions differ (median at rows with a_x conflict >= 0.5 / median at rows < 0.1)",
            ratio,
        ),
        Check::new(
            "(b) the network predicts a low uncertainty for most data points",
            round(low_share),
            "share of rows with variance <= 0.1 x the peak > 0.5",
            low_share > 0.5,
        ),
        Check::new(
            "(b) the high uncertainty lies centrally: the mean lateral position of the most uncertain tenth of the rows is in the start interval",
            round(top_x),
            format!("in [{lo}, {hi}]"),
            central,
        ),
        Check::new(
            "the second action dimension (a_y, excluded from the figure) has low uncertainty over the complete space",
            json!({ "peak_a_y": round(peak_y), "peak_a_x": round(peak) }),
            "peak a_y variance <= 0.25 x peak a_x variance",
            peak_y <= 0.25 * peak,
        ),
    ];
    let axes = ("state x (lateral)", "state y (forward)");
    let panels = vec![
        shaded_panel(
            "(a) training data",
            axes,
            (&x, &y),
            &a,
            ("action a_x", Some((-1.0, 1.0))),
        ),
        shaded_panel(
            "(b) aleatoric UE, split network",
            axes,
            (&x, &y),
            variance,
            ("aleatoric variance of a_x", None),
        ),
    ];
    Ok(Reproduced {
        parameters: parameters(options, "Obstacle2D (default config)"),
        data: json!({
            "rows": x.len(),
            "rows_conflict_at_least_0_5": conflicting.iter().filter(|c| **c).count(),
            "variance_conflicting_over_calm": round(ratio),
            "low_variance_share": round(low_share),
            "most_uncertain_tenth_mean_x": round(top_x),
            "peak_variance": { "a_x": round(peak), "a_y": round(peak_y) },
        }),
        figure: Some(Figure {
            name: "fig3_8".into(),
            title: "Fig. 3.8: Obstacle2D demonstrations (lateral action) and aleatoric uncertainty"
                .into(),
            columns: 2,
            panels,
        }),
        checks,
        recorded: Vec::new(),
    })
}
