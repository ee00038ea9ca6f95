//! Property tests of the maps from raw outputs to variances, covariances and
//! probabilities, and of every loss's gradient on arbitrary outputs.

use concord_nn::{
    Loss, cholesky_factor, gaussian_variance, packed_len, sigmoid, softmax, softplus,
};
use proptest::prelude::*;

/// `Sigma = L L^T` from the `k x k` factor `l`.
fn covariance(l: &[f64], k: usize) -> Vec<f64> {
    let mut sigma = vec![0.0; k * k];
    for i in 0..k {
        for j in 0..k {
            sigma[i * k + j] = (0..k).map(|m| l[i * k + m] * l[j * k + m]).sum();
        }
    }
    sigma
}

/// Whether a textbook Cholesky decomposition of `sigma` succeeds with positive pivots,
/// i.e. `sigma` is symmetric positive definite.
fn positive_definite(sigma: &[f64], k: usize) -> bool {
    let mut l = vec![0.0; k * k];
    for i in 0..k {
        for j in 0..=i {
            let s: f64 =
                sigma[i * k + j] - (0..j).map(|m| l[i * k + m] * l[j * k + m]).sum::<f64>();
            if i == j {
                if s <= 0.0 {
                    return false;
                }
                l[i * k + i] = s.sqrt();
            } else {
                l[i * k + j] = s / l[j * k + j];
            }
        }
    }
    (0..k).all(|i| (0..k).all(|j| sigma[i * k + j] == sigma[j * k + i]))
}

fn raw_and_k() -> impl Strategy<Value = (usize, Vec<f64>)> {
    (1usize..=5).prop_flat_map(|k| (Just(k), prop::collection::vec(-4.0f64..4.0, packed_len(k))))
}

/// Central-difference check of `loss`'s gradient with respect to the network output.
fn check_output_gradient(
    loss: Loss,
    output: &[f64],
    cols: usize,
    target: &[f64],
) -> Result<(), TestCaseError> {
    let mut grad = vec![0.0; output.len()];
    let value = loss.evaluate(output, cols, target, Some(&mut grad));
    let h = 1e-6;
    // The difference quotient carries the rounding of `up - down` (about `eps |loss| / h`),
    // which dominates for large losses (raw outputs up to 4 give variances near e^8).
    let rounding = 16.0 * f64::EPSILON * value.abs() / h;
    let mut probe = output.to_vec();
    for i in 0..output.len() {
        probe[i] = output[i] + h;
        let up = loss.evaluate(&probe, cols, target, None);
        probe[i] = output[i] - h;
        let down = loss.evaluate(&probe, cols, target, None);
        probe[i] = output[i];
        let fd = (up - down) / (2.0 * h);
        prop_assert!(
            (fd - grad[i]).abs() <= 1e-6 * grad[i].abs().max(1.0) + rounding,
            "output {}: {} vs {}",
            i,
            grad[i],
            fd
        );
    }
    Ok(())
}

proptest! {
    #[test]
    fn cholesky_covariance_is_positive_definite((k, raw) in raw_and_k(), floor in prop_oneof![Just(0.0), 1e-6f64..1.0]) {
        let mut l = vec![f64::NAN; k * k];
        cholesky_factor(&raw, k, floor, &mut l);
        for i in 0..k {
            prop_assert!(l[i * k + i] > 0.0);
            prop_assert!(l[i * k + i] >= floor.sqrt());
            for j in i + 1..k {
                prop_assert_eq!(l[i * k + j], 0.0);
            }
        }
        let sigma = covariance(&l, k);
        prop_assert!(positive_definite(&sigma, k));
        // The floor bounds every variance from below.
        for i in 0..k {
            prop_assert!(sigma[i * k + i] >= floor * (1.0 - 1e-12));
        }
    }

    #[test]
    fn softplus_is_positive_increasing_and_above_relu(a in -50.0f64..50.0, b in -50.0f64..50.0) {
        prop_assert!(softplus(a) > 0.0);
        prop_assert!(softplus(a) >= a.max(0.0));
        prop_assert!(softplus(a) <= a.max(0.0) + 2f64.ln() + 1e-12);
        if a < b {
            prop_assert!(softplus(a) <= softplus(b));
        }
        prop_assert!(gaussian_variance(a, 1e-3) > 1e-3 * (1.0 - 1e-12));
        prop_assert!((sigmoid(a) + sigmoid(-a) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn softmax_is_a_distribution(logits in prop::collection::vec(-300.0f64..300.0, 1..8)) {
        let mut p = vec![0.0; logits.len()];
        softmax(&logits, &mut p);
        prop_assert!(p.iter().all(|v| (0.0..=1.0).contains(v)));
        prop_assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let argmax = logits.iter().enumerate().fold(0, |m, (i, v)| if *v > logits[m] { i } else { m });
        prop_assert!(p.iter().all(|v| *v <= p[argmax]));
    }

    #[test]
    fn loss_gradients_match_finite_differences(
        k in 1usize..=3,
        rows in 1usize..=4,
        seed in any::<u64>(),
    ) {
        use rand::RngExt;
        let mut rng = concord_nn::seeded_rng(seed, 0);
        let mut values = |n: usize| -> Vec<f64> { (0..n).map(|_| rng.random_range(-2.0..2.0)).collect() };
        let target = values(rows * k);
        for loss in [
            Loss::Mse,
            Loss::GaussianNll { variance_floor: 1e-2 },
            Loss::CholeskyNll { variance_floor: 1e-2 },
            Loss::SoftmaxCrossEntropy,
        ] {
            let cols = loss.output_width(k);
            let output = values(rows * cols);
            check_output_gradient(loss, &output, cols, &target)?;
        }
    }
}

#[test]
fn cholesky_nll_equals_the_closed_form_in_two_dimensions() {
    // L = [[a, 0], [c, b]] with a = softplus(ra), b = softplus(rb); Sigma = L L^T.
    let (ra, c, rb) = (0.3f64, -0.7, -0.2);
    let (mu, d) = ([0.5, -1.0], [1.5, 0.25]);
    let output = [mu[0], mu[1], ra, c, rb];
    let loss = Loss::CholeskyNll {
        variance_floor: 0.0,
    }
    .evaluate(&output, 5, &d, None);
    let (a, b) = (softplus(ra), softplus(rb));
    let sigma = [a * a, a * c, a * c, c * c + b * b];
    let det = sigma[0] * sigma[3] - sigma[1] * sigma[2];
    let r = [d[0] - mu[0], d[1] - mu[1]];
    let quad =
        (sigma[3] * r[0] * r[0] - 2.0 * sigma[1] * r[0] * r[1] + sigma[0] * r[1] * r[1]) / det;
    let expected = 0.5 * quad + 0.5 * det.ln();
    assert!((loss - expected).abs() < 1e-12, "{loss} vs {expected}");
}

#[test]
fn gaussian_nll_equals_its_formula() {
    let output = [0.5f64, -0.3, 1.0, 2.0];
    let target = [1.0, 0.0];
    let loss = Loss::GaussianNll {
        variance_floor: 0.1,
    }
    .evaluate(&output, 4, &target, None);
    let expected: f64 = [(0.5, 1.0, 1.0), (-0.3, 2.0, 0.0)]
        .iter()
        .map(|&(mu, s, d)| {
            let var = softplus(s) + 0.1;
            0.5 * (d - mu) * (d - mu) / var + 0.5 * f64::ln(var)
        })
        .sum();
    assert!((loss - expected).abs() < 1e-12);
    let mse = Loss::Mse.evaluate(&[1.0f64, 3.0, 2.0, 5.0], 2, &[0.0, 1.0, 2.0, 1.0], None);
    // Rows: (1 + 4) / 2 and (0 + 16) / 2, averaged.
    assert_eq!(mse, 5.25);
    let ce = Loss::SoftmaxCrossEntropy.evaluate(&[0.0f64, 0.0], 2, &[1.0, 0.0], None);
    assert!((ce - 2f64.ln()).abs() < 1e-15);
}
