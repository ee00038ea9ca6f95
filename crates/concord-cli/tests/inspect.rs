//! `concord inspect` on good files: exit 0, and `--json` parses with the documented keys.

use std::path::{Path, PathBuf};

use serde_json::Value;

mod common;
use common::{fixtures, run};

fn inspect_json(path: &Path, extra: &[&str]) -> Value {
    let path = path.to_str().unwrap();
    let mut args = vec!["inspect", path, "--json"];
    args.extend_from_slice(extra);
    let (code, stdout, stderr) = run(&args);
    assert_eq!(code, Some(0), "{stderr}");
    serde_json::from_str(&stdout).expect("inspect --json prints JSON")
}

fn good_fixtures() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(fixtures())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e != "md"))
        .collect();
    files.sort();
    files
}

#[test]
fn every_good_fixture_inspects_with_the_documented_keys() {
    let files = good_fixtures();
    assert!(!files.is_empty());
    for file in files {
        let v = inspect_json(&file, &[]);
        for key in [
            "rows",
            "columns",
            "trajectories",
            "action_space",
            "problems",
        ] {
            assert!(v.get(key).is_some(), "{}: no key {key}", file.display());
        }
        let rows = v["rows"].as_u64().unwrap();
        assert!(rows >= 2, "{}", file.display());
        let columns = v["columns"].as_array().unwrap();
        assert_eq!(
            columns.len(),
            v["state_columns"].as_array().unwrap().len()
                + v["action_columns"].as_array().unwrap().len()
        );
        for c in columns {
            assert!(c["min"].as_f64().unwrap() <= c["mean"].as_f64().unwrap());
            assert!(c["mean"].as_f64().unwrap() <= c["max"].as_f64().unwrap() + 1e-12);
        }
        let (code, text, _) = run(&["inspect", file.to_str().unwrap()]);
        assert_eq!(code, Some(0));
        assert!(text.contains("action space"), "{text}");
    }
}

#[test]
fn json_reports_rows_trajectories_and_discrete_levels() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("d.csv");
    std::fs::write(
        &path,
        "trajectory,step,x,a\n0,0,0.0,1\n0,1,0.5,1\n0,2,1.0,-1\n1,0,0.0,-1\n1,1,0.5,1\n1,2,1.0,1\n1,3,1.5,1\n1,4,2.0,-1\n",
    )
    .unwrap();
    let v = inspect_json(&path, &["--discrete", "a=-1,1"]);
    assert_eq!(v["rows"], 8);
    assert_eq!(v["trajectories"], 2);
    assert_eq!(v["trajectory_lengths"]["max"], 5);
    assert_eq!(v["action_space"][0]["kind"], "discrete");
    assert_eq!(
        v["action_space"][0]["levels"],
        serde_json::json!([-1.0, 1.0])
    );
    assert_eq!(v["columns"][0]["name"], "x");
    assert_eq!(v["columns"][0]["mean"], 0.8125);
}
