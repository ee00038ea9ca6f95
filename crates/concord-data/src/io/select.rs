//! Column selection and dataset assembly shared by all formats.

use std::collections::HashMap;
use std::path::Path;

use super::{Columns, OptionalColumn, ReadOptions, format_error};
use crate::{ActionDim, ActionSpace, DataError, Dataset, Matrix};

/// Conventional names (compared case-insensitively) of the columns that are not data.
const TRAJECTORY_NAMES: &[&str] = &[
    "trajectory",
    "traj",
    "episode",
    "demo",
    "episode_index",
    "episode_id",
    "episode_idx",
    "demo_id",
    "demo_index",
    "traj_id",
    "trajectory_id",
    "trajectory_index",
];
const STEP_NAMES: &[&str] = &[
    "step",
    "t",
    "timestep",
    "time_step",
    "frame_index",
    "step_index",
    "frame",
];
const GROUP_NAMES: &[&str] = &["task_index", "task_id", "task", "group"];
const ACTION_PREFIXES: &[&str] = &["action", "a_"];
/// Where states are named this way (LeRobot, flattened), only these are states by default.
const STATE_PREFIX: &str = "observation.state";

/// What a column of the input is used for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ColumnUse {
    /// A state (input of the policy).
    State,
    /// An action (what the policy outputs); the only cells Concord ever changes.
    Action,
    /// The trajectory (episode) id.
    Trajectory,
    /// The step (frame) within the trajectory.
    Step,
    /// The group (task) the row belongs to.
    Group,
    /// Not read; carried through to a drop-in output unchanged.
    Unused,
}

/// One column of the input, its use, and how that was decided.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ColumnRole {
    /// The column's name in the input.
    pub name: String,
    /// What it is used for.
    #[serde(rename = "role")]
    pub used_as: ColumnUse,
    /// Why: named by an option, a conventional name, the format's layout, or a guess.
    pub reason: String,
}

/// Which column of a table plays which role.
#[derive(Debug)]
pub(super) struct Layout {
    pub states: Vec<usize>,
    pub actions: Vec<usize>,
    pub trajectory: Option<usize>,
    pub step: Option<usize>,
    pub group: Option<usize>,
    /// One entry per header column.
    pub roles: Vec<ColumnRole>,
    /// Decisions the reader had to guess, for the user to confirm.
    pub warnings: Vec<String>,
}

/// Why a column that has no role of its own is never a state: ids, time stamps, done flags
/// and rewards describe the recording, not the situation the demonstrator answered.
pub(super) fn bookkeeping(name: &str) -> Option<&'static str> {
    let lower = name.to_ascii_lowercase();
    match lower.as_str() {
        "index" | "id" | "row" | "frame_id" | "global_index" => Some("a row index"),
        "timestamp" | "timestamps" | "time" | "wall_time" => Some("a time stamp"),
        "done" | "dones" | "terminated" | "terminals" | "truncated" | "truncations"
        | "is_first" | "is_last" | "is_terminal" | "success" => Some("an end-of-episode flag"),
        "reward" | "rewards" => Some("a reward"),
        _ if lower.starts_with("next.") => Some("a next-step value (next.*)"),
        _ => None,
    }
}

/// Resolves the options against a header. `numeric[j]` says whether column `j` holds
/// numbers (a CSV file's first row decides); non-numeric columns are never states or
/// actions by default.
pub(super) fn resolve(
    path: &Path,
    header: &[String],
    numeric: &[bool],
    options: &ReadOptions,
) -> Result<Layout, DataError> {
    let mut roles: Vec<ColumnRole> = header
        .iter()
        .map(|name| ColumnRole {
            name: name.clone(),
            used_as: ColumnUse::Unused,
            reason: String::new(),
        })
        .collect();
    let mut warnings = Vec::new();
    let mut assign = |j: usize, used_as: ColumnUse, reason: String| {
        roles[j].used_as = used_as;
        roles[j].reason = reason;
    };
    let trajectory = optional(
        path,
        header,
        &options.trajectory,
        TRAJECTORY_NAMES,
        "--trajectory",
    )?;
    let step = optional(path, header, &options.step, STEP_NAMES, "--step")?;
    let group = optional(path, header, &options.group, GROUP_NAMES, "--group")?;
    for (found, used_as) in [
        (&trajectory, ColumnUse::Trajectory),
        (&step, ColumnUse::Step),
        (&group, ColumnUse::Group),
    ] {
        if let Some((j, reason)) = found {
            assign(*j, used_as, reason.clone());
        }
    }
    let trajectory = trajectory.map(|(j, _)| j);
    let step = step.map(|(j, _)| j);
    let group = group.map(|(j, _)| j);
    if trajectory.is_none() && options.trajectory == OptionalColumn::Auto {
        warnings.push(format!(
            "no trajectory column (none is named {}); every row is read as one trajectory \
             (name it with --trajectory)",
            TRAJECTORY_NAMES.join("/")
        ));
    }
    let taken = |j: usize| [trajectory, step, group].contains(&Some(j));
    let free: Vec<usize> = (0..header.len())
        .filter(|&j| !taken(j) && numeric.get(j).copied().unwrap_or(true))
        .collect();
    let data_like: Vec<usize> = free
        .iter()
        .copied()
        .filter(|&j| bookkeeping(&header[j]).is_none())
        .collect();
    let actions = match &options.actions {
        Columns::Auto => {
            let prefixed: Vec<usize> = data_like
                .iter()
                .copied()
                .filter(|&j| {
                    let name = header[j].to_ascii_lowercase();
                    ACTION_PREFIXES.iter().any(|p| name.starts_with(p))
                })
                .collect();
            if prefixed.is_empty() {
                let last: Vec<usize> = data_like.last().copied().into_iter().collect();
                for &j in &last {
                    warnings.push(format!(
                        "no column is named {}*; guessed that the last column '{}' is the \
                         action (name the actions with --actions)",
                        ACTION_PREFIXES.join("*/"),
                        header[j]
                    ));
                    assign(j, ColumnUse::Action, "guessed: the last data column".into());
                }
                last
            } else {
                for &j in &prefixed {
                    assign(
                        j,
                        ColumnUse::Action,
                        "its name starts with action or a_".into(),
                    );
                }
                prefixed
            }
        }
        chosen => {
            let cols = chosen_columns(path, header, chosen)?;
            for &j in &cols {
                assign(j, ColumnUse::Action, "named by --actions".into());
            }
            cols
        }
    };
    let states = match &options.states {
        Columns::Auto => {
            let rest: Vec<usize> = data_like
                .iter()
                .copied()
                .filter(|j| !actions.contains(j))
                .collect();
            let lerobot: Vec<usize> = rest
                .iter()
                .copied()
                .filter(|&j| header[j].starts_with(STATE_PREFIX))
                .collect();
            if lerobot.is_empty() {
                for &j in &rest {
                    assign(
                        j,
                        ColumnUse::State,
                        "a numeric column with no other role".into(),
                    );
                }
                rest
            } else {
                for &j in &rest {
                    if lerobot.contains(&j) {
                        assign(
                            j,
                            ColumnUse::State,
                            format!("its name starts with {STATE_PREFIX}"),
                        );
                    } else {
                        assign(
                            j,
                            ColumnUse::Unused,
                            format!("not {STATE_PREFIX}.*; select it with --states"),
                        );
                    }
                }
                lerobot
            }
        }
        chosen => {
            let cols = chosen_columns(path, header, chosen)?;
            for &j in &cols {
                assign(j, ColumnUse::State, "named by --states".into());
            }
            cols
        }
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
    if let Some(&j) = states.iter().chain(&actions).find(|&&j| taken(j)) {
        return Err(format_error(
            path,
            format!(
                "column '{}' is the trajectory, step or group column and cannot also be a \
                 state or action",
                header[j]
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
    for (j, role) in roles.iter_mut().enumerate() {
        if role.used_as == ColumnUse::Unused && role.reason.is_empty() {
            role.reason = match bookkeeping(&header[j]) {
                Some(kind) => format!("{kind}, never a state; carried through"),
                None if !numeric.get(j).copied().unwrap_or(true) => {
                    "not numeric; carried through".into()
                }
                None => "not selected; carried through".into(),
            };
        }
    }
    Ok(Layout {
        states,
        actions,
        trajectory,
        step,
        group,
        roles,
        warnings,
    })
}

fn position(path: &Path, header: &[String], name: &str) -> Result<usize, DataError> {
    header
        .iter()
        .position(|h| h == name)
        .ok_or_else(|| super::unknown_column(path, name, header))
}

fn optional(
    path: &Path,
    header: &[String],
    choice: &OptionalColumn,
    conventional: &[&str],
    flag: &str,
) -> Result<Option<(usize, String)>, DataError> {
    match choice {
        OptionalColumn::Absent => Ok(None),
        OptionalColumn::Named(name) => {
            position(path, header, name).map(|j| Some((j, format!("named by {flag}"))))
        }
        OptionalColumn::Auto => Ok(header
            .iter()
            .position(|h| conventional.contains(&h.to_ascii_lowercase().as_str()))
            .map(|j| (j, format!("the conventional name '{}'", header[j])))),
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
                return Err(super::unknown_column(path, &format!("{prefix}*"), header));
            }
            Ok(cols)
        }
        // Callers handle `Auto` themselves; it selects nothing here.
        Columns::Auto => Ok(Vec::new()),
    }
}

/// The caller's fixed kind for each action column, if any. A declaration names one action
/// column or, ending in `*`, every action column with that prefix (`action.*`); later
/// declarations win. Naming no action column is an error, never silently ignored.
pub(super) fn overrides(
    path: &Path,
    options: &ReadOptions,
    names: &[String],
) -> Result<Vec<Option<ActionDim>>, DataError> {
    let mut fixed = vec![None; names.len()];
    for (spec, dim) in &options.action_dims {
        let matches: Vec<usize> = match spec.strip_suffix('*') {
            Some(prefix) => (0..names.len())
                .filter(|&k| names[k].starts_with(prefix))
                .collect(),
            None => names.iter().position(|n| n == spec).into_iter().collect(),
        };
        if matches.is_empty() {
            return Err(DataError::UnknownAction {
                path: path.to_path_buf(),
                name: spec.clone(),
                actions: names.to_vec(),
            });
        }
        for k in matches {
            fixed[k] = Some(dim.clone());
        }
    }
    Ok(fixed)
}

/// The parts of a dataset as a reader found them.
pub(super) struct Parts {
    pub states: Matrix,
    pub actions: Matrix,
    pub state_names: Vec<String>,
    pub action_names: Vec<String>,
    pub trajectory: Option<Vec<u32>>,
    pub step: Option<Vec<u32>>,
    pub group: Option<Vec<u32>>,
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
    let fixed = overrides(path, options, &parts.action_names)?;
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
    if let Some(group) = parts.group {
        builder = builder.group(group);
    }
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
        group: index_column(layout.group)?,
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
        group: OptionalColumn::Absent,
        ..ReadOptions::default()
    };
    let numeric = vec![true; header.len()];
    let layout = resolve(path, &header, &numeric, &auto_options)?;
    let mut out = split_table(path, &header, &table, &layout)?;
    out.trajectory = parts.trajectory;
    out.step = parts.step;
    out.group = parts.group;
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

/// The roles of a file that itself splits states from actions (JSON, `.npz`).
pub(super) fn with_file_roles(data: Dataset, options: &ReadOptions) -> super::Loaded {
    let reason = |columns: &Columns, flag: &str, what: &str| match columns {
        Columns::Auto => format!("the file's {what}"),
        _ => format!("named by {flag}"),
    };
    let state_reason = reason(&options.states, "--states", "states");
    let action_reason = reason(&options.actions, "--actions", "actions");
    let columns = data
        .state_names()
        .iter()
        .map(|n| (n, ColumnUse::State, &state_reason))
        .chain(
            data.action_names()
                .iter()
                .map(|n| (n, ColumnUse::Action, &action_reason)),
        )
        .map(|(name, used_as, reason)| ColumnRole {
            name: name.clone(),
            used_as,
            reason: reason.clone(),
        })
        .collect();
    super::Loaded {
        data,
        columns,
        warnings: Vec::new(),
    }
}

/// A dataset read from a table, with the layout's roles and warnings.
pub(super) fn loaded(data: Dataset, layout: Layout) -> super::Loaded {
    super::Loaded {
        data,
        columns: layout.roles,
        warnings: layout.warnings,
    }
}
