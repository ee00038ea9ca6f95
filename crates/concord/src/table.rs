//! Datasets from in-memory columns, built the way a file is read: so a DataFrame and the
//! file it came from give the same dataset, and the same results.

use concord_data::io::steps_within;
use concord_data::{ActionDim, ActionSpace, Dataset, Inference, Matrix};

use crate::Error;

/// A dataset's columns as a caller holds them (a DataFrame, a dict of arrays).
#[derive(Clone, Debug)]
pub struct Table {
    /// `rows x states`, row-major.
    pub states: Matrix,
    /// `rows x actions`, row-major.
    pub actions: Matrix,
    /// One name per state column.
    pub state_names: Vec<String>,
    /// One name per action column.
    pub action_names: Vec<String>,
    /// Trajectory (episode) id per row; `None`: one trajectory.
    pub trajectory: Option<Vec<u32>>,
    /// Step per row; `None`: each row's position within its trajectory.
    pub step: Option<Vec<u32>>,
    /// Group (task) id per row; `None`: one group. Rows of different groups never
    /// conflict.
    pub group: Option<Vec<u32>>,
    /// Action kinds fixed by the caller, by column name; the others are inferred as a
    /// file's are (a column of at most 5 values, each on at least 4 rows on average, is
    /// discrete; else continuous on the data's range).
    pub action_dims: Vec<(String, ActionDim)>,
}

impl Table {
    /// The dataset, validated (finite values, unique names, levels); row ids are the row
    /// positions `0..rows`. An action space given for a column the table lacks is an error.
    pub fn into_dataset(self) -> Result<Dataset, Error> {
        if let Some((name, _)) = self
            .action_dims
            .iter()
            .find(|(n, _)| !self.action_names.contains(n))
        {
            return Err(Error::Data(concord_data::DataError::Shape(format!(
                "an action kind for '{name}', which is not an action column (actions: {})",
                self.action_names.join(", ")
            ))));
        }
        let trajectory = self
            .trajectory
            .unwrap_or_else(|| vec![0; self.states.rows()]);
        let step = self.step.unwrap_or_else(|| steps_within(&trajectory));
        let group = self.group.unwrap_or_else(|| vec![0; trajectory.len()]);
        // Built once without an action space so every value is checked (and named) before
        // the kinds are inferred from it.
        let checked = Dataset::builder(self.states, self.actions)
            .state_names(self.state_names)
            .action_names(self.action_names)
            .trajectory(trajectory)
            .step(step)
            .group(group)
            .build()?;
        let inferred = ActionSpace::infer(checked.actions(), &Inference::default())?;
        let dims = checked
            .action_names()
            .iter()
            .zip(inferred.dims())
            .map(|(name, guess)| {
                self.action_dims
                    .iter()
                    .find(|(n, _)| n == name)
                    .map_or_else(|| guess.clone(), |(_, d)| d.clone())
            })
            .collect();
        Ok(checked
            .to_builder()
            .action_space(ActionSpace::new(dims)?)
            .build()?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(actions: &[[f64; 1]]) -> Table {
        let states: Vec<[f64; 1]> = (0..actions.len()).map(|i| [i as f64]).collect();
        Table {
            states: Matrix::from_rows(&states).unwrap(),
            actions: Matrix::from_rows(actions).unwrap(),
            state_names: vec!["x".into()],
            action_names: vec!["a".into()],
            trajectory: Some((0..actions.len()).map(|i| u32::from(i % 2 == 1)).collect()),
            step: None,
            group: None,
            action_dims: Vec::new(),
        }
    }

    #[test]
    fn kinds_are_inferred_as_for_files_and_steps_count_within_trajectories() {
        let levels: Vec<[f64; 1]> = (0..12).map(|i| [f64::from(i % 3) - 1.0]).collect();
        let data = table(&levels).into_dataset().unwrap();
        assert!(data.action_space().dims()[0].is_discrete());
        assert_eq!(&data.step()[..4], &[0, 0, 1, 1]);
        assert_eq!(data.original_row(), (0..12).collect::<Vec<_>>());
    }

    #[test]
    fn a_nan_names_its_row_and_column_and_a_stray_kind_is_refused() {
        let err = table(&[[0.0], [f64::NAN], [1.0]])
            .into_dataset()
            .unwrap_err();
        assert!(err.is_input());
        assert!(
            err.to_string().contains("row 1") && err.to_string().contains("'a'"),
            "{err}"
        );
        let mut stray = table(&[[0.0], [1.0]]);
        stray.action_dims = vec![("b".into(), ActionDim::continuous(-1.0, 1.0).unwrap())];
        assert!(
            stray
                .into_dataset()
                .unwrap_err()
                .to_string()
                .contains("'b'")
        );
    }
}
