//! The [`Dataset`]: states, actions, and where every row came from.

use std::collections::HashSet;

use crate::{ActionSpace, CellProblem, CellRef, DataError, Matrix};

/// A demonstration dataset: `M` state-action pairs with `N` state and `K` action columns.
///
/// Invariants, checked on construction and kept by every method:
/// - `M >= 1`, `N >= 1`, `K >= 1`; states are `M x N`, actions `M x K`;
/// - every value is finite;
/// - column names are non-empty and unique, one per column;
/// - the action space has `K` dimensions and every discrete action is one of its levels;
/// - every row has a trajectory id, a step, a group and an original row index, and no two
///   rows have the same original row index.
///
/// A *group* is a task (LeRobot's `task_index`): demonstrations of different groups answer
/// different questions and should never be compared. Without a group column every row is
/// in group 0. The default resolution and the judge (`concord-options`) never compare rows of
/// different groups; the thesis rule and the Conflict Value Algorithm do.
///
/// Rows keep their input order. `original_row(i)` is the 0-based index of row `i` in the
/// source it was read from, so a correction can always be traced to an input line.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    states: Matrix,
    actions: Matrix,
    trajectory: Vec<u32>,
    step: Vec<u32>,
    group: Vec<u32>,
    original_row: Vec<usize>,
    state_names: Vec<String>,
    action_names: Vec<String>,
    action_space: ActionSpace,
}

/// Builds a [`Dataset`]; everything but states and actions is optional.
///
/// Defaults: one trajectory (id 0), steps and original rows `0..M`, names `state_0..` and
/// `action_0..`, and an action space inferred as continuous on each column's range.
#[derive(Clone, Debug)]
pub struct DatasetBuilder {
    states: Matrix,
    actions: Matrix,
    trajectory: Option<Vec<u32>>,
    step: Option<Vec<u32>>,
    group: Option<Vec<u32>>,
    original_row: Option<Vec<usize>>,
    state_names: Option<Vec<String>>,
    action_names: Option<Vec<String>>,
    action_space: Option<ActionSpace>,
}

impl DatasetBuilder {
    /// Per-row trajectory ids.
    pub fn trajectory(mut self, ids: Vec<u32>) -> Self {
        self.trajectory = Some(ids);
        self
    }

    /// Per-row step indices within the trajectory.
    pub fn step(mut self, steps: Vec<u32>) -> Self {
        self.step = Some(steps);
        self
    }

    /// Per-row group (task) ids.
    pub fn group(mut self, ids: Vec<u32>) -> Self {
        self.group = Some(ids);
        self
    }

    /// Per-row index in the source.
    pub fn original_row(mut self, rows: Vec<usize>) -> Self {
        self.original_row = Some(rows);
        self
    }

    /// State column names.
    pub fn state_names(mut self, names: Vec<String>) -> Self {
        self.state_names = Some(names);
        self
    }

    /// Action column names.
    pub fn action_names(mut self, names: Vec<String>) -> Self {
        self.action_names = Some(names);
        self
    }

    /// The action space (otherwise continuous on each column's range).
    pub fn action_space(mut self, space: ActionSpace) -> Self {
        self.action_space = Some(space);
        self
    }

    /// Validates and builds.
    pub fn build(self) -> Result<Dataset, DataError> {
        let m = self.states.rows();
        let per_row = |what: &str, len: usize| {
            if len == m {
                Ok(())
            } else {
                Err(DataError::Shape(format!(
                    "{what} has {len} entries for {m} rows"
                )))
            }
        };
        if m == 0 {
            return Err(DataError::Shape("a dataset needs at least one row".into()));
        }
        if self.states.cols() == 0 || self.actions.cols() == 0 {
            return Err(DataError::Shape(
                "a dataset needs at least one state and one action column".into(),
            ));
        }
        per_row("actions", self.actions.rows())?;
        let state_names = names_or_default(self.state_names, "state", self.states.cols())?;
        let action_names = names_or_default(self.action_names, "action", self.actions.cols())?;
        check_unique(state_names.iter().chain(&action_names))?;
        for (matrix, data, names) in [
            ("states", &self.states, &state_names),
            ("actions", &self.actions, &action_names),
        ] {
            if let Some((row, column)) = data.first_non_finite() {
                return Err(DataError::Cell {
                    at: CellRef::Memory {
                        matrix,
                        row,
                        column,
                        name: names[column].clone(),
                    },
                    problem: CellProblem::NotFinite(data.get(row, column)),
                });
            }
        }
        let action_space = match self.action_space {
            Some(space) => space,
            None => ActionSpace::continuous_ranges(&self.actions)?,
        };
        action_space.validate()?;
        if action_space.len() != self.actions.cols() {
            return Err(DataError::Shape(format!(
                "the action space has {} dimensions for {} action columns",
                action_space.len(),
                self.actions.cols()
            )));
        }
        check_levels(&self.actions, &action_space, &action_names)?;
        let trajectory = self.trajectory.unwrap_or_else(|| vec![0; m]);
        per_row("trajectory", trajectory.len())?;
        let step = match self.step {
            Some(s) => s,
            None => (0..m).map(index_u32).collect::<Result<_, _>>()?,
        };
        per_row("step", step.len())?;
        let group = self.group.unwrap_or_else(|| vec![0; m]);
        per_row("group", group.len())?;
        let original_row = self.original_row.unwrap_or_else(|| (0..m).collect());
        per_row("original_row", original_row.len())?;
        check_distinct_rows(&original_row, &[])?;
        Ok(Dataset {
            states: self.states,
            actions: self.actions,
            trajectory,
            step,
            group,
            original_row,
            state_names,
            action_names,
            action_space,
        })
    }
}

fn index_u32(i: usize) -> Result<u32, DataError> {
    u32::try_from(i).map_err(|_| DataError::Shape(format!("step {i} does not fit in u32")))
}

fn names_or_default(
    names: Option<Vec<String>>,
    prefix: &str,
    cols: usize,
) -> Result<Vec<String>, DataError> {
    match names {
        Some(names) if names.len() == cols => Ok(names),
        Some(names) => Err(DataError::Shape(format!(
            "{} {prefix} names for {cols} {prefix} columns",
            names.len()
        ))),
        None => Ok((0..cols).map(|j| format!("{prefix}_{j}")).collect()),
    }
}

fn check_unique<'a>(names: impl Iterator<Item = &'a String>) -> Result<(), DataError> {
    let mut seen = HashSet::new();
    for name in names {
        if name.is_empty() {
            return Err(DataError::Shape("a column has an empty name".into()));
        }
        if !seen.insert(name.as_str()) {
            return Err(DataError::Shape(format!(
                "column name {} is used twice",
                crate::excerpt(name)
            )));
        }
    }
    Ok(())
}

/// Original row numbers name source rows, so none may repeat, within `new` or between
/// `new` and `existing` (the rows already in a dataset being appended to).
fn check_distinct_rows(new: &[usize], existing: &[usize]) -> Result<(), DataError> {
    let repeated = |r: usize| {
        DataError::Shape(format!(
            "original_row {r} appears twice; every row must come from a different source row"
        ))
    };
    // Rows read from a file, and appended batches numbered after the existing ones, are
    // increasing: then no set is needed.
    let increasing = new.windows(2).all(|w| w[0] < w[1]);
    let after = match (existing.iter().max(), new.first()) {
        (Some(&last), Some(&first)) => first > last,
        _ => true,
    };
    if increasing && after {
        return Ok(());
    }
    let mut seen: HashSet<usize> = existing.iter().copied().collect();
    for &r in new {
        if !seen.insert(r) {
            return Err(repeated(r));
        }
    }
    Ok(())
}

fn check_levels(actions: &Matrix, space: &ActionSpace, names: &[String]) -> Result<(), DataError> {
    for (column, dim) in space.dims().iter().enumerate() {
        if let crate::ActionDim::Discrete { levels } = dim
            && let Some(row) = actions.column(column).position(|v| !dim.admits(v))
        {
            return Err(DataError::Cell {
                at: CellRef::Memory {
                    matrix: "actions",
                    row,
                    column,
                    name: names[column].clone(),
                },
                problem: CellProblem::NotALevel {
                    value: actions.get(row, column),
                    levels: levels.clone(),
                },
            });
        }
    }
    Ok(())
}

impl Dataset {
    /// Starts building a dataset from its `M x N` states and `M x K` actions.
    pub fn builder(states: Matrix, actions: Matrix) -> DatasetBuilder {
        DatasetBuilder {
            states,
            actions,
            trajectory: None,
            step: None,
            group: None,
            original_row: None,
            state_names: None,
            action_names: None,
            action_space: None,
        }
    }

    /// A new builder holding everything of this dataset, to change a part and rebuild.
    pub fn to_builder(&self) -> DatasetBuilder {
        self.builder_with_actions(self.actions.clone())
    }

    fn builder_with_actions(&self, actions: Matrix) -> DatasetBuilder {
        Dataset::builder(self.states.clone(), actions)
            .trajectory(self.trajectory.clone())
            .step(self.step.clone())
            .group(self.group.clone())
            .original_row(self.original_row.clone())
            .state_names(self.state_names.clone())
            .action_names(self.action_names.clone())
            .action_space(self.action_space.clone())
    }

    /// Number of rows, `M`.
    pub fn len(&self) -> usize {
        self.states.rows()
    }

    /// Always `false`: a dataset has at least one row.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Number of state columns, `N`.
    pub fn state_dim(&self) -> usize {
        self.states.cols()
    }

    /// Number of action columns, `K`.
    pub fn action_dim(&self) -> usize {
        self.actions.cols()
    }

    /// The `M x N` states.
    pub fn states(&self) -> &Matrix {
        &self.states
    }

    /// The `M x K` actions.
    pub fn actions(&self) -> &Matrix {
        &self.actions
    }

    /// Trajectory id of every row.
    pub fn trajectory(&self) -> &[u32] {
        &self.trajectory
    }

    /// Step index (within its trajectory) of every row.
    pub fn step(&self) -> &[u32] {
        &self.step
    }

    /// Group (task) id of every row.
    pub fn group(&self) -> &[u32] {
        &self.group
    }

    /// Index of every row in the source it came from.
    pub fn original_row(&self) -> &[usize] {
        &self.original_row
    }

    /// State column names.
    pub fn state_names(&self) -> &[String] {
        &self.state_names
    }

    /// Action column names.
    pub fn action_names(&self) -> &[String] {
        &self.action_names
    }

    /// One [`crate::ActionDim`] per action column.
    pub fn action_space(&self) -> &ActionSpace {
        &self.action_space
    }

    /// Distinct trajectory ids in order of first appearance.
    pub fn trajectory_ids(&self) -> Vec<u32> {
        let mut seen = HashSet::new();
        self.trajectory
            .iter()
            .copied()
            .filter(|id| seen.insert(*id))
            .collect()
    }

    /// Row indices of each trajectory, in order of first appearance.
    pub fn trajectory_rows(&self) -> Vec<(u32, Vec<usize>)> {
        let ids = self.trajectory_ids();
        let slot: std::collections::HashMap<u32, usize> =
            ids.iter().enumerate().map(|(k, id)| (*id, k)).collect();
        let mut rows: Vec<(u32, Vec<usize>)> = ids.into_iter().map(|id| (id, Vec::new())).collect();
        for (i, id) in self.trajectory.iter().enumerate() {
            rows[slot[id]].1.push(i);
        }
        rows
    }

    /// One dataset per trajectory, in order of first appearance.
    pub fn split_by_trajectory(&self) -> Vec<Dataset> {
        self.trajectory_rows()
            .into_iter()
            // Each index list is non-empty and in range by construction.
            .map(|(_, rows)| self.select_rows_unchecked(&rows))
            .collect()
    }

    /// A dataset of the given rows, in the given order (each row at most once: rows keep
    /// distinct original row numbers).
    pub fn select_rows(&self, rows: &[usize]) -> Result<Dataset, DataError> {
        if rows.is_empty() {
            return Err(DataError::Shape("cannot select zero rows".into()));
        }
        if let Some(&bad) = rows.iter().find(|&&i| i >= self.len()) {
            return Err(DataError::Shape(format!(
                "row {bad} out of range for {} rows",
                self.len()
            )));
        }
        let mut picked = vec![false; self.len()];
        if let Some(&twice) = rows
            .iter()
            .find(|&&i| std::mem::replace(&mut picked[i], true))
        {
            return Err(DataError::Shape(format!("row {twice} is selected twice")));
        }
        Ok(self.select_rows_unchecked(rows))
    }

    fn select_rows_unchecked(&self, rows: &[usize]) -> Dataset {
        let pick = |v: &[u32]| rows.iter().map(|&i| v[i]).collect::<Vec<_>>();
        Dataset {
            states: self.states.select_rows(rows),
            actions: self.actions.select_rows(rows),
            trajectory: pick(&self.trajectory),
            step: pick(&self.step),
            group: pick(&self.group),
            original_row: rows.iter().map(|&i| self.original_row[i]).collect(),
            state_names: self.state_names.clone(),
            action_names: self.action_names.clone(),
            action_space: self.action_space.clone(),
        }
    }

    /// Appends the rows of `other` (one new trajectory, in the interactive loop).
    ///
    /// Both must have the same column names and action space. Rows keep their trajectory
    /// ids, steps and original row indices.
    pub fn append(&mut self, other: &Dataset) -> Result<(), DataError> {
        if other.state_names != self.state_names || other.action_names != self.action_names {
            return Err(DataError::Shape(format!(
                "cannot append: columns {:?} / {:?} differ from {:?} / {:?}",
                other.state_names, other.action_names, self.state_names, self.action_names
            )));
        }
        if other.action_space != self.action_space {
            return Err(DataError::Shape(
                "cannot append: the action spaces differ".into(),
            ));
        }
        check_distinct_rows(&other.original_row, &self.original_row)?;
        self.states.append_rows(&other.states)?;
        self.actions.append_rows(&other.actions)?;
        self.trajectory.extend_from_slice(&other.trajectory);
        self.step.extend_from_slice(&other.step);
        self.group.extend_from_slice(&other.group);
        self.original_row.extend_from_slice(&other.original_row);
        Ok(())
    }

    /// The same dataset with other actions (a corrected copy); everything else is kept and
    /// the new actions are validated against the action space.
    pub fn with_actions(&self, actions: Matrix) -> Result<Dataset, DataError> {
        self.builder_with_actions(actions).build()
    }

    /// Problems that do not make the dataset invalid but that a user should know about:
    /// continuous actions outside their declared bounds, steps that do not increase within
    /// a trajectory, and trajectories that are split into several runs of rows.
    pub fn problems(&self) -> Vec<String> {
        let mut problems = Vec::new();
        for (k, dim) in self.action_space.dims().iter().enumerate() {
            let (low, high) = dim.bounds();
            let outside = self
                .actions
                .column(k)
                .filter(|v| *v < low || *v > high)
                .count();
            if outside > 0 {
                problems.push(format!(
                    "action '{}': {outside} value(s) outside the bounds [{low}, {high}]",
                    self.action_names[k]
                ));
            }
        }
        let mut runs = 0usize;
        let mut backwards = 0usize;
        for i in 0..self.len() {
            if i == 0 || self.trajectory[i] != self.trajectory[i - 1] {
                runs += 1;
            } else if self.step[i] <= self.step[i - 1] {
                backwards += 1;
            }
        }
        let trajectories = self.trajectory_ids().len();
        if runs > trajectories {
            problems.push(format!(
                "{trajectories} trajectories are spread over {runs} separate runs of rows"
            ));
        }
        if backwards > 0 {
            problems.push(format!(
                "{backwards} row(s) whose step does not increase within their trajectory"
            ));
        }
        problems
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ActionDim;

    fn tiny() -> Dataset {
        let states = Matrix::from_rows(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]).unwrap();
        let actions = Matrix::from_rows(&[[1.0], [-1.0], [1.0], [0.0]]).unwrap();
        Dataset::builder(states, actions)
            .trajectory(vec![0, 0, 7, 7])
            .step(vec![0, 1, 0, 1])
            .action_space(
                ActionSpace::new(vec![ActionDim::discrete([-1.0, 0.0, 1.0]).unwrap()]).unwrap(),
            )
            .build()
            .unwrap()
    }

    #[test]
    fn builder_fills_defaults() {
        let d = Dataset::builder(
            Matrix::from_rows(&[[0.0], [2.0]]).unwrap(),
            Matrix::from_rows(&[[0.5], [-0.5]]).unwrap(),
        )
        .build()
        .unwrap();
        assert_eq!(d.state_names(), &["state_0"]);
        assert_eq!(d.action_names(), &["action_0"]);
        assert_eq!(d.step(), &[0, 1]);
        assert_eq!(d.trajectory(), &[0, 0]);
        assert_eq!(
            d.action_space().dims(),
            &[ActionDim::Continuous {
                low: -0.5,
                high: 0.5
            }]
        );
    }

    #[test]
    fn construction_rejects_bad_parts() {
        let s = Matrix::from_rows(&[[0.0], [1.0]]).unwrap();
        let a = Matrix::from_rows(&[[0.0], [f64::INFINITY]]).unwrap();
        let err = Dataset::builder(s.clone(), a)
            .build()
            .unwrap_err()
            .to_string();
        assert!(err.contains("actions row 1, column 0"), "{err}");
        let short = Matrix::from_rows(&[[0.0]]).unwrap();
        assert!(Dataset::builder(s.clone(), short).build().is_err());
        let a = Matrix::from_rows(&[[0.0], [0.5]]).unwrap();
        let discrete = ActionSpace::new(vec![ActionDim::discrete([0.0, 1.0]).unwrap()]).unwrap();
        let err = Dataset::builder(s.clone(), a.clone())
            .action_space(discrete)
            .build()
            .unwrap_err()
            .to_string();
        assert!(err.contains("not one of the levels"), "{err}");
        assert!(
            Dataset::builder(s, a)
                .state_names(vec!["x".into()])
                .action_names(vec!["x".into()])
                .build()
                .is_err()
        );
    }

    #[test]
    fn split_select_and_append_keep_provenance() {
        let d = tiny();
        let parts = d.split_by_trajectory();
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[1].trajectory(), &[7, 7]);
        assert_eq!(parts[1].original_row(), &[2, 3]);
        let mut joined = parts[0].clone();
        joined.append(&parts[1]).unwrap();
        assert_eq!(joined, d);
        let picked = d.select_rows(&[3, 0]).unwrap();
        assert_eq!(picked.original_row(), &[3, 0]);
        assert_eq!(picked.states().row(0), &[1.0, 1.0]);
        assert!(d.select_rows(&[4]).is_err());
        assert!(d.select_rows(&[]).is_err());
    }

    #[test]
    fn with_actions_validates_levels() {
        let d = tiny();
        let ok = Matrix::from_rows(&[[1.0], [1.0], [1.0], [0.0]]).unwrap();
        assert_eq!(d.with_actions(ok).unwrap().actions().get(1, 0), 1.0);
        let bad = Matrix::from_rows(&[[0.3], [1.0], [1.0], [0.0]]).unwrap();
        assert!(d.with_actions(bad).is_err());
    }

    #[test]
    fn problems_report_interleaved_trajectories_and_bad_steps() {
        let d = tiny().select_rows(&[0, 2, 1, 3]).unwrap();
        let problems = d.problems();
        assert!(
            problems.iter().any(|p| p.contains("separate runs")),
            "{problems:?}"
        );
        let d = tiny().select_rows(&[1, 0]).unwrap();
        assert!(d.problems().iter().any(|p| p.contains("does not increase")));
        assert!(tiny().problems().is_empty());
    }
}
