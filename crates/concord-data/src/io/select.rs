//! Column selection and dataset assembly shared by all formats.

use std::collections::HashMap;
use std::path::Path;

use super::{Columns, OptionalColumn, ReadOptions, format_error};
use crate::{ActionDim, ActionSpace, DataError, Dataset, Matrix};

const TRAJECTORY_NAMES: &[&str] = &["trajectory", "traj", "episode", "demo"];
const STEP_NAMES: &[&str] = &["step", "t", "timestep"];
const ACTION_PREFIXES: &[&str] = &["action", "a_"];

/// Which column of a table plays which role.
#[derive(Debug)]
pub(super) struct Layout {
    pub states: Vec<usize>,
    pub actions: Vec<usize>,
    pub trajectory: Option<usize>,
    pub step: Option<usize>,
}

/// Resolves the options against a header.
pub(super) fn resolve(
    path: &Path,
    header: &[String],
    options: &ReadOptions,
) -> Result<Layout, DataError> {
    let trajectory = optional(path, header, &options.trajectory, TRAJECTORY_NAMES)?;
    let step = optional(path, header, &options.step, STEP_NAMES)?;
    let free: Vec<usize> = (0..header.len())
        .filter(|&j| Some(j) != trajectory && Some(j) != step)
        .collect();
    let actions = match &options.actions {
        Columns::Auto => {
            let prefixed: Vec<usize> = free
                .iter()
                .copied()
                .filter(|&j| {
                    let name = header[j].to_ascii_lowercase();
                    ACTION_PREFIXES.iter().any(|p| name.starts_with(p))
                })
                .collect();
            if prefixed.is_empty() {
                free.last().copied().into_iter().collect()
            } else {
                prefixed
            }
        }
        chosen => chosen_columns(path, header, chosen)?,
    };
    let states = match &options.states {
        Columns::Auto => free
            .iter()
            .copied()
            .filter(|j| !actions.contains(j))
            .collect(),
        chosen => chosen_columns(path, header, chosen)?,
    };
    if let Some(j) = states.iter().find(|j| actions.contains(j)) {
        return Err(format_error(
            path,
            format!(
                "column '{}' is selected as both state and action",
                header[*j]
            ),
        ));
    }
    for (role, cols) in [("state", &states), ("action", &actions)] {
        if cols.is_empty() {
            return Err(format_error(
                path,
                format!(
                    "no {role} columns (columns: {}); choose them with --states/--actions",
                    header.join(", ")
                ),
            ));
        }
    }
    Ok(Layout {
        states,
        actions,
        trajectory,
        step,
    })
}

fn position(path: &Path, header: &[String], name: &str) -> Result<usize, DataError> {
    header
        .iter()
        .position(|h| h == name)
        .ok_or_else(|| DataError::UnknownColumn {
            path: path.to_path_buf(),
            name: name.to_owned(),
            available: header.to_vec(),
        })
}

fn optional(
    path: &Path,
    header: &[String],
    choice: &OptionalColumn,
    conventional: &[&str],
) -> Result<Option<usize>, DataError> {
    match choice {
        OptionalColumn::Absent => Ok(None),
        OptionalColumn::Named(name) => position(path, header, name).map(Some),
        OptionalColumn::Auto => Ok(header
            .iter()
            .position(|h| conventional.contains(&h.to_ascii_lowercase().as_str()))),
    }
}

fn chosen_columns(
    path: &Path,
    header: &[String],
    chosen: &Columns,
) -> Result<Vec<usize>, DataError> {
    match chosen {
        Columns::Names(names) => names.iter().map(|n| position(path, header, n)).collect(),
        Columns::Prefix(prefix) => {
            let cols: Vec<usize> = (0..header.len())
                .filter(|&j| header[j].starts_with(prefix.as_str()))
                .collect();
            if cols.is_empty() {
                return Err(DataError::UnknownColumn {
                    path: path.to_path_buf(),
                    name: format!("{prefix}*"),
                    available: header.to_vec(),
                });
            }
            Ok(cols)
        }
        // Callers handle `Auto` themselves; it selects nothing here.
        Columns::Auto => Ok(Vec::new()),
    }
}

/// The caller's fixed kind for each action column, if any.
pub(super) fn overrides(options: &ReadOptions, names: &[String]) -> Vec<Option<ActionDim>> {
    let by_name: HashMap<&str, &ActionDim> = options
        .action_dims
        .iter()
        .map(|(n, d)| (n.as_str(), d))
        .collect();
    names
        .iter()
        .map(|n| by_name.get(n.as_str()).map(|d| (*d).clone()))
        .collect()
}

/// The parts of a dataset as a reader found them.
pub(super) struct Parts {
    pub states: Matrix,
    pub actions: Matrix,
    pub state_names: Vec<String>,
    pub action_names: Vec<String>,
    pub trajectory: Option<Vec<u32>>,
    pub step: Option<Vec<u32>>,
    pub original_row: Option<Vec<usize>>,
    /// Kinds the file itself declares (JSON), per action column.
    pub declared: Option<ActionSpace>,
}

/// Builds the dataset: action kinds (caller's override, else the file's, else inferred),
/// default steps, validation. Validation errors without a line get the file's name.
pub(super) fn assemble(
    path: &Path,
    parts: Parts,
    options: &ReadOptions,
) -> Result<Dataset, DataError> {
    if let Some(space) = &parts.declared
        && space.len() != parts.actions.cols()
    {
        return Err(format_error(
            path,
            format!(
                "action_space has {} entries for {} action columns",
                space.len(),
                parts.actions.cols()
            ),
        ));
    }
    let fixed = overrides(options, &parts.action_names);
    let inferred = ActionSpace::infer(&parts.actions, &options.inference)?;
    let dims = (0..parts.actions.cols())
        .map(|k| {
            fixed[k].clone().unwrap_or_else(|| match &parts.declared {
                Some(space) => space.dims()[k].clone(),
                None => inferred.dims()[k].clone(),
            })
        })
        .collect();
    let trajectory = parts
        .trajectory
        .unwrap_or_else(|| vec![0; parts.states.rows()]);
    let step = parts.step.unwrap_or_else(|| steps_within(&trajectory));
    let mut builder = Dataset::builder(parts.states, parts.actions)
        .state_names(parts.state_names)
        .action_names(parts.action_names)
        .action_space(ActionSpace::new(dims)?)
        .trajectory(trajectory)
        .step(step);
    if let Some(rows) = parts.original_row {
        builder = builder.original_row(rows);
    }
    builder.build().map_err(|e| match e {
        DataError::Cell { .. } | DataError::Shape(_) => format_error(path, e.to_string()),
        other => other,
    })
}

/// Each row's position within its own trajectory (the steps of a file without a step
/// column).
pub fn steps_within(trajectory: &[u32]) -> Vec<u32> {
    let mut next: HashMap<u32, u32> = HashMap::new();
    trajectory
        .iter()
        .map(|id| {
            let slot = next.entry(*id).or_insert(0);
            let step = *slot;
            *slot = slot.saturating_add(1);
            step
        })
        .collect()
}

/// Splits a row-major table into the parts a layout selects.
pub(super) fn split_table(
    path: &Path,
    header: &[String],
    table: &Matrix,
    layout: &Layout,
) -> Result<Parts, DataError> {
    let pick = |cols: &[usize]| {
        let mut data = Vec::with_capacity(table.rows() * cols.len());
        for row in table.iter_rows() {
            data.extend(cols.iter().map(|&j| row[j]));
        }
        Matrix::new(table.rows(), cols.len(), data)
    };
    let index_column = |j: Option<usize>| -> Result<Option<Vec<u32>>, DataError> {
        let Some(j) = j else { return Ok(None) };
        table
            .column(j)
            .enumerate()
            .map(|(i, v)| {
                as_index(v).ok_or_else(|| {
                    format_error(
                        path,
                        format!(
                            "row {i}, column '{}': {v} is not a non-negative integer",
                            header[j]
                        ),
                    )
                })
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    };
    let names = |cols: &[usize]| cols.iter().map(|&j| header[j].clone()).collect();
    Ok(Parts {
        states: pick(&layout.states)?,
        actions: pick(&layout.actions)?,
        state_names: names(&layout.states),
        action_names: names(&layout.actions),
        trajectory: index_column(layout.trajectory)?,
        step: index_column(layout.step)?,
        original_row: None,
        declared: None,
    })
}

/// A float that holds a valid trajectory id or step.
pub(super) fn as_index(v: f64) -> Option<u32> {
    (v.fract() == 0.0 && (0.0..=f64::from(u32::MAX)).contains(&v)).then_some(v as u32)
}

/// States and actions side by side, with the combined header, for re-selection.
pub(super) fn join(parts: &Parts) -> (Vec<String>, Matrix) {
    let header: Vec<String> = parts
        .state_names
        .iter()
        .chain(&parts.action_names)
        .cloned()
        .collect();
    let mut data = Vec::with_capacity(parts.states.rows() * header.len());
    for (s, a) in parts.states.iter_rows().zip(parts.actions.iter_rows()) {
        data.extend_from_slice(s);
        data.extend_from_slice(a);
    }
    // Both matrices have the same row count (checked by each reader), so the length fits.
    let table = Matrix::new(parts.states.rows(), header.len(), data)
        .expect("states and actions have equal row counts");
    (header, table)
}

/// Applies non-default column choices to a file that already splits states and actions.
pub(super) fn reselect(
    path: &Path,
    parts: Parts,
    options: &ReadOptions,
) -> Result<Parts, DataError> {
    if options.states == Columns::Auto && options.actions == Columns::Auto {
        return Ok(parts);
    }
    let (header, table) = join(&parts);
    let n_states = parts.state_names.len();
    let auto_options = ReadOptions {
        states: match &options.states {
            Columns::Auto => Columns::Names(parts.state_names.clone()),
            other => other.clone(),
        },
        actions: match &options.actions {
            Columns::Auto => Columns::Names(parts.action_names.clone()),
            other => other.clone(),
        },
        trajectory: OptionalColumn::Absent,
        step: OptionalColumn::Absent,
        ..ReadOptions::default()
    };
    let layout = resolve(path, &header, &auto_options)?;
    let mut out = split_table(path, &header, &table, &layout)?;
    out.trajectory = parts.trajectory;
    out.step = parts.step;
    out.original_row = parts.original_row;
    // A declared action space belongs to the original action columns; keep the entries of
    // those that are still actions.
    out.declared = parts.declared.and_then(|space| {
        let dims: Option<Vec<ActionDim>> = layout
            .actions
            .iter()
            .map(|&j| j.checked_sub(n_states).map(|k| space.dims()[k].clone()))
            .collect();
        dims.and_then(|d| ActionSpace::new(d).ok())
    });
    Ok(out)
}
