//! A 2-D-output split network with a full covariance recovers a known, input-dependent
//! covariance (correlation included) from samples.

use concord_data::Matrix;
use concord_data::progress::Silent;
use concord_uncertainty::{
    CovarianceKind, SplitConfig, SplitNetwork, Training, UncertaintyEstimator,
};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

/// The true mean and covariance (row-major 2 x 2) at `x` in [-1, 1]: both standard
/// deviations and the correlation (0.26..0.74) vary with `x`.
fn truth(x: f64) -> ([f64; 2], [f64; 4]) {
    let s1 = 0.3 + 0.2 * x;
    let s2 = 0.4 - 0.15 * x;
    let c = (0.5 + 0.3 * x) * s1 * s2;
    ([(2.0 * x).sin(), 0.5 * x], [s1 * s1, c, c, s2 * s2])
}

/// `n` inputs evenly spread on [-1, 1] with one correlated Gaussian target pair each.
fn samples(n: usize, seed: u64) -> (Matrix, Matrix) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut xs = Vec::with_capacity(n);
    let mut ys = Vec::with_capacity(2 * n);
    for i in 0..n {
        let x = -1.0 + 2.0 * i as f64 / (n - 1) as f64;
        let (mu, s) = truth(x);
        // Box-Muller: two independent standard normals.
        let r = (-2.0 * (1.0 - rng.random::<f64>()).ln()).sqrt();
        let angle = std::f64::consts::TAU * rng.random::<f64>();
        let (z1, z2) = (r * angle.cos(), r * angle.sin());
        let l11 = s[0].sqrt();
        let l21 = s[1] / l11;
        let l22 = (s[3] - l21 * l21).sqrt();
        xs.push(x);
        ys.extend([mu[0] + l11 * z1, mu[1] + l21 * z1 + l22 * z2]);
    }
    (
        Matrix::new(n, 1, xs).unwrap(),
        Matrix::new(n, 2, ys).unwrap(),
    )
}

#[test]
fn full_covariance_split_network_recovers_a_known_covariance_within_15_percent() {
    let n = 10_000;
    for seed in [0, 1] {
        let (x, y) = samples(n, 100 + seed);
        let mut net = SplitNetwork::new(SplitConfig {
            // A small learning rate: the NLL's gradient noise otherwise leaves the variance
            // branch jittering by 10-20% around its optimum.
            training: Training {
                hidden: vec![32, 32],
                epochs: 40,
                min_steps: 0,
                learning_rate: 2e-4,
                seed,
                ..Training::default()
            },
            covariance: CovarianceKind::Full,
            ..SplitConfig::default()
        });
        net.fit(&x, &y, &Silent).unwrap();
        let query: Vec<f64> = (0..7).map(|i| -0.6 + 0.2 * f64::from(i)).collect();
        let p = net
            .predict(&Matrix::new(query.len(), 1, query.clone()).unwrap())
            .unwrap();
        let cov = p
            .covariance
            .as_ref()
            .expect("a full-covariance split net predicts covariances");
        for (i, &q) in query.iter().enumerate() {
            let (mu, s) = truth(q);
            let c = cov.get(i);
            let at = format!("seed {seed}, x = {q:.1}: predicted {c:?}, true {s:?}");
            // Measured: at most 0.08 (Frobenius), 0.09 (variances), 0.03 (correlation).
            let frobenius = |m: &[f64]| m.iter().map(|v| v * v).sum::<f64>().sqrt();
            let diff: Vec<f64> = c.iter().zip(&s).map(|(a, b)| a - b).collect();
            assert!(frobenius(&diff) <= 0.15 * frobenius(&s), "{at}");
            for d in [0, 3] {
                assert!((c[d] - s[d]).abs() <= 0.15 * s[d], "{at}");
                assert_eq!(p.variance.get(i, d / 3), c[d], "variance is the diagonal");
            }
            let rho = |m: &[f64]| m[1] / (m[0] * m[3]).sqrt();
            assert!((rho(c) - rho(&s)).abs() <= 0.15 * rho(&s), "{at}");
            assert_eq!(c[1], c[2], "{at}: symmetric");
            for (k, m) in mu.iter().enumerate() {
                assert!((p.mean.get(i, k) - m).abs() < 0.05, "{at}: mean {k}");
            }
        }
    }
}
