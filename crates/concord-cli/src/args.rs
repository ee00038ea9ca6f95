//! Arguments shared by every command that reads a dataset.

use std::path::PathBuf;

use clap::Args;
use concord_data::ActionDim;
use concord_data::io::{ArrayNames, Columns, Loaded, OptionalColumn, ReadOptions};

use crate::CliError;

/// How to read the input file.
#[derive(Args, Debug, Clone)]
pub struct DataArgs {
    /// The dataset: .csv, .json, .npy or .npz.
    pub file: PathBuf,
    /// State columns: comma-separated names, or a prefix ending in '*' (e.g. 's_*').
    /// Default: every column that is not an action, trajectory or step column.
    #[arg(long, value_name = "COLS")]
    pub states: Option<String>,
    /// Action columns: comma-separated names, or a prefix ending in '*'.
    /// Default: columns named action*/a_*, else the last column.
    #[arg(long, value_name = "COLS")]
    pub actions: Option<String>,
    /// Trajectory id column (default: one named trajectory/traj/episode/demo, if any;
    /// 'none' for no such column).
    #[arg(long, value_name = "COL")]
    pub trajectory: Option<String>,
    /// Step column (default: one named step/t/timestep/frame_index, if any; 'none' for no
    /// such column).
    #[arg(long, value_name = "COL")]
    pub step: Option<String>,
    /// Group (task) column (default: one named
    /// task_index/task_id/task, if any; 'none' for no such column).
    #[arg(long, value_name = "COL")]
    pub group: Option<String>,
    /// Array names of an .npz archive, e.g. 'states=obs,actions=act,trajectory=episode'
    /// (keys: states, actions, trajectory, step, group).
    #[arg(long, value_name = "ROLE=NAME,...")]
    pub arrays: Option<String>,
    /// Declare an action column discrete with the given levels, e.g. 'vx=-1,0,1'
    /// (repeatable; 'a_*=-1,0,1' for every action column with that prefix). Every value is
    /// checked against the levels.
    #[arg(long, value_name = "COL=LEVELS")]
    pub discrete: Vec<String>,
    /// Declare an action column continuous on a range, e.g. 'vx=-1,1' (repeatable); a name
    /// ending in '*' declares every action column with that prefix ('action.*=-1,1').
    #[arg(long, value_name = "COL=LOW,HIGH")]
    pub continuous: Vec<String>,
}

impl DataArgs {
    /// The library's read options for these arguments.
    pub fn read_options(&self) -> Result<ReadOptions, CliError> {
        let mut action_dims = Vec::new();
        for spec in &self.discrete {
            let (name, values) = split_spec(spec, "--discrete")?;
            action_dims.push((name, ActionDim::discrete(values)?));
        }
        for spec in &self.continuous {
            let (name, values) = split_spec(spec, "--continuous")?;
            let [low, high] = values[..] else {
                return Err(CliError::Usage(format!(
                    "--continuous {spec}: expected COL=LOW,HIGH"
                )));
            };
            action_dims.push((name, ActionDim::continuous(low, high)?));
        }
        Ok(ReadOptions {
            states: columns(self.states.as_deref()),
            actions: columns(self.actions.as_deref()),
            trajectory: optional_column(self.trajectory.as_deref()),
            step: optional_column(self.step.as_deref()),
            group: optional_column(self.group.as_deref()),
            arrays: array_names(self.arrays.as_deref())?,
            action_dims,
            ..ReadOptions::default()
        })
    }

    /// Reads the dataset these arguments name, warning on stderr about every role the
    /// reader had to guess.
    pub fn read(&self) -> Result<concord_data::Dataset, CliError> {
        self.load().map(|loaded| loaded.data)
    }

    /// Reads the dataset with the role of every input column; warns like [`Self::read`].
    pub fn load(&self) -> Result<Loaded, CliError> {
        let loaded = concord_data::io::load(&self.file, &self.read_options()?)?;
        for warning in &loaded.warnings {
            eprintln!("concord: warning: {}: {warning}", self.file.display());
        }
        let groups: std::collections::BTreeSet<u32> = loaded.data.group().iter().copied().collect();
        if groups.len() > 1 {
            eprintln!(
                "concord: warning: {}: {} groups (tasks); conflicts are not yet kept within a \
                 group, so rows of different tasks are compared (pass --group none to silence \
                 this, or clean each task's rows separately)",
                self.file.display(),
                groups.len()
            );
        }
        Ok(loaded)
    }
}

fn array_names(arg: Option<&str>) -> Result<ArrayNames, CliError> {
    let mut names = ArrayNames::default();
    let Some(text) = arg else { return Ok(names) };
    for pair in text.split(',') {
        let (role, name) = pair
            .split_once('=')
            .ok_or_else(|| CliError::Usage(format!("--arrays {pair}: expected ROLE=NAME")))?;
        let slot = match role.trim() {
            "states" => &mut names.states,
            "actions" => &mut names.actions,
            "trajectory" => &mut names.trajectory,
            "step" => &mut names.step,
            "group" => &mut names.group,
            other => {
                return Err(CliError::Usage(format!(
                    "--arrays: unknown role '{other}' (roles: states, actions, trajectory, \
                     step, group)"
                )));
            }
        };
        *slot = name.trim().to_owned();
    }
    Ok(names)
}

fn columns(arg: Option<&str>) -> Columns {
    match arg {
        None => Columns::Auto,
        Some(text) => match text.strip_suffix('*') {
            Some(prefix) if !text.contains(',') => Columns::Prefix(prefix.to_owned()),
            _ => Columns::Names(text.split(',').map(|s| s.trim().to_owned()).collect()),
        },
    }
}

fn optional_column(arg: Option<&str>) -> OptionalColumn {
    match arg {
        None => OptionalColumn::Auto,
        Some("none") => OptionalColumn::Absent,
        Some(name) => OptionalColumn::Named(name.to_owned()),
    }
}

fn split_spec(spec: &str, flag: &str) -> Result<(String, Vec<f64>), CliError> {
    let usage = || CliError::Usage(format!("{flag} {spec}: expected COL=V1,V2,..."));
    let (name, list) = spec.split_once('=').ok_or_else(usage)?;
    let values = list
        .split(',')
        .map(|v| v.trim().parse::<f64>().map_err(|_| usage()))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((name.trim().to_owned(), values))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_lists_and_prefixes() {
        assert_eq!(columns(None), Columns::Auto);
        assert_eq!(columns(Some("s_*")), Columns::Prefix("s_".into()));
        assert_eq!(
            columns(Some("x, y")),
            Columns::Names(vec!["x".into(), "y".into()])
        );
    }

    #[test]
    fn array_name_mapping() {
        let names = array_names(Some("states=obs, actions=act")).unwrap();
        assert_eq!(
            (names.states.as_str(), names.actions.as_str()),
            ("obs", "act")
        );
        assert_eq!(names.step, "step");
        assert!(array_names(Some("obs")).is_err());
        assert!(array_names(Some("observations=obs")).is_err());
    }

    #[test]
    fn action_kind_specs() {
        assert_eq!(
            split_spec("vx=-1,0,1", "--discrete").unwrap(),
            ("vx".into(), vec![-1.0, 0.0, 1.0])
        );
        assert!(split_spec("vx", "--discrete").is_err());
        assert!(split_spec("vx=a", "--discrete").is_err());
    }
}
