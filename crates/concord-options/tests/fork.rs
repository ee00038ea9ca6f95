//! Forks (docs/options.md, "Forks"): two demonstrators that share a large forward motion
//! and steer to opposite sides around an obstacle. The joint default calls them a conflict
//! when they cross and their paths part, and resolves the class across its mean flow
//! (`a_fork_is_resolved` failed, and was kept ignored, while only opposing motions were
//! conflicts). A fast and a slow demonstrator going the same way must never be a conflict.

use concord_data::progress::Silent;
use concord_data::{Dataset, Matrix};
use concord_options::{
    JointParams, OptionClassConfig, PairRule, Resolution, correction_outcome, mean_step_length,
    option_classes,
};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

/// `n` trajectories up a unit arena from `x` in `[0.4, 0.6]`: forward `(0, forward)`, then
/// from `y = 0.3` to `0.65` `(lateral(t), forward)`, then forward again.
fn demos(n: u32, seed: u64, forward: f64, lateral: impl Fn(u32) -> f64) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut states, mut actions, mut traj, mut steps) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for t in 0..n {
        let (mut x, mut y): (f64, f64) = (rng.random_range(0.4..0.6), 0.05);
        let mut s = 0u32;
        while y < 0.95 && s < 400 {
            let ax = if (0.3..0.65).contains(&y) {
                lateral(t)
            } else {
                0.0
            };
            let ax = ax + rng.random_range(-0.02..0.02);
            let ay = forward + rng.random_range(-0.02..0.02);
            states.push([x, y]);
            actions.push([ax, ay]);
            traj.push(t);
            steps.push(s);
            x += 0.02 * ax;
            y += 0.02 * ay;
            s += 1;
        }
    }
    Dataset::builder(
        Matrix::from_rows(&states).unwrap(),
        Matrix::from_rows(&actions).unwrap(),
    )
    .trajectory(traj)
    .step(steps)
    .state_names(vec!["x".into(), "y".into()])
    .action_names(vec!["a_x".into(), "a_y".into()])
    .build()
    .unwrap()
}

fn rule(data: &Dataset) -> PairRule {
    PairRule::new(
        1.5 * mean_step_length(data).unwrap(),
        vec![Some(0), Some(1)],
    )
}

/// Fast and slow demonstrators on the same path (`(0, 1)` and `(0, 0.5)` interleaved, the
/// same lateral motion): their difference lies along their motion, not across it.
#[test]
fn a_fast_and_a_slow_demonstrator_going_the_same_way_are_left_alone() {
    for seed in 0..4 {
        let fast = demos(10, seed, 1.0, |_| 0.3);
        let slow = demos(10, seed + 100, 0.5, |_| 0.15);
        let mut states = Vec::new();
        let mut actions = Vec::new();
        let (mut traj, mut steps) = (Vec::new(), Vec::new());
        for (offset, data) in [(0, &fast), (10, &slow)] {
            for r in 0..data.len() {
                states.push([data.states().get(r, 0), data.states().get(r, 1)]);
                actions.push([data.actions().get(r, 0), data.actions().get(r, 1)]);
                traj.push(data.trajectory()[r] + offset);
                steps.push(data.step()[r]);
            }
        }
        let data = Dataset::builder(
            Matrix::from_rows(&states).unwrap(),
            Matrix::from_rows(&actions).unwrap(),
        )
        .trajectory(traj)
        .step(steps)
        .build()
        .unwrap();
        let cleaned = option_classes(&data, &OptionClassConfig::default(), &Silent).unwrap();
        assert!(
            cleaned.report.changes.is_empty(),
            "seed {seed}: {:?}",
            cleaned.report.changes
        );
    }
}

/// A fork: forward 0.8, lateral +0.6 or -0.6 (cosine of the branches 0.28, above
/// `-opposition`). The judge counts it (opposite lateral signs, |a| >= 0.5, converging);
/// a resolution must rewrite the losing branch to demonstrated winner actions, whole
/// stretches, leaving no pair.
#[test]
fn a_fork_is_resolved() {
    for seed in 0..4 {
        let data = demos(30, seed, 0.8, |t| if t % 2 == 0 { 0.6 } else { -0.6 });
        let outcome_before = correction_outcome(&data, &data, &rule(&data)).unwrap();
        assert!(
            outcome_before.conflict_set > 0,
            "seed {seed}: the judge sees the fork"
        );
        let cleaned = option_classes(&data, &OptionClassConfig::default(), &Silent).unwrap();
        assert!(
            !cleaned.report.stretches.is_empty(),
            "seed {seed}: no stretch"
        );
        let outcome = correction_outcome(&data, &cleaned.data, &rule(&data)).unwrap();
        assert!(outcome.success, "seed {seed}: {outcome:?}");
    }
}

/// The fork test is what resolves a fork: with `fork = 0` (off) the same data get no class,
/// as before the test existed.
#[test]
fn without_the_fork_test_a_fork_is_left_alone() {
    let off = OptionClassConfig {
        resolution: Resolution::Joint(JointParams {
            fork: 0.0,
            ..JointParams::default()
        }),
        ..OptionClassConfig::default()
    };
    for seed in 0..2 {
        let data = demos(30, seed, 0.8, |t| if t % 2 == 0 { 0.6 } else { -0.6 });
        let cleaned = option_classes(&data, &off, &Silent).unwrap();
        assert!(cleaned.report.classes.is_empty(), "seed {seed}");
        assert!(cleaned.report.changes.is_empty(), "seed {seed}");
    }
}
