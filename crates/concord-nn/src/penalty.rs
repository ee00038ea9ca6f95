//! Weight penalties: L2 with a per-layer coefficient, optionally anchored at `theta_0`.

use serde::{Deserialize, Serialize};

use crate::{Network, NnError, Scalar};

/// The penalty `(1/N) sum_l lambda_l ||theta_l - a_l||^2` added to the data loss, with
/// `theta_l` layer `l`'s weights and biases, `N` the number of training rows, and the
/// anchor `a` either zero (plain L2, the thesis' Eq. 2.14 with its diagonal `Gamma`) or a
/// fixed `theta_0` (anchored ensembles, Eq. 2.15).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "T: Scalar")]
pub struct Penalty<T = f32> {
    coefficients: Vec<f64>,
    anchor: Option<Vec<T>>,
}

impl<T: Scalar> Penalty<T> {
    /// Plain L2 with one coefficient per layer (in the network's layer order).
    pub fn l2(coefficients: Vec<f64>) -> Self {
        Self {
            coefficients,
            anchor: None,
        }
    }

    /// L2 towards `anchor` (a full parameter vector) with one coefficient per layer.
    pub fn anchored(coefficients: Vec<f64>, anchor: Vec<T>) -> Self {
        Self {
            coefficients,
            anchor: Some(anchor),
        }
    }

    /// The per-layer coefficients `lambda_l`.
    pub fn coefficients(&self) -> &[f64] {
        &self.coefficients
    }

    /// The anchor `theta_0`, if any.
    pub fn anchor(&self) -> Option<&[T]> {
        self.anchor.as_deref()
    }

    /// Checks that the penalty fits `net`.
    pub fn check(&self, net: &Network<T>) -> Result<(), NnError> {
        if self.coefficients.len() != net.layer_count() {
            return Err(NnError::Shape(format!(
                "{} penalty coefficients for {} layers",
                self.coefficients.len(),
                net.layer_count()
            )));
        }
        if let Some(c) = self
            .coefficients
            .iter()
            .find(|c| !(c.is_finite() && **c >= 0.0))
        {
            return Err(NnError::Config(format!(
                "penalty coefficient {c} must be finite and non-negative"
            )));
        }
        if let Some(a) = &self.anchor
            && a.len() != net.params().len()
        {
            return Err(NnError::Shape(format!(
                "anchor has {} values for {} parameters",
                a.len(),
                net.params().len()
            )));
        }
        Ok(())
    }

    /// The penalty's value and its gradient for `net` trained on `n` rows.
    pub fn value_and_gradient(&self, net: &Network<T>, n: usize) -> Result<(f64, Vec<T>), NnError> {
        self.check(net)?;
        let mut grads = vec![T::ZERO; net.params().len()];
        let all = vec![true; net.layer_count()];
        let value = self.accumulate(net, n, &all, &mut grads);
        Ok((value, grads))
    }

    /// Adds the penalty's gradient to `grads` for the layers marked `trainable`, and
    /// returns the penalty's value over all layers.
    pub(crate) fn accumulate(
        &self,
        net: &Network<T>,
        n: usize,
        trainable: &[bool],
        grads: &mut [T],
    ) -> f64 {
        let inv_n = 1.0 / n.max(1) as f64;
        let params = net.params();
        let mut value = 0.0;
        for (l, (range, _)) in net.layer_params().enumerate() {
            let lambda = self.coefficients[l] * inv_n;
            if lambda == 0.0 {
                continue;
            }
            let two_lambda = T::from_f64(2.0 * lambda);
            let mut sum = 0.0;
            for i in range {
                let a = self.anchor.as_ref().map_or(T::ZERO, |a| a[i]);
                let d = params[i] - a;
                sum += d.to_f64() * d.to_f64();
                if trainable[l] {
                    grads[i] += two_lambda * d;
                }
            }
            value += lambda * sum;
        }
        value
    }
}
