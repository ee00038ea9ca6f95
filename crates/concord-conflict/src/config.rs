//! What a conflict computation is asked to do: [`ConflictConfig`] and its parts.

use concord_data::{Dataset, Normaliser};
use serde::{Deserialize, Serialize};

use crate::ConflictError;

/// The width `sigma` of the Gaussian state weight `exp(-delta^2 / (2 sigma^2))`, in units
/// of the normalised (RMS) state distance. Always positive and finite.
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd, Serialize, Deserialize)]
#[serde(try_from = "f64", into = "f64")]
pub struct Sigma(f64);

impl Sigma {
    /// The thesis' choice, `0.1`: states closer than about a tenth of each column's range
    /// count as "the same situation".
    pub const DEFAULT: Sigma = Sigma(0.1);

    /// A kernel width; errors unless `sigma` is positive and finite.
    pub fn new(sigma: f64) -> Result<Self, ConflictError> {
        if sigma.is_finite() && sigma > 0.0 {
            Ok(Self(sigma))
        } else {
            Err(ConflictError::InvalidSigma(sigma))
        }
    }

    /// The value.
    pub fn get(self) -> f64 {
        self.0
    }
}

impl Default for Sigma {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// `TryFrom<f64>` through the checking constructor, and back: serde reads and writes these
/// parameters as plain numbers, and rejects invalid ones while reading.
macro_rules! plain_number {
    ($name:ident) => {
        impl TryFrom<f64> for $name {
            type Error = ConflictError;
            fn try_from(value: f64) -> Result<Self, Self::Error> {
                Self::new(value)
            }
        }

        impl From<$name> for f64 {
            fn from(value: $name) -> f64 {
                value.0
            }
        }
    };
}

plain_number!(Sigma);

/// The weight below which pruned mode skips a pair, strictly between 0 and 1.
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd, Serialize, Deserialize)]
#[serde(try_from = "f64", into = "f64")]
pub struct Tolerance(f64);

impl Tolerance {
    /// A tolerance; errors unless `0 < tolerance < 1`.
    pub fn new(tolerance: f64) -> Result<Self, ConflictError> {
        if tolerance > 0.0 && tolerance < 1.0 {
            Ok(Self(tolerance))
        } else {
            Err(ConflictError::InvalidTolerance(tolerance))
        }
    }

    /// The value.
    pub fn get(self) -> f64 {
        self.0
    }
}

plain_number!(Tolerance);

/// How many pairs are evaluated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Every pair: the results are the definition, up to floating-point rounding.
    #[default]
    Exact,
    /// Skip pairs whose state weight is certainly below `tolerance`, found through a
    /// spatial index. Every output then carries a bound on its error (see
    /// [`crate::ErrorBound`]).
    Pruned {
        /// Pairs with weight `exp(-delta^2 / (2 sigma^2)) < tolerance` may be skipped.
        tolerance: Tolerance,
    },
}

/// Where the `[0, 1]` normalisation of states and actions comes from.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Normalisation {
    /// Per-column minimum and maximum of the data itself (the thesis' choice). Makes every
    /// output invariant to a positive affine rescaling of any column, and every conflict a
    /// value in `[0, 1]`.
    #[default]
    FitData,
    /// Fixed bounds chosen by the caller (for example an action space's `[-1, 1]`), so that
    /// conflicts of different datasets are on one scale. Values outside the bounds map
    /// outside `[0, 1]` and conflicts can then exceed 1.
    Fixed {
        /// One column per state column.
        states: Normaliser,
        /// One column per action column.
        actions: Normaliser,
    },
}

impl Normalisation {
    /// Fixed bounds for `data`: its states' own minimum and maximum, and each action
    /// column's action-space bounds, so that a disagreement is measured as a fraction of
    /// the action's range rather than of the values that happen to occur (a forward action
    /// that only varies by noise then does not look as conflicted as a lateral one that
    /// goes from -1 to 1).
    ///
    /// # Errors
    /// [`ConflictError::Data`] when the dataset has no rows or the bounds are not finite.
    pub fn action_space(data: &Dataset) -> Result<Self, ConflictError> {
        let (low, high): (Vec<f64>, Vec<f64>) = data
            .action_space()
            .dims()
            .iter()
            .map(|d| d.bounds())
            .unzip();
        Ok(Self::Fixed {
            states: Normaliser::fit(data.states())?,
            actions: Normaliser::from_bounds(low, high)?,
        })
    }
}

/// Everything a conflict computation can be told. `ConflictConfig::default()` is the
/// thesis' setting: `sigma = 0.1`, per action dimension, exact.
#[derive(Clone, Debug, PartialEq)]
pub struct ConflictConfig {
    /// Width of the state weight.
    pub sigma: Sigma,
    /// How many of the most conflicting pairs to list per dimension (`0`: none).
    pub top_k: usize,
    /// Also compute the joint measure over all action dimensions,
    /// `eps_ij = ||y_i - y_j||_2 / sqrt(K)`.
    pub joint: bool,
    /// Exact or pruned.
    pub mode: Mode,
    /// Where the normalisation bounds come from.
    pub normalisation: Normalisation,
    /// [`crate::conflict_matrix`] refuses to build more entries than this in total
    /// (`rows^2` per dimension). The default, 25 million, is 200 MB.
    pub max_matrix_entries: usize,
}

impl Default for ConflictConfig {
    fn default() -> Self {
        Self {
            sigma: Sigma::DEFAULT,
            top_k: 10,
            joint: false,
            mode: Mode::Exact,
            normalisation: Normalisation::FitData,
            max_matrix_entries: 25_000_000,
        }
    }
}

#[cfg(test)]
mod tests {
    use concord_data::{ActionDim, ActionSpace, Matrix};

    use super::*;

    #[test]
    fn action_space_takes_state_extremes_and_action_bounds() {
        let data = Dataset::builder(
            Matrix::from_rows(&[[0.0, 5.0], [2.0, 1.0]]).unwrap(),
            Matrix::from_rows(&[[0.1], [0.2]]).unwrap(),
        )
        .action_space(
            ActionSpace::new(vec![ActionDim::Continuous {
                low: -1.0,
                high: 1.0,
            }])
            .unwrap(),
        )
        .build()
        .unwrap();
        let Normalisation::Fixed { states, actions } = Normalisation::action_space(&data).unwrap()
        else {
            panic!("action_space gives fixed bounds");
        };
        assert_eq!(
            (states.low(), states.high()),
            (&[0.0, 1.0][..], &[2.0, 5.0][..])
        );
        // The action space's range, not the data's 0.1..0.2.
        assert_eq!((actions.low(), actions.high()), (&[-1.0][..], &[1.0][..]));
    }
}
