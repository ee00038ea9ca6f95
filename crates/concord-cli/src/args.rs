//! Arguments shared by every command that reads a dataset.

use std::path::PathBuf;

use clap::Args;
use concord_data::ActionDim;
use concord_data::io::{ArrayNames, Columns, Limits, Loaded, OptionalColumn, ReadOptions};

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
    /// task_index/task_id/task/group, if any; 'none' for no such column).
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
    /// Largest amount of memory the file's values may take, e.g. '16G' or '500M' (bytes
    /// without a suffix); a file that needs more is refused before it is loaded.
    #[arg(long, value_name = "SIZE", default_value = "4G", value_parser = parse_size)]
    pub max_memory: u64,
}

/// A size such as `4G`, `500M`, `64K` (powers of 1024) or plain bytes.
fn parse_size(text: &str) -> Result<u64, String> {
    let t = text.trim();
    let (number, unit) = match t.char_indices().find(|(_, c)| c.is_ascii_alphabetic()) {
        Some((i, _)) => t.split_at(i),
        None => (t, ""),
    };
    let shift = match unit.to_ascii_uppercase().trim_end_matches(['B', 'I']) {
        "" => 0,
        "K" => 10,
        "M" => 20,
        "G" => 30,
        "T" => 40,
        _ => return Err(format!("unknown unit '{unit}' (use K, M, G or T)")),
    };
    let value: f64 = number
        .trim()
        .parse()
        .map_err(|_| format!("'{text}' is not a size such as 4G or 500M"))?;
    let bytes = value * f64::from(1u32 << (shift / 2)) * f64::from(1u32 << (shift - shift / 2));
    if !(1.0..1.8e19).contains(&bytes) {
        return Err(format!("'{text}' is not a size between 1 byte and 16 EiB"));
    }
    Ok(bytes as u64)
}

impl DataArgs {
    /// The library's read options for these arguments.
    pub fn read_options(&self) -> Result<ReadOptions, CliError> {
        let mut action_dims = Vec::new();
        let bad = |flag: &str, spec: &str, e: concord_data::DataError| {
            let reason = match e {
                concord_data::DataError::Shape(reason) => reason,
                other => other.to_string(),
            };
            CliError::Usage(format!("{flag} {spec}: {reason}"))
        };
        for spec in &self.discrete {
            let (name, values) = split_spec(spec, "--discrete")?;
            let dim = ActionDim::discrete(values).map_err(|e| bad("--discrete", spec, e))?;
            action_dims.push((name, dim));
        }
        for spec in &self.continuous {
            let (name, values) = split_spec(spec, "--continuous")?;
            let [low, high] = values[..] else {
                return Err(CliError::Usage(format!(
                    "--continuous {spec}: expected COL=LOW,HIGH"
                )));
            };
            let dim = ActionDim::continuous(low, high).map_err(|e| bad("--continuous", spec, e))?;
            action_dims.push((name, dim));
        }
        for (i, (name, _)) in action_dims.iter().enumerate() {
            if action_dims[..i].iter().any(|(m, _)| m == name) {
                return Err(CliError::Usage(format!(
                    "--discrete/--continuous: column '{name}' is given a kind twice"
                )));
            }
        }
        Ok(ReadOptions {
            states: columns(self.states.as_deref()),
            actions: columns(self.actions.as_deref()),
            trajectory: optional_column(self.trajectory.as_deref()),
            step: optional_column(self.step.as_deref()),
            group: optional_column(self.group.as_deref()),
            arrays: array_names(self.arrays.as_deref())?,
            action_dims,
            limits: Limits {
                max_memory: self.max_memory,
            },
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
        Ok(loaded)
    }

    /// Warns when `data` holds several groups (tasks) that `what` compares with each other
    /// anyway; the default resolution and the judge keep them apart.
    pub fn warn_groups_compared(&self, data: &concord_data::Dataset, what: &str) {
        let groups: std::collections::BTreeSet<u32> = data.group().iter().copied().collect();
        if groups.len() > 1 {
            eprintln!(
                "concord: warning: {}: {} groups (tasks); {what} compares rows of different \
                 tasks (the default `clean` keeps them apart; --group none silences this)",
                self.file.display(),
                groups.len()
            );
        }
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
    let usage = |why: String| CliError::Usage(format!("{flag} {spec}: {why}"));
    let (name, list) = spec
        .split_once('=')
        .ok_or_else(|| usage("expected COL=V1,V2,...".into()))?;
    let name = name.trim();
    if name.is_empty() {
        return Err(usage("no column name before '='".into()));
    }
    let values = list
        .split(',')
        .map(|v| {
            let v = v.trim();
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    usage(format!(
                        "{} is not a finite number (expected COL=V1,V2,...)",
                        concord_data::excerpt(v)
                    ))
                })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((name.to_owned(), values))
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
        let err = split_spec("vx=a", "--discrete").unwrap_err().to_string();
        assert_eq!(
            err,
            "--discrete vx=a: 'a' is not a finite number (expected COL=V1,V2,...)"
        );
        assert!(split_spec("=1", "--discrete").is_err());
    }

    #[test]
    fn sizes() {
        assert_eq!(parse_size("4G"), Ok(4 << 30));
        assert_eq!(parse_size("500M"), Ok(500 << 20));
        assert_eq!(parse_size("1.5k"), Ok(1536));
        assert_eq!(parse_size("123"), Ok(123));
        assert_eq!(parse_size("2GiB"), Ok(2 << 30));
        assert!(parse_size("0").is_err());
        assert!(parse_size("-1G").is_err());
        assert!(parse_size("4X").is_err());
        assert!(parse_size("1e30").is_err());
    }
}
