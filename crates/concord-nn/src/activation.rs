//! Element-wise activation functions and their derivatives.

use serde::{Deserialize, Serialize};

use crate::Scalar;

/// Slope of [`Activation::LeakyRelu`] for negative inputs (PyTorch's default).
pub const LEAKY_SLOPE: f64 = 0.01;

/// Calls `$run` with a constant activation in each arm, so that the inlined per-element
/// `apply`/`derivative` match folds away and each loop vectorises (a match per element
/// measured 2-3x slower in the forward pass).
macro_rules! dispatch {
    ($act:expr, $run:ident, $($arg:expr),*) => {
        match $act {
            Activation::Identity => $run(Activation::Identity, $($arg),*),
            Activation::Relu => $run(Activation::Relu, $($arg),*),
            Activation::LeakyRelu => $run(Activation::LeakyRelu, $($arg),*),
            Activation::Tanh => $run(Activation::Tanh, $($arg),*),
            Activation::Sigmoid => $run(Activation::Sigmoid, $($arg),*),
            Activation::Softplus => $run(Activation::Softplus, $($arg),*),
        }
    };
}

/// The non-linearity applied to a dense layer's output.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// `z` (output layers).
    Identity,
    /// `max(z, 0)`.
    Relu,
    /// `z` for `z > 0`, else `0.01 z`.
    LeakyRelu,
    /// `tanh z`.
    Tanh,
    /// `1 / (1 + e^-z)`.
    Sigmoid,
    /// `ln(1 + e^z)`.
    Softplus,
}

impl Activation {
    /// Every activation, for tests and documentation.
    pub const ALL: [Activation; 6] = [
        Activation::Identity,
        Activation::Relu,
        Activation::LeakyRelu,
        Activation::Tanh,
        Activation::Sigmoid,
        Activation::Softplus,
    ];

    /// The activation of one pre-activation value.
    pub fn apply<T: Scalar>(self, z: T) -> T {
        match self {
            Activation::Identity => z,
            Activation::Relu => z.max(T::ZERO),
            Activation::LeakyRelu => {
                if z > T::ZERO {
                    z
                } else {
                    z * T::from_f64(LEAKY_SLOPE)
                }
            }
            Activation::Tanh => z.tanh(),
            Activation::Sigmoid => sigmoid(z),
            Activation::Softplus => softplus(z),
        }
    }

    /// `d a / d z` at pre-activation `z`, given the activation `a = apply(z)` (which makes
    /// tanh and sigmoid cheap).
    pub fn derivative<T: Scalar>(self, z: T, a: T) -> T {
        match self {
            Activation::Identity => T::ONE,
            Activation::Relu => {
                if z > T::ZERO {
                    T::ONE
                } else {
                    T::ZERO
                }
            }
            Activation::LeakyRelu => {
                if z > T::ZERO {
                    T::ONE
                } else {
                    T::from_f64(LEAKY_SLOPE)
                }
            }
            Activation::Tanh => T::ONE - a * a,
            Activation::Sigmoid => a * (T::ONE - a),
            Activation::Softplus => sigmoid(z),
        }
    }

    /// `a = apply(z)` over a slice.
    pub(crate) fn apply_slice<T: Scalar>(self, z: &[T], a: &mut [T]) {
        #[inline(always)]
        fn run<T: Scalar>(act: Activation, z: &[T], a: &mut [T]) {
            for (a, &z) in a.iter_mut().zip(z) {
                *a = act.apply(z);
            }
        }
        dispatch!(self, run, z, a);
    }

    /// `g *= derivative(z, a)` over slices: turns the gradient with respect to the
    /// activation into the gradient with respect to the pre-activation.
    pub(crate) fn backprop_slice<T: Scalar>(self, z: &[T], a: &[T], g: &mut [T]) {
        #[inline(always)]
        fn run<T: Scalar>(act: Activation, (z, a): (&[T], &[T]), g: &mut [T]) {
            for ((g, &z), &a) in g.iter_mut().zip(z).zip(a) {
                *g *= act.derivative(z, a);
            }
        }
        if self != Activation::Identity {
            dispatch!(self, run, (z, a), g);
        }
    }
}

/// The logistic function, evaluated without overflow for large `|z|`.
pub fn sigmoid<T: Scalar>(z: T) -> T {
    if z >= T::ZERO {
        T::ONE / (T::ONE + (-z).exp())
    } else {
        let e = z.exp();
        e / (T::ONE + e)
    }
}

/// `ln(1 + e^z)`, evaluated as `max(z, 0) + ln(1 + e^-|z|)` so it neither overflows nor
/// loses the small values far below zero.
pub fn softplus<T: Scalar>(z: T) -> T {
    z.max(T::ZERO) + (-z.abs()).exp().ln_1p()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_central_differences() {
        let h = 1e-6;
        for act in Activation::ALL {
            // Points away from the kinks of relu and leaky relu at 0.
            for z in [-3.1, -0.7, -0.05, 0.04, 0.9, 2.5, 30.0, -30.0] {
                let fd = (act.apply(z + h) - act.apply(z - h)) / (2.0 * h);
                let d = act.derivative(z, act.apply(z));
                assert!((fd - d).abs() < 1e-8, "{act:?} at {z}: {d} vs {fd}");
            }
        }
    }

    #[test]
    fn extreme_inputs_stay_finite() {
        for act in Activation::ALL {
            for z in [-1e30f32, -800.0, 800.0, 1e30] {
                let a = act.apply(z);
                assert!(a.is_finite(), "{act:?}({z}) = {a}");
                assert!(act.derivative(z, a).is_finite());
            }
        }
        assert_eq!(softplus(-800.0f64), 0.0);
        assert_eq!(softplus(800.0f64), 800.0);
        assert!((softplus(0.0f64) - 2f64.ln()).abs() < 1e-15);
    }
}
