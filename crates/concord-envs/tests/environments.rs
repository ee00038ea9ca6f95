//! Properties every environment shares: time-outs, reward accounting, the discrete variant,
//! and demonstrators that never fail when their choice is fixed.

use concord_envs::{
    ActionKind, DemonstratorConfig, Env, Obstacle2D, Obstacle2DConfig, Outcome, Reach3D,
    Reach3DConfig, Rewards, Side, SideChoice, TwoGoal1D, TwoGoal1DConfig, evaluate,
    record_demonstrations,
};

fn twogoal(kind: ActionKind) -> TwoGoal1D {
    TwoGoal1D::new(TwoGoal1DConfig {
        action_kind: kind,
        ..TwoGoal1DConfig::default()
    })
    .unwrap()
}

fn obstacle(kind: ActionKind) -> Obstacle2D {
    Obstacle2D::new(Obstacle2DConfig {
        action_kind: kind,
        ..Obstacle2DConfig::default()
    })
    .unwrap()
}

fn reach(kind: ActionKind) -> Reach3D {
    Reach3D::new(Reach3DConfig {
        action_kind: kind,
        ..Reach3DConfig::default()
    })
    .unwrap()
}

/// Standing still from `start` runs exactly `max_steps` steps, ends in a time-out and
/// pays -1 per step and nothing else.
fn times_out_standing_still<E: Env>(env: &E, start: &[f64]) {
    let spec = env.spec();
    let still = vec![0.0; spec.action_dim()];
    let mut episode = env.reset_to(start).unwrap();
    for t in 1..=spec.max_steps() {
        let step = episode.step(&still).unwrap();
        assert_eq!(step.reward, -1.0, "{} step {t}", spec.name());
        assert_eq!(step.done, t == spec.max_steps(), "{} step {t}", spec.name());
        assert_eq!(step.info.timeout, t == spec.max_steps());
        assert!(!step.info.success && !step.info.collision);
        assert_eq!(step.state, start, "a zero action does not move");
    }
    assert_eq!(episode.total_reward(), -(spec.max_steps() as f64));
    assert!(
        episode.step(&still).is_err(),
        "an ended episode refuses steps"
    );
}

#[test]
fn every_environment_times_out_at_its_step_limit() {
    let kinds = [ActionKind::Continuous, ActionKind::Discrete];
    for kind in kinds {
        times_out_standing_still(&twogoal(kind), &[0.1]);
        times_out_standing_still(&obstacle(kind), &[0.5, 0.05]);
        times_out_standing_still(&reach(kind), &[0.0, -0.8, 0.0]);
    }
    assert_eq!(twogoal(ActionKind::Continuous).spec().max_steps(), 100);
    assert_eq!(obstacle(ActionKind::Continuous).spec().max_steps(), 200);
}

/// In the discrete variant every executed action value is one of -1, 0, 1.
fn executes_only_levels<E: Env>(env: &E, start: &[f64]) {
    let mut episode = env.reset_to(start).unwrap();
    let k = env.spec().action_dim();
    for request in [0.49, 0.51, -0.51, -0.2, 3.0, -7.5] {
        let step = episode.step(&vec![request; k]).unwrap();
        let expected = request.clamp(-1.0, 1.0).round() + 0.0;
        assert!(
            step.info.action.iter().all(|&a| a == expected),
            "{request}: {step:?}"
        );
        if step.done {
            episode = env.reset_to(start).unwrap();
        }
    }
    let space = env.spec().action_space();
    assert!(space.dims().iter().all(|d| d.is_discrete()));
}

#[test]
fn discrete_variants_execute_only_the_three_levels() {
    executes_only_levels(&twogoal(ActionKind::Discrete), &[0.0]);
    executes_only_levels(&obstacle(ActionKind::Discrete), &[0.2, 0.2]);
    executes_only_levels(&reach(ActionKind::Discrete), &[0.5, -0.8, 0.0]);
}

#[test]
fn rewards_are_configurable_and_accounted_per_step() {
    let config = Obstacle2DConfig {
        rewards: Rewards {
            per_step: -0.5,
            success: 10.0,
            collision: -20.0,
        },
        ..Obstacle2DConfig::default()
    };
    let env = Obstacle2D::new(config).unwrap();
    let mut up = env.reset_to(&[0.2, 0.05]).unwrap();
    let mut total = 0.0;
    loop {
        let step = up.step(&[0.0, 1.0]).unwrap();
        total += step.reward;
        if step.done {
            assert!(step.info.success);
            assert_eq!(step.reward, 9.5);
            break;
        }
        assert_eq!(step.reward, -0.5);
    }
    // 0.05 -> 0.95 in steps of 0.02: 45 steps.
    assert_eq!(up.steps(), 45);
    assert_eq!(up.total_reward(), total);
    assert_eq!(total, -0.5 * 45.0 + 10.0);
    let hit = env
        .reset_to(&[0.5, 0.39])
        .unwrap()
        .step(&[0.0, 1.0])
        .unwrap();
    assert_eq!(hit.reward, -20.5);
}

/// A demonstrator with a fixed choice succeeds in every one of 100 episodes, and its
/// dataset holds only that choice.
fn fixed_choice_always_succeeds<E, X>(env: &E, demonstrator: &concord_envs::Demonstrator<X>)
where
    E: Env + Sync,
    X: concord_envs::Expert + Sync,
{
    let report = evaluate(demonstrator, env, 100, 11).unwrap();
    assert_eq!(report.successes, 100, "{}: {report:?}", env.spec().name());
    let demos = record_demonstrations(env, demonstrator, 10, 3).unwrap();
    let fixed = match demonstrator.config().choice {
        SideChoice::Fixed(side) => side,
        SideChoice::Random { .. } => unreachable!("called with fixed demonstrators only"),
    };
    assert!(demos.iter().all(|d| d.side == fixed));
}

#[test]
fn fixed_choice_demonstrators_never_fail() {
    for kind in [ActionKind::Continuous, ActionKind::Discrete] {
        for side in [Side::Left, Side::Right] {
            let config = DemonstratorConfig::fixed(side);
            let env = twogoal(kind);
            fixed_choice_always_succeeds(&env, &env.demonstrator(config).unwrap());
            let env = obstacle(kind);
            fixed_choice_always_succeeds(&env, &env.demonstrator(config).unwrap());
            let env = reach(kind);
            fixed_choice_always_succeeds(&env, &env.demonstrator(config).unwrap());
        }
    }
}

/// Every action change of `env`'s demonstrator moves one coordinate, and halfway between
/// the two actions some coordinate still rounds to a move: a clone that rounds its outputs
/// never passes through a standstill between two demonstrated actions.
fn changes_one_coordinate_at_a_time<E, X>(env: &E, demonstrator: &concord_envs::Demonstrator<X>)
where
    E: Env + Sync,
    X: concord_envs::Expert + Sync,
{
    for demo in record_demonstrations(env, demonstrator, 20, 5).unwrap() {
        let actions = demo.trajectory.actions();
        assert!(
            actions.iter().all(|a| a.iter().any(|&v| v != 0.0)),
            "never stands still"
        );
        for (t, pair) in actions.windows(2).enumerate() {
            let changed = pair[0].iter().zip(&pair[1]).filter(|(a, b)| a != b).count();
            let moves_halfway = pair[0]
                .iter()
                .zip(&pair[1])
                .any(|(a, b)| (a + b).abs() >= 1.0);
            assert!(
                changed <= 1 && moves_halfway,
                "{} step {t}: {:?} -> {:?}",
                env.spec().name(),
                pair[0],
                pair[1]
            );
        }
    }
}

#[test]
fn discrete_demonstrators_change_one_coordinate_at_a_time() {
    let env = obstacle(ActionKind::Discrete);
    changes_one_coordinate_at_a_time(
        &env,
        &env.demonstrator(DemonstratorConfig::default()).unwrap(),
    );
    let env = reach(ActionKind::Discrete);
    changes_one_coordinate_at_a_time(
        &env,
        &env.demonstrator(DemonstratorConfig::default()).unwrap(),
    );
}

#[test]
fn random_choice_demonstrators_take_both_sides_and_still_succeed() {
    let env = obstacle(ActionKind::Continuous);
    let demonstrator = env.demonstrator(DemonstratorConfig::default()).unwrap();
    let demos = record_demonstrations(&env, &demonstrator, 40, 1).unwrap();
    let lefts = demos.iter().filter(|d| d.side == Side::Left).count();
    assert!((10..=30).contains(&lefts), "{lefts} of 40 went left");
    assert!(
        demos
            .iter()
            .all(|d| d.trajectory.outcome() == Outcome::Success)
    );
    let biased = DemonstratorConfig {
        choice: SideChoice::Random {
            left_probability: 1.0,
        },
        ..DemonstratorConfig::default()
    };
    let all_left = record_demonstrations(&env, &env.demonstrator(biased).unwrap(), 10, 1).unwrap();
    assert!(all_left.iter().all(|d| d.side == Side::Left));
}

#[test]
fn config_defaults_are_the_spec_values() {
    let t = TwoGoal1DConfig::default();
    assert_eq!(
        (
            t.half_length,
            t.start_half_width,
            t.goal_distance,
            t.step_length,
            t.max_steps
        ),
        (1.0, 0.25, 0.95, 0.05, 100)
    );
    let o = Obstacle2DConfig::default();
    assert_eq!(
        (o.arena_size, o.start_x, o.start_y),
        (1.0, [0.4, 0.6], 0.05)
    );
    assert_eq!(
        (o.obstacle_centre, o.obstacle_half_width),
        ([0.5, 0.5], 0.1)
    );
    assert_eq!((o.goal_y, o.step_length, o.max_steps), (0.95, 0.02, 200));
    let r = Reach3DConfig::default();
    assert_eq!(
        (r.workspace_half_extent, r.start_centre),
        (1.0, [0.0, -0.8, 0.0])
    );
    assert_eq!(
        (r.goal_centre, r.goal_radius, r.vertical_gain),
        ([0.0, 0.8, 0.0], 0.08, 0.0)
    );
    let rewards = Rewards::default();
    assert_eq!(
        (rewards.per_step, rewards.success, rewards.collision),
        (-1.0, 100.0, -100.0)
    );
    for kind in [t.action_kind, o.action_kind, r.action_kind] {
        assert_eq!(kind, ActionKind::Continuous);
    }
    assert_eq!(DemonstratorConfig::default().action_noise, 0.05);
}

proptest::proptest! {
    /// Whatever the actions, a running Obstacle2D episode is inside the arena and outside
    /// the obstacle, and an episode ends exactly when it leaves the one or touches the
    /// other, reaches the top, or runs out of steps.
    #[test]
    fn obstacle2d_running_states_are_free_space(
        seed in 0u64..1000,
        actions in proptest::collection::vec((-1.5f64..1.5, -1.5f64..1.5), 1..250),
    ) {
        let env = obstacle(ActionKind::Continuous);
        let mut episode = env.reset(seed);
        for (t, &(ax, ay)) in actions.iter().enumerate() {
            let step = episode.step(&[ax, ay]).unwrap();
            let [x, y] = [step.state[0], step.state[1]];
            let inside = (0.0..=1.0).contains(&x) && (0.0..=1.0).contains(&y);
            let in_obstacle = (0.4..=0.6).contains(&x) && (0.4..=0.6).contains(&y);
            if !step.done {
                proptest::prop_assert!(inside && !in_obstacle && y < 0.95, "{:?}", step);
            }
            if !inside || in_obstacle {
                proptest::prop_assert!(step.info.collision);
            }
            proptest::prop_assert!(step.info.action.iter().all(|a| a.abs() <= 1.0));
            proptest::prop_assert_eq!(step.info.timeout, !step.info.success && !step.info.collision && t + 1 == 200);
            if step.done {
                break;
            }
        }
    }
}
