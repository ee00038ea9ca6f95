//! Optimiser steps against hand-computed references, directly and through a `Trainer`.

use concord_data::progress::Silent;
use concord_nn::{
    Activation, Architecture, Init, Loss, Network, Optimiser, OptimiserState, Table, TrainConfig,
    Trainer, seeded_rng,
};

/// The range list covering all `n` parameters.
fn whole(n: usize) -> Vec<std::ops::Range<usize>> {
    std::iter::once(0..n).collect()
}

#[test]
fn default_optimiser_is_adam_with_the_usual_constants() {
    assert_eq!(
        Optimiser::default(),
        Optimiser::Adam {
            learning_rate: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
        }
    );
}

#[test]
fn two_adam_steps_equal_the_textbook_update() {
    let opt = Optimiser::Adam {
        learning_rate: 0.01,
        beta1: 0.9,
        beta2: 0.999,
        epsilon: 1e-8,
    };
    let mut params = vec![1.0f64, -2.0, 0.5];
    let mut state = OptimiserState::new(3);
    let g1 = [0.5, -0.1, 0.0];
    let g2 = [-0.3, -0.2, 4.0];
    state.update(&opt, &mut params, &g1, &whole(3));
    // Adam's first step moves each parameter by about the learning rate, against the
    // gradient's sign, whatever the gradient's size.
    assert!((params[0] - 0.99).abs() < 1e-9 && (params[1] + 1.99).abs() < 1e-9);
    assert_eq!(params[2], 0.5);
    state.update(&opt, &mut params, &g2, &whole(3));
    assert_eq!(state.steps(), 2);

    // Kingma & Ba, Algorithm 1, written out by hand for t = 1, 2.
    let expected: Vec<f64> = (0..3)
        .map(|i| {
            let mut p = [1.0, -2.0, 0.5][i];
            let (mut m, mut v) = (0.0, 0.0);
            for (t, g) in [(1, g1[i]), (2, g2[i])] {
                m = 0.9 * m + 0.1 * g;
                v = 0.999 * v + 0.001 * g * g;
                let m_hat = m / (1.0 - 0.9f64.powi(t));
                let v_hat = v / (1.0 - 0.999f64.powi(t));
                p -= 0.01 * m_hat / (v_hat.sqrt() + 1e-8);
            }
            p
        })
        .collect();
    for (a, e) in params.iter().zip(&expected) {
        assert!((a - e).abs() < 1e-15, "{a} vs {e}");
    }
}

#[test]
fn sgd_with_and_without_momentum() {
    let mut params = vec![1.0f64, 2.0];
    let mut state = OptimiserState::new(2);
    let plain = Optimiser::Sgd {
        learning_rate: 0.5,
        momentum: 0.0,
    };
    state.update(&plain, &mut params, &[0.25, -1.0], &whole(2));
    assert_eq!(params, vec![0.875, 2.5]);

    let heavy = Optimiser::Sgd {
        learning_rate: 0.5,
        momentum: 0.5,
    };
    let mut params = vec![0.0f64];
    let mut state = OptimiserState::new(1);
    state.update(&heavy, &mut params, &[1.0], &whole(1));
    state.update(&heavy, &mut params, &[1.0], &whole(1));
    // Velocities 1 and 1.5: p = -0.5 - 0.75.
    assert_eq!(params, vec![-1.25]);
}

#[test]
fn updates_touch_only_the_given_ranges() {
    let mut params = vec![1.0f64; 5];
    let mut state = OptimiserState::new(5);
    state.update(&Optimiser::adam(0.1), &mut params, &[1.0; 5], &[1..2, 3..5]);
    assert_eq!(params[0], 1.0);
    assert_eq!(params[2], 1.0);
    assert!(params[1] < 1.0 && params[3] < 1.0 && params[4] < 1.0);
}

#[test]
fn out_of_range_hyper_parameters_are_rejected() {
    for bad in [
        Optimiser::adam(0.0),
        Optimiser::adam(f64::NAN),
        Optimiser::Adam {
            learning_rate: 1e-3,
            beta1: 1.0,
            beta2: 0.999,
            epsilon: 1e-8,
        },
        Optimiser::Sgd {
            learning_rate: 0.1,
            momentum: -0.5,
        },
    ] {
        assert!(bad.validate().is_err(), "{bad:?}");
    }
}

/// One epoch with the whole data set as one batch is one optimiser step on the full-batch
/// gradient: the trainer must reproduce `Network::gradient` plus a hand-written update.
#[test]
fn one_trainer_step_equals_gradient_plus_update() {
    let x = Table::new(
        5,
        2,
        vec![0.1, 0.2, -0.3, 0.4, 0.5, -0.6, 0.7, 0.8, -0.9, 1.0],
    )
    .unwrap();
    let y = Table::new(5, 1, vec![1.0, -1.0, 0.5, 0.0, 2.0]).unwrap();
    let arch = Architecture::mlp(2, &[4], Activation::Tanh, 1);
    let start: Network<f64> =
        Network::new(arch, Init::KaimingUniform, &mut seeded_rng(3, 0)).unwrap();
    let (_, grad) = start.gradient(&x, &y, Loss::Mse, None).unwrap();
    for optimiser in [
        Optimiser::adam(1e-3),
        Optimiser::Sgd {
            learning_rate: 0.1,
            momentum: 0.0,
        },
    ] {
        let mut expected = start.params().to_vec();
        let len = expected.len();
        OptimiserState::new(len).update(&optimiser, &mut expected, &grad, &whole(len));

        let mut net = start.clone();
        let config = TrainConfig {
            batch_size: 5,
            optimiser,
            ..TrainConfig::default()
        };
        let mut trainer = Trainer::new(&net, config, seeded_rng(3, 1)).unwrap();
        let report = trainer.fit(&mut net, &x, &y, 1, &Silent).unwrap();
        assert_eq!(report.total_steps, 1);
        // The trainer sums the batch in shuffled row order: equal up to rounding.
        for (a, e) in net.params().iter().zip(&expected) {
            assert!((a - e).abs() < 1e-14, "{optimiser:?}: {a} vs {e}");
        }
        assert_ne!(net.params(), start.params());
    }
}
