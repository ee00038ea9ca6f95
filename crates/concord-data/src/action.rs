//! Action spaces: one [`ActionDim`] per action column.

use serde::{Deserialize, Serialize};

use crate::{DataError, Matrix};

/// The kind and range of one action dimension.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum ActionDim {
    /// Any real value in `[low, high]`.
    Continuous {
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// One of a finite, sorted set of values (for example `{-1, 0, 1}`).
    Discrete {
        /// The allowed values, sorted ascending, without repeats.
        levels: Vec<f64>,
    },
}

impl ActionDim {
    /// A discrete dimension; `levels` are sorted and de-duplicated here.
    pub fn discrete(levels: impl IntoIterator<Item = f64>) -> Result<Self, DataError> {
        let mut levels: Vec<f64> = levels.into_iter().collect();
        if levels.is_empty() || levels.iter().any(|v| !v.is_finite()) {
            return Err(DataError::Shape(
                "a discrete action dimension needs at least one finite level".into(),
            ));
        }
        levels.sort_by(f64::total_cmp);
        levels.dedup();
        Ok(ActionDim::Discrete { levels })
    }

    /// A continuous dimension on `[low, high]`.
    pub fn continuous(low: f64, high: f64) -> Result<Self, DataError> {
        if !(low.is_finite() && high.is_finite() && low <= high) {
            return Err(DataError::Shape(format!(
                "continuous action bounds [{}, {}] must be finite with low <= high",
                crate::show_number(low),
                crate::show_number(high)
            )));
        }
        Ok(ActionDim::Continuous { low, high })
    }

    /// The smallest and largest value this dimension allows.
    pub fn bounds(&self) -> (f64, f64) {
        match self {
            ActionDim::Continuous { low, high } => (*low, *high),
            // A Discrete is only built with at least one level (see `discrete`, and
            // `ActionSpace::validate` for deserialised values).
            ActionDim::Discrete { levels } => (levels[0], levels[levels.len() - 1]),
        }
    }

    /// Whether `value` is allowed: a level of a discrete dimension, or any finite value of a
    /// continuous one (continuous bounds describe the range, they are not a hard limit).
    pub fn admits(&self, value: f64) -> bool {
        match self {
            ActionDim::Continuous { .. } => value.is_finite(),
            ActionDim::Discrete { levels } => levels.contains(&value),
        }
    }

    /// `true` for a discrete dimension.
    pub fn is_discrete(&self) -> bool {
        matches!(self, ActionDim::Discrete { .. })
    }
}

/// How [`ActionSpace::infer`] decides between discrete and continuous.
#[derive(Clone, Debug, PartialEq)]
pub struct Inference {
    /// A column with at most this many distinct values is discrete...
    pub max_levels: usize,
    /// ...provided each level occurs, on average, at least this many times (so that a short
    /// continuous column is not mistaken for a discrete one).
    pub min_rows_per_level: usize,
}

impl Default for Inference {
    fn default() -> Self {
        Self {
            max_levels: 5,
            min_rows_per_level: 4,
        }
    }
}

/// One [`ActionDim`] per action column.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct ActionSpace {
    dims: Vec<ActionDim>,
}

impl ActionSpace {
    /// An action space with the given dimensions.
    pub fn new(dims: Vec<ActionDim>) -> Result<Self, DataError> {
        let space = Self { dims };
        space.validate()?;
        Ok(space)
    }

    /// `k` continuous dimensions on `[low, high]` each (the environments' `[-1, 1]`).
    pub fn uniform_continuous(k: usize, low: f64, high: f64) -> Result<Self, DataError> {
        Self::new(vec![ActionDim::continuous(low, high)?; k])
    }

    /// Infers each column's kind from the data: few distinct values make a discrete
    /// dimension with those levels, anything else is continuous on the column's range.
    pub fn infer(actions: &Matrix, rule: &Inference) -> Result<Self, DataError> {
        let dims = (0..actions.cols())
            .map(|j| infer_dim(actions.column(j), actions.rows(), rule))
            .collect::<Result<_, _>>()?;
        Self::new(dims)
    }

    /// Every column continuous on its own `[min, max]`.
    pub fn continuous_ranges(actions: &Matrix) -> Result<Self, DataError> {
        let dims = (0..actions.cols())
            .map(|j| {
                let (low, high) = actions
                    .column(j)
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                        (l.min(v), h.max(v))
                    });
                ActionDim::continuous(low, high)
            })
            .collect::<Result<_, _>>()?;
        Self::new(dims)
    }

    /// The dimensions, in column order.
    pub fn dims(&self) -> &[ActionDim] {
        &self.dims
    }

    /// Number of dimensions.
    pub fn len(&self) -> usize {
        self.dims.len()
    }

    /// `true` when there are no dimensions.
    pub fn is_empty(&self) -> bool {
        self.dims.is_empty()
    }

    /// Replaces dimension `k`.
    pub fn set(&mut self, k: usize, dim: ActionDim) -> Result<(), DataError> {
        let slot = self
            .dims
            .get_mut(k)
            .ok_or_else(|| DataError::Shape(format!("action dimension {k} does not exist")))?;
        *slot = dim;
        self.validate()
    }

    /// Checks invariants a deserialised space may break: discrete levels non-empty, finite,
    /// sorted and unique; continuous bounds finite and ordered.
    pub fn validate(&self) -> Result<(), DataError> {
        for (k, dim) in self.dims.iter().enumerate() {
            let ok = match dim {
                ActionDim::Continuous { low, high } => {
                    low.is_finite() && high.is_finite() && low <= high
                }
                ActionDim::Discrete { levels } => {
                    !levels.is_empty()
                        && levels.iter().all(|v| v.is_finite())
                        && levels.windows(2).all(|w| w[0] < w[1])
                }
            };
            if !ok {
                let show = |values: &[f64]| {
                    let shown: Vec<String> =
                        values.iter().map(|&v| crate::show_number(v)).collect();
                    shown.join(", ")
                };
                return Err(DataError::Shape(match dim {
                    ActionDim::Continuous { low, high } => format!(
                        "action dimension {k}: continuous bounds [{}]: expected finite \
                         numbers with low <= high",
                        show(&[*low, *high])
                    ),
                    ActionDim::Discrete { levels } => format!(
                        "action dimension {k}: discrete levels [{}]: expected at least one, \
                         finite, sorted and unique",
                        show(levels)
                    ),
                }));
            }
        }
        Ok(())
    }
}

fn infer_dim(
    column: impl Iterator<Item = f64>,
    rows: usize,
    rule: &Inference,
) -> Result<ActionDim, DataError> {
    let mut levels: Vec<f64> = Vec::new();
    let (mut low, mut high) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut few = true;
    for v in column {
        low = low.min(v);
        high = high.max(v);
        if few && !levels.contains(&v) {
            levels.push(v);
            few = levels.len() <= rule.max_levels;
        }
    }
    if rows == 0 {
        return Err(DataError::Shape(
            "cannot infer an action space from zero rows".into(),
        ));
    }
    if few && levels.len() > 1 && rows >= levels.len() * rule.min_rows_per_level {
        ActionDim::discrete(levels)
    } else {
        ActionDim::continuous(low, high)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn column(values: &[f64]) -> Matrix {
        Matrix::new(values.len(), 1, values.to_vec()).unwrap()
    }

    #[test]
    fn few_repeated_values_are_discrete() {
        let m = column(&[
            1.0, -1.0, 0.0, 1.0, 1.0, -1.0, 0.0, 0.0, 1.0, -1.0, 0.0, 1.0,
        ]);
        let space = ActionSpace::infer(&m, &Inference::default()).unwrap();
        assert_eq!(
            space.dims(),
            &[ActionDim::Discrete {
                levels: vec![-1.0, 0.0, 1.0]
            }]
        );
    }

    #[test]
    fn many_values_or_too_few_rows_are_continuous() {
        let many: Vec<f64> = (0..40).map(|i| f64::from(i) / 10.0).collect();
        let space = ActionSpace::infer(&column(&many), &Inference::default()).unwrap();
        assert_eq!(
            space.dims(),
            &[ActionDim::Continuous {
                low: 0.0,
                high: 3.9
            }]
        );
        let short = ActionSpace::infer(&column(&[0.5, 1.0, 0.5]), &Inference::default()).unwrap();
        assert!(!short.dims()[0].is_discrete());
    }

    #[test]
    fn invalid_dimensions_are_rejected() {
        assert!(ActionDim::continuous(1.0, 0.0).is_err());
        assert!(ActionDim::discrete([]).is_err());
        assert!(ActionDim::discrete([f64::NAN]).is_err());
        let bad = ActionSpace {
            dims: vec![ActionDim::Discrete {
                levels: vec![1.0, 0.0],
            }],
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn discrete_levels_are_sorted_and_unique() {
        let d = ActionDim::discrete([1.0, -1.0, 1.0, 0.0]).unwrap();
        assert_eq!(d.bounds(), (-1.0, 1.0));
        assert!(d.admits(0.0) && !d.admits(0.5));
    }
}
