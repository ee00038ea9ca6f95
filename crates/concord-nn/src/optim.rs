//! Gradient-descent optimisers.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::{NnError, Scalar};

/// An optimiser and its hyper-parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Optimiser {
    /// Adam (Kingma & Ba 2014) with PyTorch's bias correction.
    Adam {
        /// Step size.
        learning_rate: f64,
        /// Decay of the first-moment estimate.
        beta1: f64,
        /// Decay of the second-moment estimate.
        beta2: f64,
        /// Added to the root of the second moment.
        epsilon: f64,
    },
    /// Stochastic gradient descent, with optional (PyTorch-style) momentum.
    Sgd {
        /// Step size.
        learning_rate: f64,
        /// Momentum coefficient; 0 for plain SGD.
        momentum: f64,
    },
}

impl Default for Optimiser {
    /// Adam with the usual `1e-3, 0.9, 0.999, 1e-8`.
    fn default() -> Self {
        Self::adam(1e-3)
    }
}

impl Optimiser {
    /// Adam with learning rate `learning_rate` and the usual betas and epsilon.
    pub fn adam(learning_rate: f64) -> Self {
        Optimiser::Adam {
            learning_rate,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
        }
    }

    /// Checks that the hyper-parameters are in range.
    pub fn validate(&self) -> Result<(), NnError> {
        let ok = match *self {
            Optimiser::Adam {
                learning_rate,
                beta1,
                beta2,
                epsilon,
            } => {
                learning_rate > 0.0
                    && learning_rate.is_finite()
                    && (0.0..1.0).contains(&beta1)
                    && (0.0..1.0).contains(&beta2)
                    && epsilon > 0.0
            }
            Optimiser::Sgd {
                learning_rate,
                momentum,
            } => learning_rate > 0.0 && learning_rate.is_finite() && (0.0..1.0).contains(&momentum),
        };
        if ok {
            Ok(())
        } else {
            Err(NnError::Config(format!("{self:?} is out of range")))
        }
    }
}

/// The running state of an optimiser over a flat parameter vector: Adam's moments (or
/// SGD's velocity in `first`) and the step count.
#[derive(Clone, Debug, PartialEq)]
pub struct OptimiserState<T = f32> {
    first: Vec<T>,
    second: Vec<T>,
    steps: u64,
}

impl<T: Scalar> OptimiserState<T> {
    /// A fresh state for `len` parameters.
    pub fn new(len: usize) -> Self {
        Self {
            first: vec![T::ZERO; len],
            second: vec![T::ZERO; len],
            steps: 0,
        }
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// One update of the parameters in `ranges` (the trainable ones) from `grads`.
    /// Panics if `params` or `grads` are shorter than the state.
    pub fn update(
        &mut self,
        optimiser: &Optimiser,
        params: &mut [T],
        grads: &[T],
        ranges: &[Range<usize>],
    ) {
        self.steps += 1;
        match *optimiser {
            Optimiser::Adam {
                learning_rate,
                beta1,
                beta2,
                epsilon,
            } => {
                let t = self.steps as f64;
                // As PyTorch: step = lr / (1 - b1^t), denom = sqrt(v) / sqrt(1 - b2^t) + eps.
                let step = T::from_f64(learning_rate / (1.0 - beta1.powf(t)));
                let root_correction = T::from_f64((1.0 - beta2.powf(t)).sqrt());
                let (b1, b2, eps) = (T::from_f64(beta1), T::from_f64(beta2), T::from_f64(epsilon));
                // Zipped slices, not indices: no bounds checks, so the loop vectorises.
                for range in ranges {
                    let r = range.clone();
                    let moments = self.first[r.clone()]
                        .iter_mut()
                        .zip(&mut self.second[r.clone()]);
                    for ((p, &g), (m, v)) in
                        params[r.clone()].iter_mut().zip(&grads[r]).zip(moments)
                    {
                        *m = b1 * *m + (T::ONE - b1) * g;
                        *v = b2 * *v + (T::ONE - b2) * g * g;
                        *p -= step * *m / (v.sqrt() / root_correction + eps);
                    }
                }
            }
            Optimiser::Sgd {
                learning_rate,
                momentum,
            } => {
                let (lr, mu) = (T::from_f64(learning_rate), T::from_f64(momentum));
                for range in ranges {
                    let r = range.clone();
                    for ((p, &g), m) in params[r.clone()]
                        .iter_mut()
                        .zip(&grads[r.clone()])
                        .zip(&mut self.first[r])
                    {
                        *m = mu * *m + g;
                        *p -= lr * *m;
                    }
                }
            }
        }
    }
}
