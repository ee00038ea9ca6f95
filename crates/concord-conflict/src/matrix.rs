//! The full conflict matrix, on explicit request only.

use concord_data::{Dataset, Matrix};
use rayon::prelude::*;

use crate::layout::{Columns, Normalisers};
use crate::tracker::kernel;
use crate::{ConflictConfig, ConflictError};

/// The `M x M` conflict matrix of one dimension.
#[derive(Clone, Debug, PartialEq)]
pub struct ConflictMatrix {
    /// The action column's name, or `"joint"`.
    pub name: String,
    /// `c_ij`, symmetric with a zero diagonal.
    pub values: Matrix,
}

/// The full conflict matrix of every action dimension (and the joint one, if configured).
///
/// `O(M^2)` memory: refused with [`ConflictError::MatrixTooLarge`] when the matrices would
/// hold more than [`ConflictConfig::max_matrix_entries`] values; rows are computed in
/// place, so the matrices are the peak (5,000 rows, 2 dimensions: 394 MB resident, where a
/// row-major copy made it 785 MB). Every entry is computed
/// with the same arithmetic as [`crate::conflict_report`], so a row's maximum here equals
/// that report's `point_max` bit for bit. Always exact (`mode` is ignored).
///
/// ```
/// use concord_conflict::{ConflictConfig, conflict_matrix};
/// use concord_data::{Dataset, Matrix};
///
/// let data = Dataset::builder(
///     Matrix::from_rows(&[[0.0], [0.01], [1.0]])?,
///     Matrix::from_rows(&[[0.0], [1.0], [1.0]])?,
/// ).build()?;
/// let c = &conflict_matrix(&data, &ConflictConfig::default())?[0].values;
/// assert_eq!(c.get(0, 1), c.get(1, 0));
/// assert!(c.get(0, 1) > 0.99 && c.get(1, 2) < 1e-10 && c.get(2, 2) == 0.0);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn conflict_matrix(
    data: &Dataset,
    config: &ConflictConfig,
) -> Result<Vec<ConflictMatrix>, ConflictError> {
    let rows = data.len();
    let dims = data.action_dim() + usize::from(config.joint);
    let entries = (rows as u128).pow(2) * dims as u128;
    if entries > config.max_matrix_entries as u128 {
        return Err(ConflictError::MatrixTooLarge {
            rows,
            dimensions: dims,
            entries,
            megabytes: entries * 8 / 1_000_000,
            limit: config.max_matrix_entries,
        });
    }
    let norms = Normalisers::for_data(&config.normalisation, data.states(), data.actions())?;
    let columns = Columns::new(data.states(), data.actions(), &norms);
    let index: Vec<usize> = (0..rows).collect();
    let kernel = kernel(&columns, &index, config);
    // Rows are written in place, so the peak is the matrices themselves (the limit), not
    // the matrices plus a row-major copy of them.
    let mut values: Vec<Vec<f64>> = (0..dims).map(|_| vec![0.0; rows * rows]).collect();
    let mut by_row: Vec<Vec<&mut [f64]>> = (0..rows).map(|_| Vec::with_capacity(dims)).collect();
    for matrix in &mut values {
        // `max(1)`: with no rows the buffers are empty and there is nothing to split.
        for (row, slice) in by_row.iter_mut().zip(matrix.chunks_mut(rows.max(1))) {
            row.push(slice);
        }
    }
    by_row
        .into_par_iter()
        .enumerate()
        .for_each(|(i, mut out)| kernel.full_row_into(i, &mut out));
    let names = data
        .action_names()
        .iter()
        .map(String::as_str)
        .chain(["joint"]);
    names
        .zip(values)
        .map(|(name, values)| {
            Ok(ConflictMatrix {
                name: name.to_owned(),
                values: Matrix::new(rows, rows, values)?,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Normalisation, Sigma, Tolerance};
    use concord_data::Normaliser;

    fn data(rows: usize) -> Dataset {
        let states = Matrix::new(rows, 1, (0..rows).map(|i| i as f64).collect()).unwrap();
        let actions = Matrix::new(rows, 2, vec![0.5; 2 * rows]).unwrap();
        Dataset::builder(states, actions).build().unwrap()
    }

    #[test]
    fn refuses_above_the_limit_until_it_is_raised() {
        let config = ConflictConfig {
            joint: true,
            max_matrix_entries: 299,
            ..ConflictConfig::default()
        };
        let err = conflict_matrix(&data(10), &config).unwrap_err();
        assert!(matches!(
            err,
            ConflictError::MatrixTooLarge {
                rows: 10,
                dimensions: 3,
                entries: 300,
                ..
            }
        ));
        assert!(err.to_string().contains("max_matrix_entries"), "{err}");
        let raised = ConflictConfig {
            max_matrix_entries: 300,
            ..config
        };
        let matrices = conflict_matrix(&data(10), &raised).unwrap();
        let names: Vec<_> = matrices.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["action_0", "action_1", "joint"]);
        assert!(
            matrices
                .iter()
                .all(|m| m.values.as_slice().iter().all(|v| *v == 0.0))
        );
    }

    #[test]
    fn parameters_are_checked() {
        for bad in [0.0, -0.1, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                Sigma::new(bad),
                Err(ConflictError::InvalidSigma(_))
            ));
        }
        for bad in [0.0, 1.0, -1e-3, f64::NAN] {
            assert!(matches!(
                Tolerance::new(bad),
                Err(ConflictError::InvalidTolerance(_))
            ));
        }
        assert!(serde_json::from_str::<Sigma>("-1.0").is_err());
        assert_eq!(serde_json::from_str::<Sigma>("0.25").unwrap().get(), 0.25);
        let unit = |cols: usize| Normaliser::from_bounds(vec![0.0; cols], vec![1.0; cols]);
        let fixed = ConflictConfig {
            normalisation: Normalisation::Fixed {
                states: unit(2).unwrap(),
                actions: unit(2).unwrap(),
            },
            ..ConflictConfig::default()
        };
        assert!(matches!(
            conflict_matrix(&data(3), &fixed),
            Err(ConflictError::NormaliserColumns {
                matrix: "states",
                found: 2,
                expected: 1
            })
        ));
    }
}
