//! Behavioural cloning, HG-DAgger and evaluation on the thesis' environments.

use concord_envs::{
    BcConfig, DemonstratorConfig, Evaluation, HgDaggerConfig, NoCorrection, Obstacle2D,
    Obstacle2DConfig, Policy, Side, behavioural_cloning, evaluate, generate_dataset, hg_dagger,
    rollout,
};

fn obstacle() -> Obstacle2D {
    Obstacle2D::new(Obstacle2DConfig::default()).unwrap()
}

fn in_pool<T: Send>(threads: usize, work: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(work)
}

/// The thesis' premise (Section 3.3, Table 4.3): demonstrations that pass the obstacle on
/// either side clone into a policy that drives into it; the same number of demonstrations
/// all passing on one side clone into one that succeeds.
#[test]
fn cloning_mixed_sides_fails_where_cloning_one_side_succeeds() {
    let env = obstacle();
    let mixed = env.demonstrator(DemonstratorConfig::default()).unwrap();
    let left = env
        .demonstrator(DemonstratorConfig::fixed(Side::Left))
        .unwrap();
    let config = BcConfig::default();
    let mut report = Vec::new();
    for seed in [1, 2, 3] {
        let dirty = generate_dataset(&env, &mixed, 20, seed).unwrap();
        let clean = generate_dataset(&env, &left, 20, seed).unwrap();
        let dirty = evaluate(
            &behavioural_cloning(&dirty, &config, seed).unwrap(),
            &env,
            25,
            100,
        );
        let clean = evaluate(
            &behavioural_cloning(&clean, &config, seed).unwrap(),
            &env,
            25,
            100,
        );
        report.push((dirty.unwrap(), clean.unwrap()));
    }
    let summary: Vec<_> = report
        .iter()
        .map(|(d, c)| (d.successes, c.successes))
        .collect();
    eprintln!("BC successes (mixed, one side) per dataset: {summary:?}");
    let failures = |pick: fn(&(Evaluation, Evaluation)) -> &Evaluation| {
        report.iter().map(|r| pick(r).failures()).sum::<usize>()
    };
    let (dirty_failures, clean_failures) = (failures(|r| &r.0), failures(|r| &r.1));
    assert!(dirty_failures >= clean_failures + 8, "{summary:?}");
    for (dirty, clean) in &report {
        assert!(clean.successes >= 24, "{summary:?}");
        assert!(dirty.failures() > clean.failures(), "{summary:?}");
        assert!(dirty.mean_reward < clean.mean_reward, "{summary:?}");
    }
}

/// Every rollout ends one way, and the first one is the rollout `rollout` runs alone with
/// the same seed (so an evaluation's episodes can be replayed one at a time).
fn evaluation_counts<P: Policy>(e: &Evaluation, env: &Obstacle2D, policy: &P, seed: u64) {
    assert_eq!(e.successes + e.collisions + e.timeouts, e.rollouts);
    assert_eq!(e.trajectories.len(), e.rollouts);
    assert_eq!(e.trajectories[0], rollout(env, policy, seed).unwrap());
}

#[test]
fn evaluation_is_the_same_for_one_and_two_threads() {
    let env = obstacle();
    let noisy = env.demonstrator(DemonstratorConfig::default()).unwrap();
    let data = generate_dataset(&env, &noisy, 10, 4).unwrap();
    let config = BcConfig {
        epochs: 40,
        ..BcConfig::default()
    };
    let policy = behavioural_cloning(&data, &config, 4).unwrap();
    let one = in_pool(1, || {
        (
            evaluate(&noisy, &env, 25, 9),
            evaluate(&policy, &env, 25, 9),
        )
    });
    let two = in_pool(2, || {
        (
            evaluate(&noisy, &env, 25, 9),
            evaluate(&policy, &env, 25, 9),
        )
    });
    let (one, two) = (
        (one.0.unwrap(), one.1.unwrap()),
        (two.0.unwrap(), two.1.unwrap()),
    );
    assert_eq!(one, two);
    evaluation_counts(&one.0, &env, &noisy, 9);
    evaluation_counts(&one.1, &env, &policy, 9);
    assert_eq!(one.0.successes, 25);
    // The same seed faces both policies with the same starts.
    for (a, b) in one.0.trajectories.iter().zip(&one.1.trajectories) {
        assert_eq!(a.states()[0], b.states()[0]);
    }
    assert!(evaluate(&noisy, &env, 0, 9).is_err());
}

#[test]
fn hg_dagger_without_correction_is_deterministic_and_records_interventions() {
    let env = obstacle();
    let teacher = env.demonstrator(DemonstratorConfig::default()).unwrap();
    let config = HgDaggerConfig {
        initial_demonstrations: 3,
        rounds: 3,
        episodes_per_round: 4,
        bc: BcConfig {
            epochs: 30,
            ..BcConfig::default()
        },
        ..HgDaggerConfig::default()
    };
    let run = |threads| {
        in_pool(threads, || {
            hg_dagger(&env, &teacher, &config, &mut NoCorrection, 1).unwrap()
        })
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.rounds, two.rounds);
    assert_eq!(one.aggregate, two.aggregate);
    assert_eq!(one.novice, two.novice);
    let per_round = one.interventions_per_round();
    eprintln!("HG-DAgger interventions per round: {per_round:?}");
    assert_eq!(per_round.len(), 3);
    assert!(per_round.iter().sum::<usize>() > 0, "{per_round:?}");
    // Every intervention is one new trajectory of the aggregate, holding its pairs.
    let mut rows = one.rounds[0].aggregate_rows - one.rounds[0].teacher_steps;
    for round in &one.rounds {
        rows += round.teacher_steps;
        assert_eq!(round.aggregate_rows, rows);
        assert_eq!(round.outcomes.len(), 4);
        assert_eq!(round.details.len(), round.interventions);
        assert!(round.details.iter().all(|i| !i.pairs.is_empty()));
    }
    assert_eq!(one.aggregate.len(), rows);
    let trajectories = one.aggregate.trajectory_ids().len();
    assert_eq!(trajectories, 3 + per_round.iter().sum::<usize>());
    assert_eq!(
        one.training_data, one.aggregate,
        "no correction trains on the raw data"
    );
}

#[test]
fn hg_dagger_applies_the_corrector_before_every_training() {
    let env = obstacle();
    let teacher = env.demonstrator(DemonstratorConfig::default()).unwrap();
    let config = HgDaggerConfig {
        initial_demonstrations: 2,
        rounds: 2,
        episodes_per_round: 2,
        bc: BcConfig {
            epochs: 5,
            ..BcConfig::default()
        },
        ..HgDaggerConfig::default()
    };
    let mut seen = Vec::new();
    let mut record = |d: &concord_data::Dataset| -> Result<_, String> {
        seen.push(d.len());
        Ok(d.clone())
    };
    let run = hg_dagger(&env, &teacher, &config, &mut record, 1).unwrap();
    assert_eq!(seen.len(), 3, "initial training and one per round");
    assert_eq!(*seen.last().unwrap(), run.aggregate.len());
    let mut failing = |_: &concord_data::Dataset| -> Result<concord_data::Dataset, String> {
        Err("detector diverged".into())
    };
    let err = hg_dagger(&env, &teacher, &config, &mut failing, 1)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("detector diverged") && err.contains("after 0 HG-DAgger round"),
        "{err}"
    );
}
