//! Column selection, inference and error reporting of the readers.

use std::path::{Path, PathBuf};

use concord_data::io::{self, Columns, OptionalColumn, ReadOptions};
use concord_data::{ActionDim, DataError};

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

const DEMOS: &str = "episode,t,x,y,action_x,action_y\n\
    0,0,0.1,0.2,1,0\n0,1,0.1,0.3,1,0\n0,2,0.1,0.4,1,1\n0,3,0.1,0.5,-1,1\n\
    3,0,0.9,0.2,-1,0\n3,1,0.9,0.3,-1,1\n3,2,0.8,0.4,-1,1\n3,3,0.7,0.5,1,0\n";

#[test]
fn csv_defaults_find_trajectory_step_and_prefixed_actions() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "demos.csv", DEMOS);
    let d = io::read(&path, &ReadOptions::default()).unwrap();
    assert_eq!(d.state_names(), &["x", "y"]);
    assert_eq!(d.action_names(), &["action_x", "action_y"]);
    assert_eq!(d.trajectory_ids(), vec![0, 3]);
    assert_eq!(d.step()[5], 1);
    assert_eq!(
        d.action_space().dims()[0],
        ActionDim::Discrete {
            levels: vec![-1.0, 1.0]
        }
    );
}

#[test]
fn csv_without_prefixed_actions_takes_the_last_column() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "plain.csv",
        "x,y,u\n0,1,0.5\n1,2,0.25\n2,3,0.125\n",
    );
    let d = io::read(&path, &ReadOptions::default()).unwrap();
    assert_eq!(d.state_names(), &["x", "y"]);
    assert_eq!(d.action_names(), &["u"]);
    assert_eq!(d.trajectory(), &[0, 0, 0]);
    assert_eq!(d.step(), &[0, 1, 2]);
}

#[test]
fn csv_names_prefixes_and_overrides() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "demos.csv", DEMOS);
    let options = ReadOptions {
        states: Columns::Names(vec!["y".into()]),
        actions: Columns::Prefix("action_y".into()),
        trajectory: OptionalColumn::Absent,
        step: OptionalColumn::Absent,
        action_dims: vec![("action_y".into(), ActionDim::continuous(-1.0, 1.0).unwrap())],
        ..ReadOptions::default()
    };
    let d = io::read(&path, &options).unwrap();
    assert_eq!(d.state_names(), &["y"]);
    assert_eq!(d.action_names(), &["action_y"]);
    assert_eq!(d.trajectory(), &[0; 8]);
    assert_eq!(
        d.action_space().dims(),
        &[ActionDim::Continuous {
            low: -1.0,
            high: 1.0
        }]
    );
}

#[test]
fn unknown_columns_list_the_available_ones() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "demos.csv", DEMOS);
    let options = ReadOptions {
        actions: Columns::Names(vec!["steer".into()]),
        ..ReadOptions::default()
    };
    let err = io::read(&path, &options).unwrap_err();
    assert!(matches!(err, DataError::UnknownColumn { .. }));
    let text = err.to_string();
    assert!(
        text.contains("'steer'") && text.contains("episode, t, x, y, action_x, action_y"),
        "{text}"
    );
}

#[test]
fn overlapping_roles_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "demos.csv", DEMOS);
    let options = ReadOptions {
        states: Columns::Names(vec!["x".into(), "action_x".into()]),
        ..ReadOptions::default()
    };
    let err = io::read(&path, &options).unwrap_err().to_string();
    assert!(err.contains("both state and action"), "{err}");
}

#[test]
fn bad_trajectory_ids_name_the_cell() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "t.csv", "traj,x,a\n0,1,1\n-1,2,1\n");
    let err = io::read(&path, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.ends_with("t.csv:3:1: column 'traj': '-1' is not a non-negative integer"),
        "{err}"
    );
}

#[test]
fn json_errors_carry_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "d.json",
        "{\"format\": \"concord-dataset\", \"version\": 1,\n\"state_names\": [\"x\"], \"action_names\": [\"a\"],\n\"states\": [[0.0], [null]], \"actions\": [[1.0], [2.0]]}",
    );
    let err = io::read(&path, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("line 3, column"), "{err}");
    let path = write(
        dir.path(),
        "e.json",
        "{\"format\": \"concord-dataset\", \"version\": 1, \"state_names\": [\"x\"], \"action_names\": [\"a\"], \"states\": [[0.0], [1.0]], \"actions\": [[1.0]]}",
    );
    let err = io::read(&path, &ReadOptions::default()).unwrap_err();
    assert!(
        matches!(
            err,
            DataError::LengthMismatch {
                found: 1,
                expected: 2,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn json_declared_levels_are_enforced() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "d.json",
        r#"{"format": "concord-dataset", "version": 1, "state_names": ["x"], "action_names": ["a"],
            "action_space": [{"kind": "discrete", "levels": [-1.0, 1.0]}],
            "states": [[0.0], [1.0]], "actions": [[1.0], [0.5]]}"#,
    );
    let err = io::read(&path, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("d.json") && err.contains("row 1") && err.contains("not one of the levels"),
        "{err}"
    );
}

#[test]
fn unsupported_extensions_and_missing_files() {
    let err = io::read("no/such/file.csv", &ReadOptions::default()).unwrap_err();
    assert!(matches!(err, DataError::Read { .. }));
    let err = io::read("data.parquet", &ReadOptions::default()).unwrap_err();
    assert!(matches!(err, DataError::UnsupportedFormat { .. }));
}

#[test]
fn writes_are_atomic_and_guarded() {
    let dir = tempfile::tempdir().unwrap();
    let input = write(dir.path(), "demos.csv", DEMOS);
    let d = io::read(&input, &ReadOptions::default()).unwrap();
    let err = io::ensure_not_input(&dir.path().join("./demos.csv"), &[&input], false).unwrap_err();
    assert!(matches!(err, DataError::WouldOverwriteInput { .. }));
    io::ensure_not_input(&input, &[&input], true).unwrap();
    io::ensure_not_input(&dir.path().join("new.csv"), &[&input], false).unwrap();
    io::write(dir.path().join("out.json"), &d).unwrap();
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let err = io::write(dir.path().join("missing-dir/out.csv"), &d).unwrap_err();
    assert!(matches!(err, DataError::Write { .. }));
}
