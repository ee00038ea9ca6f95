//! Training behaviour: determinism across runs and thread counts, freezing, early
//! stopping, dropout, warm starts, convergence on each loss, and input checking.

use concord_data::progress::Silent;
use concord_nn::{
    Activation, Architecture, EarlyStopping, Init, Loss, Network, NnError, Optimiser, ParamGroup,
    Penalty, Table, TrainConfig, Trainer, seeded_rng,
};
use rand::RngExt;
use rayon::prelude::*;

/// `y = sin(3 x0) + x1^2` on `n` random points in `[-1, 1]^2`.
fn regression_data(n: usize, seed: u64) -> (Table<f32>, Table<f32>) {
    let mut rng = seeded_rng(seed, 50);
    let x: Vec<f32> = (0..2 * n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let y = x
        .chunks(2)
        .map(|p| (3.0 * p[0]).sin() + p[1] * p[1])
        .collect();
    (Table::new(n, 2, x).unwrap(), Table::new(n, 1, y).unwrap())
}

fn mlp(seed: u64) -> Network<f32> {
    let arch = Architecture::mlp(2, &[16, 16], Activation::LeakyRelu, 1);
    Network::new(arch, Init::KaimingUniform, &mut seeded_rng(seed, 0)).unwrap()
}

/// Trains a fresh network from `seed` and returns it.
fn train(seed: u64, config: TrainConfig, epochs: usize) -> Network<f32> {
    let (x, y) = regression_data(100, 1);
    let mut net = mlp(seed);
    let mut trainer = Trainer::new(&net, config, seeded_rng(seed, 1)).unwrap();
    trainer.fit(&mut net, &x, &y, epochs, &Silent).unwrap();
    net
}

fn dropout_config() -> TrainConfig {
    TrainConfig {
        batch_size: 16,
        ..TrainConfig::default()
    }
}

#[test]
fn same_seed_gives_bitwise_identical_weights_and_predictions() {
    let (x, _) = regression_data(50, 2);
    let a = train(7, dropout_config(), 20);
    let b = train(7, dropout_config(), 20);
    assert_eq!(a.params(), b.params());
    assert_eq!(a.predict(&x).unwrap(), b.predict(&x).unwrap());
    let c = train(8, dropout_config(), 20);
    assert_ne!(a.params(), c.params());
}

#[test]
fn results_do_not_depend_on_the_rayon_thread_count() {
    // Nothing in the engine is parallel (faer runs with `Par::Seq`); callers parallelise
    // over ensemble members. Check both: a single fit inside pools of 1 and 2 threads, and
    // four members trained in parallel against the same four trained one after another.
    let members = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            (0..4u64)
                .into_par_iter()
                .map(|m| train(m, dropout_config(), 10).params().to_vec())
                .collect::<Vec<_>>()
        })
    };
    let sequential: Vec<Vec<f32>> = (0..4)
        .map(|m| train(m, dropout_config(), 10).params().to_vec())
        .collect();
    assert_eq!(members(1), sequential);
    assert_eq!(members(2), sequential);
}

#[test]
fn training_fits_a_smooth_function() {
    let (x, y) = regression_data(200, 3);
    let mut net = mlp(4);
    let config = TrainConfig {
        batch_size: 32,
        optimiser: Optimiser::adam(1e-2),
        ..TrainConfig::default()
    };
    let mut trainer = Trainer::new(&net, config, seeded_rng(4, 1)).unwrap();
    let first = trainer.fit(&mut net, &x, &y, 1, &Silent).unwrap();
    let last = trainer.fit(&mut net, &x, &y, 150, &Silent).unwrap();
    assert!(last.train_loss < 0.02, "{last:?}");
    assert!(last.train_loss < first.train_loss / 10.0);
    // A warm start continues the step count.
    assert_eq!(last.total_steps, 151 * 7);
}

#[test]
fn freezing_a_head_keeps_its_parameters() {
    let (x, y) = regression_data(64, 5);
    let arch = Architecture::split(2, &[8], Activation::Tanh, 1, 1);
    let start: Network<f32> =
        Network::new(arch, Init::KaimingUniform, &mut seeded_rng(6, 0)).unwrap();
    // Layer order is head 0 (two layers), then head 1 (two layers).
    let ranges: Vec<_> = start.layer_params().map(|(r, _)| r).collect();
    let head0 = ranges[0].start..ranges[1].end;
    let head1 = ranges[2].start..ranges[3].end;
    for (frozen, loss, kept, moved) in [
        (ParamGroup::Head(1), Loss::Mse, head1.clone(), head0.clone()),
        (
            ParamGroup::Head(0),
            Loss::GaussianNll {
                variance_floor: 1e-3,
            },
            head0,
            head1,
        ),
    ] {
        let mut net = start.clone();
        let config = TrainConfig {
            batch_size: 16,
            loss,
            frozen: vec![frozen],
            ..TrainConfig::default()
        };
        let mut trainer = Trainer::new(&net, config, seeded_rng(6, 1)).unwrap();
        trainer.fit(&mut net, &x, &y, 5, &Silent).unwrap();
        assert_eq!(
            net.params()[kept.clone()],
            start.params()[kept],
            "{frozen:?} changed"
        );
        assert!(
            net.params()[moved.clone()]
                .iter()
                .zip(&start.params()[moved])
                .all(|(a, b)| a != b),
            "not every trainable parameter moved with {frozen:?} frozen"
        );
    }
}

#[test]
fn freezing_the_trunk_trains_only_the_heads() {
    let (x, y) = regression_data(64, 7);
    let mut arch = Architecture::mlp(2, &[8], Activation::Relu, 1);
    arch.trunk = arch.heads[0].drain(..1).collect();
    let start: Network<f32> =
        Network::new(arch, Init::KaimingUniform, &mut seeded_rng(8, 0)).unwrap();
    let trunk = start.layer_params().next().unwrap().0;
    let mut net = start.clone();
    let config = TrainConfig {
        frozen: vec![ParamGroup::Trunk],
        ..TrainConfig::default()
    };
    let mut trainer = Trainer::new(&net, config, seeded_rng(8, 1)).unwrap();
    trainer.fit(&mut net, &x, &y, 5, &Silent).unwrap();
    assert_eq!(net.params()[trunk.clone()], start.params()[trunk.clone()]);
    assert_ne!(net.params()[trunk.end..], start.params()[trunk.end..]);
}

#[test]
fn freezing_everything_or_a_missing_head_is_rejected() {
    let net = mlp(9);
    for frozen in [vec![ParamGroup::Head(0)], vec![ParamGroup::Head(3)]] {
        let config = TrainConfig {
            frozen,
            ..TrainConfig::default()
        };
        assert!(matches!(
            Trainer::new(&net, config, seeded_rng(9, 1)),
            Err(NnError::Config(_))
        ));
    }
}

#[test]
fn early_stopping_stops_and_restores_the_best_epoch() {
    // Pure-noise targets and a large learning rate: the validation loss bottoms out early
    // and then rises as the network memorises the noise.
    let mut rng = seeded_rng(10, 3);
    let n = 60;
    let x = Table::new(
        n,
        2,
        (0..2 * n).map(|_| rng.random_range(-1.0f32..1.0)).collect(),
    )
    .unwrap();
    let y = Table::new(
        n,
        1,
        (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect(),
    )
    .unwrap();
    let arch = Architecture::mlp(2, &[64, 64], Activation::LeakyRelu, 1);
    let mut net: Network<f32> =
        Network::new(arch, Init::KaimingUniform, &mut seeded_rng(10, 0)).unwrap();
    let early = EarlyStopping {
        validation_fraction: 0.25,
        patience: 10,
        min_delta: 0.0,
    };
    let config = TrainConfig {
        batch_size: 8,
        optimiser: Optimiser::adam(1e-2),
        early_stopping: Some(early),
        ..TrainConfig::default()
    };
    let mut trainer = Trainer::new(&net, config, seeded_rng(10, 1)).unwrap();
    let report = trainer.fit(&mut net, &x, &y, 2000, &Silent).unwrap();
    assert!(report.stopped_early, "{report:?}");
    assert!(report.epochs < 500, "{report:?}");
    let best = report.validation_loss.unwrap();
    assert!(best.is_finite() && best < report.train_loss.max(1.0));

    // Without early stopping the same run goes the whole way.
    let mut plain: Network<f32> = Network::new(
        net.architecture().clone(),
        Init::KaimingUniform,
        &mut seeded_rng(10, 0),
    )
    .unwrap();
    let config = TrainConfig {
        early_stopping: None,
        ..trainer.config().clone()
    };
    let report = Trainer::new(&plain, config, seeded_rng(10, 1))
        .unwrap()
        .fit(&mut plain, &x, &y, 30, &Silent)
        .unwrap();
    assert_eq!(
        (report.epochs, report.stopped_early, report.validation_loss),
        (30, false, None)
    );
}

#[test]
fn early_stopping_with_zero_epochs_leaves_the_weights_alone() {
    let (x, y) = regression_data(40, 11);
    let mut net = mlp(11);
    let config = TrainConfig {
        early_stopping: Some(EarlyStopping::default()),
        ..TrainConfig::default()
    };
    let mut trainer = Trainer::new(&net, config, seeded_rng(11, 1)).unwrap();
    trainer.fit(&mut net, &x, &y, 5, &Silent).unwrap();
    let after_first = net.params().to_vec();
    // Perturb, then a zero-epoch fit must not restore the first call's best weights.
    net.params_mut()[0] += 1.0;
    let perturbed = net.params().to_vec();
    assert_ne!(perturbed, after_first);
    trainer.fit(&mut net, &x, &y, 0, &Silent).unwrap();
    assert_eq!(net.params(), &perturbed[..]);
}

fn dropout_net(seed: u64) -> Network<f32> {
    let arch = Architecture::mlp(2, &[32, 32], Activation::Relu, 1).with_hidden_dropout(0.2);
    Network::new(arch, Init::KaimingUniform, &mut seeded_rng(seed, 0)).unwrap()
}

#[test]
fn dropout_is_off_at_prediction_by_default() {
    let (x, _) = regression_data(20, 12);
    let net = dropout_net(12);
    // The same parameters without dropout predict the same: `predict` is deterministic.
    let mut arch = net.architecture().clone();
    arch.heads[0].iter_mut().for_each(|l| l.dropout = 0.0);
    let plain = Network::from_params(arch, net.params().to_vec()).unwrap();
    assert_eq!(net.predict(&x).unwrap(), plain.predict(&x).unwrap());
    assert_eq!(net.predict(&x).unwrap(), net.predict(&x).unwrap());
}

#[test]
fn sampled_predictions_vary_with_the_seed_and_repeat_with_it() {
    let (x, _) = regression_data(20, 13);
    let net = dropout_net(13);
    let a = net.predict_sampled(&x, &mut seeded_rng(1, 0)).unwrap();
    let b = net.predict_sampled(&x, &mut seeded_rng(1, 0)).unwrap();
    let c = net.predict_sampled(&x, &mut seeded_rng(2, 0)).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_ne!(a, net.predict(&x).unwrap());
}

#[test]
fn inverted_dropout_keeps_the_expected_activation() {
    // With dropout only before the linear output layer, the output is linear in the
    // masked activations, so the mean over many masks approaches the plain prediction.
    let arch = Architecture {
        inputs: 2,
        trunk: vec![],
        heads: vec![vec![
            concord_nn::LayerSpec {
                units: 64,
                activation: Activation::Tanh,
                dropout: 0.5,
            },
            concord_nn::LayerSpec::new(1, Activation::Identity),
        ]],
    };
    let net: Network<f64> =
        Network::new(arch, Init::KaimingUniform, &mut seeded_rng(14, 0)).unwrap();
    let x = Table::new(3, 2, vec![0.5, -0.5, 1.0, 1.0, -1.0, 0.2]).unwrap();
    let exact = net.predict(&x).unwrap();
    let mut rng = seeded_rng(14, 1);
    let samples = 4000;
    let mut mean = [0.0; 3];
    for _ in 0..samples {
        let s = net.predict_sampled(&x, &mut rng).unwrap();
        for (m, v) in mean.iter_mut().zip(s.as_slice()) {
            *m += v / f64::from(samples);
        }
    }
    for (m, e) in mean.iter().zip(exact.as_slice()) {
        assert!(
            (m - e).abs() < 0.03,
            "mean of sampled outputs {m}, plain output {e}"
        );
    }
}

#[test]
fn dropout_training_is_seeded() {
    let config = TrainConfig {
        batch_size: 10,
        ..TrainConfig::default()
    };
    let (x, y) = regression_data(50, 15);
    let run = |seed| {
        let mut net = dropout_net(15);
        let mut trainer = Trainer::new(&net, config.clone(), seeded_rng(seed, 1)).unwrap();
        trainer.fit(&mut net, &x, &y, 5, &Silent).unwrap();
        net
    };
    assert_eq!(run(1).params(), run(1).params());
    assert_ne!(run(1).params(), run(2).params());
}

#[test]
fn gaussian_nll_learns_the_noise_variance() {
    // y = x + noise with standard deviation 0.5: the variance head should settle near 0.25.
    let n = 400;
    let mut rng = seeded_rng(16, 3);
    let x: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let y: Vec<f32> = x
        .iter()
        .map(|&v| {
            let z: f32 = rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut rng);
            v + 0.5 * z
        })
        .collect();
    let (x, y) = (Table::new(n, 1, x).unwrap(), Table::new(n, 1, y).unwrap());
    let loss = Loss::GaussianNll {
        variance_floor: 1e-3,
    };
    let arch = Architecture::mlp(1, &[16], Activation::Tanh, 2);
    let mut net: Network<f32> =
        Network::new(arch, Init::KaimingUniform, &mut seeded_rng(16, 0)).unwrap();
    let config = TrainConfig {
        batch_size: 50,
        optimiser: Optimiser::adam(1e-2),
        loss,
        ..TrainConfig::default()
    };
    let mut trainer = Trainer::new(&net, config, seeded_rng(16, 1)).unwrap();
    trainer.fit(&mut net, &x, &y, 300, &Silent).unwrap();
    let out = net.predict(&x).unwrap();
    let mean_var: f64 = out
        .as_slice()
        .chunks(2)
        .map(|o| concord_nn::gaussian_variance(f64::from(o[1]), 1e-3))
        .sum::<f64>()
        / n as f64;
    assert!(
        (mean_var - 0.25).abs() < 0.06,
        "mean predicted variance {mean_var}"
    );
}

#[test]
fn softmax_classifier_separates_two_classes() {
    let n = 100;
    let mut rng = seeded_rng(17, 3);
    let x: Vec<f32> = (0..2 * n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let y: Vec<f32> = x
        .chunks(2)
        .flat_map(|p| {
            if p[0] + p[1] > 0.0 {
                [1.0, 0.0]
            } else {
                [0.0, 1.0]
            }
        })
        .collect();
    let (x, y) = (Table::new(n, 2, x).unwrap(), Table::new(n, 2, y).unwrap());
    let arch = Architecture::mlp(2, &[16], Activation::Relu, 2);
    let mut net: Network<f32> =
        Network::new(arch, Init::KaimingUniform, &mut seeded_rng(17, 0)).unwrap();
    let config = TrainConfig {
        batch_size: 20,
        optimiser: Optimiser::adam(1e-2),
        loss: Loss::SoftmaxCrossEntropy,
        ..TrainConfig::default()
    };
    let mut trainer = Trainer::new(&net, config, seeded_rng(17, 1)).unwrap();
    let report = trainer.fit(&mut net, &x, &y, 100, &Silent).unwrap();
    assert!(report.train_loss < 0.15, "{report:?}");
    let out = net.predict(&x).unwrap();
    let correct = out
        .as_slice()
        .chunks(2)
        .zip(y.as_slice().chunks(2))
        .filter(|(o, t)| (o[0] > o[1]) == (t[0] > t[1]))
        .count();
    assert!(correct >= 97, "{correct} of {n} correct");
}

#[test]
fn an_anchored_penalty_pulls_towards_the_anchor() {
    let (x, y) = regression_data(30, 18);
    let start = mlp(18);
    let distance = |net: &Network<f32>| -> f64 {
        net.params()
            .iter()
            .zip(start.params())
            .map(|(a, b)| f64::from(a - b).powi(2))
            .sum()
    };
    let fit = |lambda: f64| {
        let mut net = start.clone();
        let mut trainer = Trainer::new(&net, TrainConfig::default(), seeded_rng(18, 1)).unwrap();
        let penalty = Penalty::anchored(vec![lambda; net.layer_count()], start.params().to_vec());
        trainer.set_penalty(penalty, &net).unwrap();
        trainer.fit(&mut net, &x, &y, 200, &Silent).unwrap();
        distance(&net)
    };
    assert!(fit(10.0) < fit(0.0) / 2.0);
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let net = mlp(19);
    let (x, y) = regression_data(10, 19);
    let mut trainer = Trainer::new(&net, TrainConfig::default(), seeded_rng(19, 1)).unwrap();
    let mut target = net.clone();
    let wrong_cols = Table::<f32>::zeros(10, 3);
    assert!(matches!(
        target.predict(&wrong_cols),
        Err(NnError::Shape(_))
    ));
    assert!(matches!(
        trainer.fit(&mut target, &wrong_cols, &y, 1, &Silent),
        Err(NnError::Shape(_))
    ));
    let short_y = Table::<f32>::zeros(9, 1);
    assert!(matches!(
        trainer.fit(&mut target, &x, &short_y, 1, &Silent),
        Err(NnError::Shape(_))
    ));
    let mut nan = x.clone();
    nan.as_mut_slice()[5] = f32::NAN;
    match target.predict(&nan) {
        Err(NnError::NonFinite(m)) => assert!(m.contains("row 2, column 1"), "{m}"),
        other => panic!("{other:?}"),
    }
    let mut nan_y = y.clone();
    nan_y.as_mut_slice()[3] = f32::INFINITY;
    match trainer.fit(&mut target, &x, &nan_y, 1, &Silent) {
        Err(NnError::NonFinite(m)) => assert!(m.contains("target row 3, column 0"), "{m}"),
        other => panic!("{other:?}"),
    }
    let empty = Table::<f32>::zeros(0, 2);
    assert!(
        trainer
            .fit(&mut target, &empty, &Table::zeros(0, 1), 1, &Silent)
            .is_err()
    );
    assert_eq!(target.predict(&empty).unwrap().rows(), 0);

    let other = Network::<f32>::new(
        Architecture::mlp(2, &[4], Activation::Relu, 1),
        Init::KaimingUniform,
        &mut seeded_rng(1, 0),
    )
    .unwrap();
    let mut other_target = other.clone();
    assert!(trainer.fit(&mut other_target, &x, &y, 1, &Silent).is_err());
    let gaussian = TrainConfig {
        loss: Loss::GaussianNll {
            variance_floor: 0.0,
        },
        ..TrainConfig::default()
    };
    let mut t = Trainer::new(&net, gaussian, seeded_rng(1, 1)).unwrap();
    assert!(matches!(
        t.fit(&mut target, &x, &y, 1, &Silent),
        Err(NnError::Shape(_))
    ));
    let zero_batch = TrainConfig {
        batch_size: 0,
        ..TrainConfig::default()
    };
    assert!(matches!(
        Trainer::new(&net, zero_batch, seeded_rng(1, 1)),
        Err(NnError::Config(_))
    ));
    assert!(matches!(
        trainer.set_penalty(Penalty::l2(vec![1.0]), &net),
        Err(NnError::Shape(_))
    ));
    assert!(matches!(
        trainer.set_penalty(Penalty::l2(vec![-1.0; 3]), &net),
        Err(NnError::Config(_))
    ));
}

#[test]
fn divergence_is_reported() {
    let (x, mut y) = regression_data(20, 20);
    y.as_mut_slice().iter_mut().for_each(|v| *v *= 1e30);
    let mut net = mlp(20);
    let config = TrainConfig {
        optimiser: Optimiser::Sgd {
            learning_rate: 1e3,
            momentum: 0.0,
        },
        ..TrainConfig::default()
    };
    let mut trainer = Trainer::new(&net, config, seeded_rng(20, 1)).unwrap();
    assert!(matches!(
        trainer.fit(&mut net, &x, &y, 50, &Silent),
        Err(NnError::NonFinite(_))
    ));
}

#[test]
fn architecture_errors_name_the_layer() {
    let bad = Architecture::mlp(2, &[4, 0], Activation::Relu, 1);
    let err = Network::<f32>::new(bad, Init::KaimingUniform, &mut seeded_rng(0, 0)).unwrap_err();
    assert!(err.to_string().contains("layer 1 has zero units"), "{err}");
    let bad = Architecture::mlp(2, &[4], Activation::Relu, 1).with_hidden_dropout(1.0);
    assert!(Network::<f32>::new(bad, Init::KaimingUniform, &mut seeded_rng(0, 0)).is_err());
    let bad = Architecture::mlp(0, &[4], Activation::Relu, 1);
    assert!(Network::<f32>::new(bad, Init::KaimingUniform, &mut seeded_rng(0, 0)).is_err());
}

#[test]
fn a_step_budget_of_whole_epochs_is_those_epochs_and_a_partial_one_stops_mid_epoch() {
    // 100 rows in batches of 16: 7 steps per epoch.
    let (x, y) = regression_data(100, 1);
    let config = TrainConfig {
        batch_size: 16,
        ..TrainConfig::default()
    };
    let run = |budget: Option<usize>| {
        let mut net = mlp(3);
        let mut trainer = Trainer::new(&net, config.clone(), seeded_rng(3, 1)).unwrap();
        let report = match budget {
            Some(steps) => trainer.fit_steps(&mut net, &x, &y, steps, &Silent),
            None => trainer.fit(&mut net, &x, &y, 4, &Silent),
        }
        .unwrap();
        (net, report)
    };
    let (by_epochs, epochs_report) = run(None);
    let (by_steps, steps_report) = run(Some(28));
    assert_eq!(by_epochs.params(), by_steps.params());
    assert_eq!(epochs_report, steps_report);
    // 30 steps: four epochs and two batches of a fifth.
    let (partial, report) = run(Some(30));
    assert_eq!((report.epochs, report.total_steps), (5, 30));
    assert_ne!(partial.params(), by_epochs.params());
    let trainer = Trainer::new(&mlp(3), config, seeded_rng(3, 1)).unwrap();
    assert_eq!(trainer.epochs_for_steps(30, 100), 5);
    assert_eq!(trainer.epochs_for_steps(28, 100), 4);
}
