//! Row-major training data in the network's scalar type.

use concord_data::Matrix;
use serde::{Deserialize, Serialize};

use crate::{NnError, Scalar};

/// A dense row-major `rows x cols` table of scalars: inputs, targets or outputs of a
/// network. [`Table::from_matrix`] and [`Table::to_matrix`] convert from and to the `f64`
/// [`Matrix`] the rest of Concord uses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "T: Scalar")]
pub struct Table<T = f32> {
    rows: usize,
    cols: usize,
    data: Vec<T>,
}

impl<T: Scalar> Table<T> {
    /// Wraps row-major `data`; its length must be `rows * cols`.
    pub fn new(rows: usize, cols: usize, data: Vec<T>) -> Result<Self, NnError> {
        if rows.checked_mul(cols) != Some(data.len()) {
            return Err(NnError::Shape(format!(
                "a {rows} x {cols} table needs {} values, got {}",
                rows.saturating_mul(cols),
                data.len()
            )));
        }
        Ok(Self { rows, cols, data })
    }

    /// A table of zeros.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            data: vec![T::ZERO; rows * cols],
        }
    }

    /// Rounds an `f64` matrix to this scalar type.
    pub fn from_matrix(m: &Matrix) -> Self {
        Self {
            rows: m.rows(),
            cols: m.cols(),
            data: m.as_slice().iter().map(|&v| T::from_f64(v)).collect(),
        }
    }

    /// Widens to an `f64` matrix.
    pub fn to_matrix(&self) -> Matrix {
        let data = self.data.iter().map(|v| v.to_f64()).collect();
        // `data` has rows * cols values by this type's invariant.
        Matrix::new(self.rows, self.cols, data).expect("table shape is consistent")
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// All values, row after row.
    pub fn as_slice(&self) -> &[T] {
        &self.data
    }

    /// All values, mutably.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// Row `i`. Panics if `i >= rows()`, like slice indexing.
    pub fn row(&self, i: usize) -> &[T] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    /// The first `(row, column)` holding NaN or an infinity, if any.
    pub fn first_non_finite(&self) -> Option<(usize, usize)> {
        let pos = self.data.iter().position(|v| !v.is_finite())?;
        Some((pos / self.cols.max(1), pos % self.cols.max(1)))
    }
}
