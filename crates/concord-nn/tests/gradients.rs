//! Finite-difference checks of every gradient the engine computes, in `f64`: each
//! activation, dense layers in a trunk-and-heads graph, dropout, every loss and the
//! penalties. Central differences with step `1e-6` agree with exact gradients to about
//! `1e-9`, so a tolerance of `1e-7` (relative to `max(1, |g|)`) catches any wrong term.

use concord_nn::{
    Activation, Architecture, Init, LayerSpec, Loss, Network, Penalty, Table, seeded_rng,
};
use rand::RngExt;

const STEP: f64 = 1e-6;
const TOLERANCE: f64 = 1e-7;

fn random_table(rows: usize, cols: usize, seed: u64) -> Table<f64> {
    let mut rng = seeded_rng(seed, 99);
    let data = (0..rows * cols)
        .map(|_| rng.random_range(-1.5..1.5))
        .collect();
    Table::new(rows, cols, data).unwrap()
}

/// Compares `net`'s analytic gradient of `loss` on `(x, y)` with central differences over
/// every parameter. With `dropout = Some((seed, stream))`, every evaluation replays the
/// same masks from a fresh RNG.
fn check(
    net: &Network<f64>,
    x: &Table<f64>,
    y: &Table<f64>,
    loss: Loss,
    dropout: Option<(u64, u64)>,
) {
    let eval = |net: &Network<f64>| {
        let mut rng = dropout.map(|(seed, stream)| seeded_rng(seed, stream));
        net.gradient(x, y, loss, rng.as_mut()).unwrap()
    };
    let (value, grad) = eval(net);
    assert!(value.is_finite());
    assert!(
        grad.iter().any(|g| *g != 0.0),
        "{loss:?}: gradient is all zero"
    );
    let mut probe = net.clone();
    for (i, &g) in grad.iter().enumerate() {
        let p = net.params()[i];
        probe.params_mut()[i] = p + STEP;
        let up = eval(&probe).0;
        probe.params_mut()[i] = p - STEP;
        let down = eval(&probe).0;
        probe.params_mut()[i] = p;
        let fd = (up - down) / (2.0 * STEP);
        assert!(
            (fd - g).abs() <= TOLERANCE * g.abs().max(1.0),
            "{loss:?}, parameter {i}: analytic {g}, finite difference {fd}"
        );
    }
}

fn net(arch: Architecture, seed: u64) -> Network<f64> {
    Network::new(arch, Init::KaimingUniform, &mut seeded_rng(seed, 0)).unwrap()
}

#[test]
fn every_activation_in_a_two_hidden_layer_mlp() {
    let x = random_table(7, 3, 1);
    let y = random_table(7, 2, 2);
    for (seed, act) in Activation::ALL.into_iter().enumerate() {
        let arch = Architecture::mlp(3, &[5, 4], act, 2);
        check(&net(arch, seed as u64), &x, &y, Loss::Mse, None);
    }
}

#[test]
fn activation_on_the_output_layer() {
    // Sigmoid and softplus outputs (bounded targets, positive targets).
    let x = random_table(6, 2, 3);
    let y = random_table(6, 1, 4);
    for act in [Activation::Sigmoid, Activation::Softplus, Activation::Tanh] {
        let arch = Architecture {
            inputs: 2,
            trunk: vec![],
            heads: vec![vec![
                LayerSpec::new(4, Activation::Tanh),
                LayerSpec::new(1, act),
            ]],
        };
        check(&net(arch, 5), &x, &y, Loss::Mse, None);
    }
}

/// A shared trunk read by two heads of different depth: gradients from both heads add up
/// in the trunk.
fn trunk_and_heads(outputs: [usize; 2], activation: Activation) -> Architecture {
    Architecture {
        inputs: 3,
        trunk: vec![
            LayerSpec::new(6, activation),
            LayerSpec::new(5, Activation::Tanh),
        ],
        heads: vec![
            vec![LayerSpec::new(outputs[0], Activation::Identity)],
            vec![
                LayerSpec::new(4, activation),
                LayerSpec::new(outputs[1], Activation::Identity),
            ],
        ],
    }
}

#[test]
fn trunk_feeding_two_heads() {
    let x = random_table(8, 3, 6);
    let y = random_table(8, 2, 7);
    let arch = trunk_and_heads([2, 2], Activation::LeakyRelu);
    check(
        &net(arch, 8),
        &x,
        &y,
        Loss::GaussianNll {
            variance_floor: 1e-3,
        },
        None,
    );
}

#[test]
fn split_network_with_every_loss() {
    let x = random_table(9, 2, 10);
    let k = 3;
    let y = random_table(9, k, 11);
    let losses = [
        Loss::Mse,
        Loss::GaussianNll {
            variance_floor: 0.0,
        },
        Loss::GaussianNll {
            variance_floor: 0.05,
        },
        Loss::CholeskyNll {
            variance_floor: 0.0,
        },
        Loss::CholeskyNll {
            variance_floor: 0.05,
        },
    ];
    for (seed, loss) in losses.into_iter().enumerate() {
        let variance_outputs = loss.output_width(k) - k;
        // Mse on a split net reads only the mean head (the first stage of a split fit).
        let variance_outputs = variance_outputs.max(2);
        let arch = Architecture::split(2, &[6, 5], Activation::Softplus, k, variance_outputs);
        check(&net(arch, seed as u64), &x, &y, loss, None);
    }
}

#[test]
fn cholesky_nll_in_two_and_four_dimensions() {
    for (k, seed) in [(2, 20), (4, 21)] {
        let x = random_table(10, 2, seed);
        let y = random_table(10, k, seed + 100);
        let loss = Loss::CholeskyNll {
            variance_floor: 1e-3,
        };
        let arch = Architecture::mlp(2, &[8], Activation::Tanh, loss.output_width(k));
        check(&net(arch, seed), &x, &y, loss, None);
    }
}

#[test]
fn softmax_cross_entropy_with_hard_and_soft_labels() {
    let x = random_table(8, 2, 30);
    let mut hard = vec![0.0; 8 * 4];
    for r in 0..8 {
        hard[r * 4 + r % 4] = 1.0;
    }
    let hard = Table::new(8, 4, hard).unwrap();
    // Soft labels that do not sum to one exercise the `p * mass - d` term.
    let soft = Table::new(8, 4, (0..32).map(|i| f64::from(i % 5) * 0.15).collect()).unwrap();
    for y in [hard, soft] {
        let arch = Architecture::mlp(2, &[6], Activation::Sigmoid, 4);
        check(&net(arch, 31), &x, &y, Loss::SoftmaxCrossEntropy, None);
    }
}

#[test]
fn dropout_with_fixed_masks() {
    let x = random_table(12, 3, 40);
    let y = random_table(12, 2, 41);
    let arch = trunk_and_heads([1, 1], Activation::Relu).with_hidden_dropout(0.3);
    check(&net(arch, 42), &x, &y, Loss::Mse, Some((43, 7)));
}

#[test]
fn gaussian_prior_initialisation() {
    let x = random_table(6, 2, 50);
    let y = random_table(6, 1, 51);
    let arch = Architecture::mlp(2, &[5], Activation::Tanh, 1);
    let init = Init::GaussianPrior {
        variance_scale: 2.0,
    };
    let net = Network::new(arch, init, &mut seeded_rng(52, 0)).unwrap();
    check(&net, &x, &y, Loss::Mse, None);
}

#[test]
fn plain_and_anchored_l2_penalties() {
    let arch = Architecture::mlp(3, &[4], Activation::Relu, 2);
    let net = net(arch, 60);
    let anchor: Vec<f64> = random_table(1, net.params().len(), 61).as_slice().to_vec();
    for penalty in [
        Penalty::l2(vec![0.5, 2.0]),
        Penalty::anchored(vec![1.5, 0.25], anchor),
    ] {
        let n = 17;
        let (value, grad) = penalty.value_and_gradient(&net, n).unwrap();
        assert!(value > 0.0);
        let mut probe = net.clone();
        for (i, &g) in grad.iter().enumerate() {
            let p = net.params()[i];
            probe.params_mut()[i] = p + STEP;
            let up = penalty.value_and_gradient(&probe, n).unwrap().0;
            probe.params_mut()[i] = p - STEP;
            let down = penalty.value_and_gradient(&probe, n).unwrap().0;
            probe.params_mut()[i] = p;
            let fd = (up - down) / (2.0 * STEP);
            assert!(
                (fd - g).abs() <= TOLERANCE * g.abs().max(1.0),
                "parameter {i}: {g} vs {fd}"
            );
        }
    }
}

#[test]
fn anchored_penalty_is_zero_at_the_anchor() {
    let net = net(Architecture::mlp(2, &[3], Activation::Relu, 1), 70);
    let penalty = Penalty::anchored(vec![3.0, 3.0], net.params().to_vec());
    let (value, grad) = penalty.value_and_gradient(&net, 10).unwrap();
    assert_eq!(value, 0.0);
    assert!(grad.iter().all(|g| *g == 0.0));
}

#[test]
fn penalty_value_matches_its_definition() {
    // (1/N) sum_l lambda_l ||theta_l||^2 on a 1-2-1 network: layer 0 has 4 parameters,
    // layer 1 has 3.
    let arch = Architecture::mlp(1, &[2], Activation::Identity, 1);
    let params = vec![1.0, 2.0, 3.0, 4.0, 0.5, 0.5, 1.0];
    let net = Network::from_params(arch, params).unwrap();
    let (value, _) = Penalty::l2(vec![2.0, 4.0])
        .value_and_gradient(&net, 5)
        .unwrap();
    let expected = (2.0 * 30.0 + 4.0 * 1.5) / 5.0;
    assert!((value - expected).abs() < 1e-12, "{value} vs {expected}");
}
