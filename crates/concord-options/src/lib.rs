//! The Option Class algorithm (Chernova & Veloso 2008, as extended in the thesis' Chapter 4):
//! find the clusters of conflicting demonstrations and give each one consistent label.
//!
//! By default ([`Resolution::Joint`], `docs/options.md`) a pass needs no declared action range
//! and no detector network: it maps each joint action to the state change it causes (a ridge
//! regression fitted on the trajectories' own steps), finds rows of different trajectories
//! within [`JointParams::reach`] mean step lengths that move in opposing, converging
//! directions, makes one option class per such region, groups each trajectory's contiguous
//! stretch in the class into options by direction, lets the option shown by the most
//! trajectories in and around the class win, and rewrites every losing stretch row with the
//! whole joint action of a nearby row that moves the winner's way (values already within the
//! data's noise keep their own). A row with no such row near it keeps its action, and the
//! rows that would meet it head on follow its way instead, so the winner's region ends in a
//! cut the data shows. The classes grow until no conflict is left. The report
//! lists the classes' [`BehaviourOption`]s and winner and every relabelled [`Stretch`].
//!
//! With [`Resolution::Thesis`] a pass runs the thesis' six steps (SPEC §7):
//! 1. score every row, per action dimension, with a [`Detector`] — by default the
//!    heteroscedastic split network's predicted variance, high where demonstrations of the
//!    same situation disagree;
//! 2. normalise the scores to `[0, 1]` and select the rows at or above a [`Threshold`]
//!    (Otsu's cut by default, so nothing needs tuning), plus, by hysteresis, neighbouring
//!    rows scoring at least a quarter of it ([`Growth`]);
//! 3. `d` = the mean nearest-neighbour distance of the normalised states, `eps = d * mf`;
//! 4. DBSCAN over the selected rows' states with `eps` and `min_pts = min_cluster`;
//! 5. every cluster whose actions disagree is an option class; one label per class from a
//!    [`LabelSelector`] (highest kernel-density peak by default; greedy or proportional for
//!    discrete actions; the least uncertain joint action for [`Coupling::CoDependent`]),
//!    extended to the fringe rows next to the class that still do the rejected alternative;
//! 6. the corrected dataset and a [`CorrectionReport`] (classes, histograms, labels and why,
//!    every changed value), with the per-row scores and the selected rows beside it.
//!
//! [`option_classes`] runs one pass; [`IterativeCleaner`] runs one after every new trajectory
//! with label reset and a warm-started detector. [`correction_outcome`] measures a correction
//! with the opposing-pair metric behind the thesis' Table 4.4 and judges every rewritten row
//! on the data's own scales ([`JudgeScales`]): invented actions (no demonstrator did that
//! near the state) and stalled rows (a moving action rewritten to one that barely moves).
//!
//! ```
//! use concord_data::{Dataset, Matrix, progress::Silent};
//! use concord_options::{Detector, Resolution, OptionClassConfig, PairRule, correction_outcome, option_classes};
//!
//! // Two demonstrators pass the same stretch (x in [0.4, 0.6]), one steering left (-1), the
//! // other right (+1); elsewhere everyone agrees on going right.
//! let mut states = Vec::new();
//! let mut actions = Vec::new();
//! let mut trajectory = Vec::new();
//! for t in 0..6u32 {
//!     for s in 0..50 {
//!         let x = s as f64 / 49.0 + 0.002 * t as f64;
//!         let conflicted = (0.4..0.6).contains(&x);
//!         states.push([x]);
//!         actions.push([if conflicted && t % 2 == 0 { -1.0 } else { 1.0 }]);
//!         trajectory.push(t);
//!     }
//! }
//! let data = Dataset::builder(Matrix::from_rows(&states)?, Matrix::from_rows(&actions)?)
//!     .trajectory(trajectory)
//!     .build()?;
//! let config = OptionClassConfig { resolution: Resolution::Thesis, detector: Detector::CvaMax { sigma: 0.05 }, ..OptionClassConfig::default() };
//! let cleaned = option_classes(&data, &config, &Silent)?;
//! assert_eq!(cleaned.report.classes.len(), 1);
//! // The label is the density's highest peak, on a grid over the action range.
//! assert!((cleaned.report.classes[0].label[0] - 1.0).abs() < 0.01);
//! // Beside the report, per row of `data`: the detector's scores and the rows selected.
//! assert_eq!(cleaned.scores.normalised.rows(), data.len());
//! let threshold = cleaned.report.channels[0].threshold.unwrap();
//! assert!(cleaned.selected[0].seeds.iter().all(|&r| cleaned.scores.normalised.get(r, 0) >= threshold));
//! let outcome = correction_outcome(&data, &cleaned.data, &PairRule::new(0.03, vec![Some(0)]))?;
//! assert!(outcome.conflict_set > 0 && outcome.success);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Cost
//!
//! Measured with `cargo xtask bench options` (release build, 12 Dec 2026, 2-core machine with
//! nothing else running), Obstacle2D demonstrations, default configuration: one pass over
//! 2,110 rows 1.87 s, over 20,626 rows 18.2 s (both dominated by the split network's two
//! 500-epoch stages); one iterative pass after a trajectory joins 2,110 rows 0.20 s with the
//! warm-started network (goal: under 1 s, so a teacher in the loop does not wait).
//!
//! Main items: [`OptionClassConfig`] (with [`OptionClassConfig::thesis`], the thesis' step as
//! written; [`Resolution`], [`JointParams`], [`Detector`], [`Threshold`], [`LabelSelector`],
//! [`Coupling`], [`Growth`]); [`option_classes`] → [`Cleaned`] (the data, its
//! [`CorrectionReport`] of [`OptionClass`]es and [`Change`]s, the per-row [`RowScores`] —
//! normalised score, absolute strength, the split network's [`Prediction`] — and each
//! channel's [`ChannelSelection`], all in the caller's row order); [`IterativeCleaner`] →
//! [`Pass`] (its [`Cleaned`] carries the same);
//! the metric: [`PairRule`], [`opposing_pairs`], [`correction_outcome`] → [`Outcome`]
//! ([`JudgeScales`]), [`dropping_outcome`], [`episode_conflicts`] → [`EpisodeConflict`];
//! the strategies: [`resolve`] ([`Strategy`]) → [`Resolved`] ([`Split`]),
//! [`lerobot_episode_indices`];
//! [`mean_step_length`]; [`OptionsError`].

mod clean;
mod config;
mod error;
mod iterative;
mod joint;
mod label;
mod metrics;
mod report;
mod score;
mod space;
mod strategy;
mod thesis;

pub use clean::{ChannelSelection, Cleaned, option_classes};
/// The split-network detector's prediction ([`RowScores::prediction`]) and the detector
/// networks' shape and schedule (from `concord-uncertainty`).
pub use concord_uncertainty::{Prediction, Training};
pub use config::{
    Coupling, Detector, Growth, JointParams, LabelSelector, OptionClassConfig, Replacement,
    Resolution, Threshold,
};
pub use error::OptionsError;
pub use iterative::{IterativeCleaner, Pass};
pub use label::LabelReason;
pub use metrics::{
    DimensionOutcome, EpisodeConflict, JudgeScales, Outcome, PairRule, correction_outcome,
    dropping_outcome, episode_conflicts, mean_step_length, opposing_pairs,
};
pub use report::{
    BehaviourOption, Change, ChannelSummary, CorrectionReport, HistogramBin, OptionClass,
    ScoreStats, Stretch,
};
pub use score::RowScores;
pub use strategy::{Resolved, Split, Strategy, lerobot_episode_indices, resolve};
pub use thesis::{THESIS_MF, THESIS_THRESHOLD};
