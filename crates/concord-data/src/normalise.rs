//! Per-column min-max normalisation to `[0, 1]`.

use serde::{Deserialize, Serialize};

use crate::{DataError, Matrix};

/// Maps each column linearly so that its fitted `[low, high]` becomes `[0, 1]`.
///
/// A constant column (`low == high`) maps to 0, never NaN, and inverts back to `low`.
/// Applied to new data the map is the same affine one, so values outside the fitted range
/// land outside `[0, 1]`; they are not clamped (the conflict engine relies on the map being
/// exactly affine).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normaliser {
    low: Vec<f64>,
    high: Vec<f64>,
}

impl Normaliser {
    /// Fits the per-column minimum and maximum of `data`.
    pub fn fit(data: &Matrix) -> Result<Self, DataError> {
        let mut low = vec![f64::INFINITY; data.cols()];
        let mut high = vec![f64::NEG_INFINITY; data.cols()];
        for row in data.iter_rows() {
            for (j, &v) in row.iter().enumerate() {
                low[j] = low[j].min(v);
                high[j] = high[j].max(v);
            }
        }
        Self::from_bounds(low, high)
    }

    /// A normaliser with given bounds (for example an action space's `[-1, 1]`).
    pub fn from_bounds(low: Vec<f64>, high: Vec<f64>) -> Result<Self, DataError> {
        if low.len() != high.len() {
            return Err(DataError::Shape(format!(
                "{} lower bounds for {} upper bounds",
                low.len(),
                high.len()
            )));
        }
        for (j, (l, h)) in low.iter().zip(&high).enumerate() {
            if !(l.is_finite() && h.is_finite() && l <= h && (h - l).is_finite()) {
                return Err(DataError::Shape(format!(
                    "column {j}: bounds [{l}, {h}] must be finite, ordered, with a finite width"
                )));
            }
        }
        Ok(Self { low, high })
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.low.len()
    }

    /// Per-column lower bounds (map to 0).
    pub fn low(&self) -> &[f64] {
        &self.low
    }

    /// Per-column upper bounds (map to 1).
    pub fn high(&self) -> &[f64] {
        &self.high
    }

    /// Normalises one value of column `j`.
    pub fn forward(&self, j: usize, x: f64) -> f64 {
        let width = self.high[j] - self.low[j];
        if width > 0.0 {
            (x - self.low[j]) / width
        } else {
            0.0
        }
    }

    /// Undoes [`Normaliser::forward`] for column `j`.
    pub fn inverse(&self, j: usize, x: f64) -> f64 {
        self.low[j] + x * (self.high[j] - self.low[j])
    }

    /// Normalises every column of `data`.
    pub fn apply(&self, data: &Matrix) -> Result<Matrix, DataError> {
        self.map(data, Self::forward)
    }

    /// Maps normalised data back to the original units.
    pub fn invert(&self, data: &Matrix) -> Result<Matrix, DataError> {
        self.map(data, Self::inverse)
    }

    fn map(&self, data: &Matrix, f: fn(&Self, usize, f64) -> f64) -> Result<Matrix, DataError> {
        if data.cols() != self.cols() {
            return Err(DataError::Shape(format!(
                "normaliser fitted on {} columns applied to {}",
                self.cols(),
                data.cols()
            )));
        }
        let mut out = data.clone();
        for row in out.as_mut_slice().chunks_exact_mut(self.cols().max(1)) {
            for (j, v) in row.iter_mut().enumerate() {
                *v = f(self, j, *v);
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_column_maps_to_zero_and_back() {
        let m = Matrix::from_rows(&[[3.0, 0.0], [3.0, 2.0], [3.0, 1.0]]).unwrap();
        let n = Normaliser::fit(&m).unwrap();
        let z = n.apply(&m).unwrap();
        assert_eq!(z.as_slice(), &[0.0, 0.0, 0.0, 1.0, 0.0, 0.5]);
        assert_eq!(n.invert(&z).unwrap(), m);
    }

    #[test]
    fn mismatched_columns_and_overflowing_ranges_are_errors() {
        let n = Normaliser::fit(&Matrix::from_rows(&[[0.0], [1.0]]).unwrap()).unwrap();
        assert!(n.apply(&Matrix::zeros(2, 2)).is_err());
        assert!(Normaliser::from_bounds(vec![-f64::MAX], vec![f64::MAX]).is_err());
        assert!(Normaliser::from_bounds(vec![1.0], vec![0.0]).is_err());
    }
}
