//! Per-column standardisation, so estimators take raw data and train on unit-scale values.

use concord_data::Matrix;
use concord_nn::Table;
use serde::{Deserialize, Serialize};

use crate::UncertaintyError;

/// Maps each column to zero mean and unit (population) standard deviation; a constant
/// column keeps scale 1. Fitted once per full fit and kept for warm starts, so the
/// network's weights stay valid when new rows arrive.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Standardiser {
    mean: Vec<f64>,
    scale: Vec<f64>,
}

impl Standardiser {
    /// Fits column means and standard deviations.
    pub fn fit(m: &Matrix) -> Self {
        let n = m.rows().max(1) as f64;
        let (mean, scale) = (0..m.cols())
            .map(|j| {
                let mean = m.column(j).sum::<f64>() / n;
                let var = m.column(j).map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
                let sd = var.sqrt();
                // Relative threshold: a column whose spread is rounding noise is constant.
                let scale = if sd > 1e-12 * mean.abs().max(1.0) {
                    sd
                } else {
                    1.0
                };
                (mean, scale)
            })
            .unzip();
        Self { mean, scale }
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.mean.len()
    }

    /// Column scales (standard deviations).
    pub fn scale(&self) -> &[f64] {
        &self.scale
    }

    /// The standardised matrix, as the networks' `f32` table.
    pub fn apply(&self, m: &Matrix) -> Table<f32> {
        let cols = self.cols().max(1);
        let data = m
            .as_slice()
            .iter()
            .enumerate()
            .map(|(i, &v)| ((v - self.mean[i % cols]) / self.scale[i % cols]) as f32)
            .collect();
        // `data` has one value per matrix cell.
        Table::new(m.rows(), m.cols(), data).expect("same shape as the matrix")
    }

    /// Maps a standardised value of column `j` back to original units.
    pub fn unscale(&self, j: usize, v: f64) -> f64 {
        self.mean[j] + v * self.scale[j]
    }
}

/// Checks a training pair and reports the first problem with its row and column.
pub(crate) fn check_pair(x: &Matrix, y: &Matrix) -> Result<(), UncertaintyError> {
    if x.rows() != y.rows() {
        return Err(UncertaintyError::Shape(format!(
            "{} input rows but {} target rows",
            x.rows(),
            y.rows()
        )));
    }
    if x.rows() == 0 || x.cols() == 0 || y.cols() == 0 {
        return Err(UncertaintyError::Shape(format!(
            "need at least one row, input column and target column (got {} x {} and {} x {})",
            x.rows(),
            x.cols(),
            y.rows(),
            y.cols()
        )));
    }
    check_finite(x, "inputs")?;
    check_finite(y, "targets")
}

pub(crate) fn check_finite(m: &Matrix, matrix: &'static str) -> Result<(), UncertaintyError> {
    match m.first_non_finite() {
        Some((row, col)) => Err(UncertaintyError::NonFinite { matrix, row, col }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standardises_and_unscales() {
        let m = Matrix::from_rows(&[[1.0, 5.0], [3.0, 5.0]]).unwrap();
        let s = Standardiser::fit(&m);
        assert_eq!(s.apply(&m).as_slice(), &[-1.0, 0.0, 1.0, 0.0]);
        assert_eq!(s.unscale(0, 1.0), 3.0);
        assert_eq!(s.unscale(1, 0.0), 5.0);
        assert_eq!(s.scale(), &[1.0, 1.0]);
    }
}
