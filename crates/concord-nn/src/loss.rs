//! Training criteria, and the maps from raw network outputs to variances, Cholesky factors
//! and class probabilities that the losses and their users share.

use serde::{Deserialize, Serialize};

use crate::activation::{sigmoid, softplus};
use crate::{NnError, Scalar, Table};

/// The largest output dimension [`Loss::CholeskyNll`] supports (its per-row work uses
/// fixed-size stack buffers so a training step allocates nothing).
pub const MAX_CHOLESKY_DIM: usize = 16;

/// A training criterion: the mean over the batch rows of a per-row loss.
///
/// Every loss reads the network output row `o` against the target row `d` (`K` columns):
/// - `Mse`: `mean_k (o_k - d_k)^2` over the first `K` outputs; further output columns are
///   ignored and get zero gradient (the mean branch of a split network in stage 1).
/// - `GaussianNll`: outputs `[mu_1..mu_K, s_1..s_K]`, independent variances
///   `var_k = softplus(s_k) + variance_floor`, loss
///   `sum_k 0.5 (d_k - mu_k)^2 / var_k + 0.5 ln var_k` (thesis Eq. 2.20, without the
///   constant `0.5 ln 2 pi`).
/// - `CholeskyNll`: outputs `[mu (K), packed lower triangle of L (K(K+1)/2, row by row)]`,
///   `L_ii = softplus(raw_ii) + sqrt(variance_floor)`, `L_ij = raw_ij` below the
///   diagonal, `Sigma = L L^T`; loss `0.5 r^T Sigma^-1 r + 0.5 ln det Sigma` with
///   `r = d - mu` (the intended form of the thesis' garbled Eq. 2.22).
/// - `SoftmaxCrossEntropy`: `K` logits against `K` target probabilities (one-hot for hard
///   labels), loss `-sum_k d_k ln softmax(o)_k`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Loss {
    /// Mean squared error.
    Mse,
    /// Heteroscedastic Gaussian negative log-likelihood, one variance per dimension.
    GaussianNll {
        /// Added to every predicted variance (keeps the loss bounded on exact fits).
        variance_floor: f64,
    },
    /// Full-covariance Gaussian negative log-likelihood through a Cholesky factor.
    CholeskyNll {
        /// Floor on every predicted variance, as `sqrt(floor)` added to `L`'s diagonal.
        variance_floor: f64,
    },
    /// Softmax followed by cross-entropy.
    SoftmaxCrossEntropy,
}

impl Loss {
    /// The network output width this loss needs for `targets` target columns.
    pub fn output_width(self, targets: usize) -> usize {
        match self {
            Loss::Mse | Loss::SoftmaxCrossEntropy => targets,
            Loss::GaussianNll { .. } => 2 * targets,
            Loss::CholeskyNll { .. } => targets + packed_len(targets),
        }
    }

    /// Checks that a network with `outputs` outputs can be trained on targets `y`.
    pub fn check<T: Scalar>(self, outputs: usize, y: &Table<T>) -> Result<(), NnError> {
        let k = y.cols();
        if k == 0 {
            return Err(NnError::Shape("targets have no columns".into()));
        }
        let fits = match self {
            Loss::Mse => outputs >= k,
            _ => outputs == self.output_width(k),
        };
        if !fits {
            return Err(NnError::Shape(format!(
                "{self:?} on {k} target columns needs {} network outputs, the network has {outputs}",
                self.output_width(k)
            )));
        }
        if matches!(self, Loss::CholeskyNll { .. }) && k > MAX_CHOLESKY_DIM {
            return Err(NnError::Shape(format!(
                "CholeskyNll supports at most {MAX_CHOLESKY_DIM} target columns, got {k}"
            )));
        }
        let floor = match self {
            Loss::GaussianNll { variance_floor } | Loss::CholeskyNll { variance_floor } => {
                variance_floor
            }
            _ => 0.0,
        };
        if !(floor.is_finite() && floor >= 0.0) {
            return Err(NnError::Config(format!(
                "variance floor {floor} must be finite and non-negative"
            )));
        }
        if let Some((r, c)) = y.first_non_finite() {
            return Err(NnError::NonFinite(format!("target row {r}, column {c}")));
        }
        Ok(())
    }

    /// The mean loss of `output` (`rows x out_cols`) against `target` (`rows x K`), and
    /// with `grad` its gradient with respect to `output`. Accumulates in `f64`.
    pub fn evaluate<T: Scalar>(
        self,
        output: &[T],
        out_cols: usize,
        target: &[T],
        grad: Option<&mut [T]>,
    ) -> f64 {
        let rows = output.len() / out_cols.max(1);
        if rows == 0 {
            return 0.0;
        }
        let k = target.len() / rows;
        let scale = T::from_f64(1.0 / rows as f64);
        let mut total = 0.0;
        let mut grad = grad;
        for r in 0..rows {
            let o = &output[r * out_cols..(r + 1) * out_cols];
            let d = &target[r * k..(r + 1) * k];
            let g = grad
                .as_deref_mut()
                .map(|g| &mut g[r * out_cols..(r + 1) * out_cols]);
            total += match self {
                Loss::Mse => mse_row(o, d, scale, g),
                Loss::GaussianNll { variance_floor } => {
                    gaussian_row(o, d, T::from_f64(variance_floor), scale, g)
                }
                Loss::CholeskyNll { variance_floor } => {
                    cholesky_row(o, d, T::from_f64(variance_floor.sqrt()), scale, g)
                }
                Loss::SoftmaxCrossEntropy => softmax_row(o, d, scale, g),
            };
        }
        total / rows as f64
    }
}

fn mse_row<T: Scalar>(o: &[T], d: &[T], scale: T, g: Option<&mut [T]>) -> f64 {
    let k = d.len();
    let per_dim = T::from_f64(2.0 / k as f64) * scale;
    let mut sum = 0.0;
    for (&oi, &di) in o.iter().zip(d) {
        let e = (oi - di).to_f64();
        sum += e * e;
    }
    if let Some(g) = g {
        let (head, rest) = g.split_at_mut(k);
        for ((gi, &oi), &di) in head.iter_mut().zip(o).zip(d) {
            *gi = (oi - di) * per_dim;
        }
        rest.fill(T::ZERO);
    }
    sum / k as f64
}

fn gaussian_row<T: Scalar>(o: &[T], d: &[T], floor: T, scale: T, g: Option<&mut [T]>) -> f64 {
    let k = d.len();
    let half = T::from_f64(0.5);
    let mut sum = 0.0;
    let mut g = g;
    for i in 0..k {
        let (mu, s) = (o[i], o[k + i]);
        let var = softplus(s) + floor;
        let r = d[i] - mu;
        sum += (half * r * r / var + half * var.ln()).to_f64();
        if let Some(g) = g.as_deref_mut() {
            g[i] = -r / var * scale;
            let d_var = half * (T::ONE / var - r * r / (var * var));
            g[k + i] = d_var * sigmoid(s) * scale;
        }
    }
    sum
}

/// The Cholesky factor's entries from one row of raw outputs (see [`Loss::CholeskyNll`]):
/// fills `l` (`k x k`, row-major, zero above the diagonal).
pub fn cholesky_factor<T: Scalar>(raw: &[T], k: usize, variance_floor: f64, l: &mut [T]) {
    let sqrt_floor = T::from_f64(variance_floor.sqrt());
    l[..k * k].fill(T::ZERO);
    for i in 0..k {
        for j in 0..=i {
            let v = raw[packed_index(i, j)];
            l[i * k + j] = if i == j { softplus(v) + sqrt_floor } else { v };
        }
    }
}

/// Number of entries of a packed `k x k` lower triangle.
pub fn packed_len(k: usize) -> usize {
    k * (k + 1) / 2
}

fn packed_index(i: usize, j: usize) -> usize {
    i * (i + 1) / 2 + j
}

/// The variance `softplus(raw) + variance_floor` of [`Loss::GaussianNll`].
pub fn gaussian_variance<T: Scalar>(raw: T, variance_floor: f64) -> T {
    softplus(raw) + T::from_f64(variance_floor)
}

fn cholesky_row<T: Scalar>(o: &[T], d: &[T], sqrt_floor: T, scale: T, g: Option<&mut [T]>) -> f64 {
    let k = d.len();
    let raw = &o[k..];
    let entry = |i: usize, j: usize| {
        let v = raw[packed_index(i, j)];
        if i == j { softplus(v) + sqrt_floor } else { v }
    };
    // z = L^-1 r by forward substitution.
    let mut z = [T::ZERO; MAX_CHOLESKY_DIM];
    let mut log_det = 0.0;
    for i in 0..k {
        let mut s = d[i] - o[i];
        for (j, &zj) in z[..i].iter().enumerate() {
            s -= entry(i, j) * zj;
        }
        let lii = entry(i, i);
        z[i] = s / lii;
        log_det += lii.ln().to_f64();
    }
    let quad: f64 = z[..k].iter().map(|v| v.to_f64() * v.to_f64()).sum();
    if let Some(g) = g {
        // w = L^-T z = Sigma^-1 r by back substitution.
        let mut w = [T::ZERO; MAX_CHOLESKY_DIM];
        for i in (0..k).rev() {
            let mut s = z[i];
            for (j, &wj) in w[..k].iter().enumerate().skip(i + 1) {
                s -= entry(j, i) * wj;
            }
            w[i] = s / entry(i, i);
        }
        for i in 0..k {
            g[i] = -w[i] * scale;
            for (j, &zj) in z[..=i].iter().enumerate() {
                // d loss / d L_ij = -w_i z_j (+ 1 / L_ii on the diagonal).
                let mut dl = -w[i] * zj;
                let idx = packed_index(i, j);
                if i == j {
                    dl = (dl + T::ONE / entry(i, i)) * sigmoid(raw[idx]);
                }
                g[k + idx] = dl * scale;
            }
        }
    }
    0.5 * quad + log_det
}

/// Writes `softmax(logits)` into `out`, stably (shifting by the maximum logit).
pub fn softmax<T: Scalar>(logits: &[T], out: &mut [T]) {
    let max = logits.iter().fold(logits[0], |m, &v| m.max(v));
    let mut sum = T::ZERO;
    for (p, &v) in out.iter_mut().zip(logits) {
        *p = (v - max).exp();
        sum += *p;
    }
    for p in out.iter_mut() {
        *p /= sum;
    }
}

fn softmax_row<T: Scalar>(o: &[T], d: &[T], scale: T, g: Option<&mut [T]>) -> f64 {
    let max = o.iter().fold(o[0], |m, &v| m.max(v));
    let sum_exp: f64 = o.iter().map(|&v| (v - max).exp().to_f64()).sum();
    let log_norm = max.to_f64() + sum_exp.ln();
    let mut loss = 0.0;
    let mut mass = T::ZERO;
    for (&oi, &di) in o.iter().zip(d) {
        loss -= di.to_f64() * (oi.to_f64() - log_norm);
        mass += di;
    }
    if let Some(g) = g {
        for ((gi, &oi), &di) in g.iter_mut().zip(o).zip(d) {
            let p = T::from_f64((oi.to_f64() - log_norm).exp());
            *gi = (p * mass - di) * scale;
        }
    }
    loss
}
