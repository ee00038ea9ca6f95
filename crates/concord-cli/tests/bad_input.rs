//! `concord inspect` on every file of `fixtures/bad/`: exit code 2 and one line on stderr
//! that names the file and, where the format has them, the line and column.

use std::path::PathBuf;

mod common;

fn fixture(name: &str) -> PathBuf {
    common::fixtures().join("bad").join(name)
}

/// Runs `concord inspect` and returns (exit code, stderr).
fn inspect(file: &str, extra: &[&str]) -> (Option<i32>, String) {
    let path = fixture(file);
    let mut args = vec!["inspect".as_ref(), path.as_os_str()];
    args.extend(extra.iter().map(std::ffi::OsStr::new));
    let (code, _, stderr) = common::run(&args);
    (code, stderr)
}

/// (file, extra arguments, what stderr must contain after the file's path)
const CASES: &[(&str, &[&str], &str)] = &[
    (
        "not_finite_nan.csv",
        &[],
        ":3:4: column 'y': NaN is not a finite number",
    ),
    (
        "not_finite_inf.csv",
        &[],
        ":4:3: column 'x': inf is not a finite number",
    ),
    (
        "non_numeric.csv",
        &[],
        ":3:4: column 'y': 'abc' is not a number",
    ),
    ("ragged.csv", &[], ":3: 4 field(s), but the header has 5"),
    (
        "unknown_column.csv",
        &["--states", "x,z"],
        ":1: unknown column 'z'; available: trajectory, step, x, y, vx",
    ),
    ("empty.csv", &[], ":1: the file is empty"),
    (
        "header_only.csv",
        &[],
        ":2: the file has a header but no data rows",
    ),
    (
        "one_row.csv",
        &[],
        ": 1 data row(s); a dataset needs at least 2",
    ),
    (
        "length_mismatch.npz",
        &[],
        ": 'actions' has 2 rows, but 'states' has 3",
    ),
    (
        "not_a_level.csv",
        &["--discrete", "vx=-1,0,1"],
        ":4:5: column 'vx': action 0.5 is not one of the levels [-1, 0, 1]",
    ),
    (
        "does_not_exist.csv",
        &[],
        ": cannot read: No such file or directory (os error 2)",
    ),
];

#[test]
fn every_bad_fixture_exits_2_with_one_located_line() {
    for (file, extra, expected) in CASES {
        let (code, stderr) = inspect(file, extra);
        assert_eq!(code, Some(2), "{file}: stderr {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{file}: {stderr}");
        let path = fixture(file).display().to_string();
        let want = format!("concord: error: {path}{expected}");
        assert_eq!(stderr.trim_end(), want, "{file}");
    }
}

#[test]
fn every_file_in_fixtures_bad_has_a_case() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/bad");
    for entry in std::fs::read_dir(dir).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        if name != "README.md" {
            assert!(
                CASES.iter().any(|(f, ..)| *f == name),
                "no test case for {name}"
            );
        }
    }
}

#[test]
fn usage_errors_exit_2() {
    let (code, stderr) = inspect("ragged.csv", &["--discrete", "vx"]);
    assert_eq!(code, Some(2));
    assert!(stderr.contains("expected COL=V1,V2"), "{stderr}");
    let (code, _, _) = common::run(&["inspect", "--no-such-flag"]);
    assert_eq!(code, Some(2));
}
