//! `concord clean`'s three outputs as one set: checked before any work, never replaced
//! without `--force`, sealed by the report's hashes (`concord verify`), and never mixed by
//! two writers. (The kill between renames is simulated in-process in `src/output.rs`.)

use std::ffi::OsStr;
use std::path::Path;
use std::process::{Command, Stdio};

mod common;
use common::{fixture, run};

fn clean_args<'a>(input: &'a str, output: &'a Path, extra: &'a [&'a str]) -> Vec<&'a OsStr> {
    let mut args: Vec<&OsStr> = vec![
        "clean".as_ref(),
        input.as_ref(),
        "-o".as_ref(),
        output.as_os_str(),
        "--detector".as_ref(),
        "cva".as_ref(),
    ];
    args.extend(extra.iter().map(OsStr::new));
    args
}

fn verify(out: &Path) -> (Option<i32>, String, String) {
    run(&["verify".as_ref(), out.as_os_str()])
}

#[test]
fn a_written_set_verifies_and_an_edited_change_log_does_not() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("clean.csv");
    let input = fixture("obstacle2d_demos.csv");
    let (code, _, stderr) = run(&clean_args(&input, &out, &[]));
    assert_eq!(code, Some(0), "{stderr}");
    let (code, stdout, stderr) = verify(&out);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stdout.contains("the output set is whole"), "{stdout}");
    // Nothing but the set and its lock is left in the directory.
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            ".clean.report.json.concord.lock",
            "clean.changes.csv",
            "clean.csv",
            "clean.report.json"
        ]
    );
    let log = dir.path().join("clean.changes.csv");
    let mut text = std::fs::read_to_string(&log).unwrap();
    text.push_str("0,0,a_x,1,-1,0\n");
    std::fs::write(&log, text).unwrap();
    let (code, _, stderr) = verify(&out);
    assert_eq!(code, Some(2));
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("clean.changes.csv: differs from its report"),
        "{stderr}"
    );
}

#[test]
fn an_existing_report_is_not_replaced_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("notes.csv");
    let report = dir.path().join("notes.report.json");
    std::fs::write(&report, "my notes").unwrap();
    let input = fixture("obstacle2d_demos.csv");
    let (code, _, stderr) = run(&clean_args(&input, &out, &[]));
    assert_eq!(code, Some(2), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains(
            "notes.report.json: already exists and belongs to this output set; pass --force"
        ),
        "{stderr}"
    );
    assert_eq!(std::fs::read_to_string(&report).unwrap(), "my notes");
    assert!(!out.exists());
    let (code, _, stderr) = run(&clean_args(&input, &out, &["--force"]));
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(verify(&out).0, Some(0));
}

#[test]
fn bad_output_paths_fail_before_the_input_is_even_read() {
    let dir = tempfile::tempdir().unwrap();
    // The input does not exist: an error about the output proves nothing was read first.
    let missing = dir.path().join("missing.csv").display().to_string();
    let cases = [
        (dir.path().join("no/such/dir/out.csv"), "does not exist"),
        (dir.path().join("out.txt"), "unsupported file type"),
    ];
    for (out, expected) in cases {
        let (code, _, stderr) = run(&clean_args(&missing, &out, &[]));
        assert_eq!(code, Some(2), "{stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(stderr.contains(expected), "{stderr}");
        assert!(!stderr.contains("missing.csv"), "{stderr}");
    }
}

#[test]
fn two_writers_of_one_set_never_interleave() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("race.csv");
    let input = fixture("obstacle2d_demos.csv");
    for round in 0..3 {
        let spawn = || {
            Command::new(env!("CARGO_BIN_EXE_concord"))
                .args(clean_args(&input, &out, &["--force", "--quiet"]))
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (a, b) = (spawn(), spawn());
        let results = [a.wait_with_output().unwrap(), b.wait_with_output().unwrap()];
        let ok = results.iter().filter(|r| r.status.success()).count();
        assert!(ok >= 1, "round {round}: neither writer succeeded");
        for r in results.iter().filter(|r| !r.status.success()) {
            let stderr = String::from_utf8_lossy(&r.stderr);
            assert_eq!(r.status.code(), Some(2), "{stderr}");
            assert!(stderr.contains("is writing this output set"), "{stderr}");
        }
        let (code, _, stderr) = verify(&out);
        assert_eq!(code, Some(0), "round {round}: {stderr}");
    }
}

/// An HDF5 file written by h5py is cleaned into an HDF5 copy: the set verifies, differs
/// from the input only inside the bytes of changed actions, and a second run without
/// `--force` is refused.
#[test]
fn an_hdf5_file_is_cleaned_into_an_hdf5_copy() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cleaned.hdf5");
    let input = fixture("formats/robomimic.hdf5");
    let args = [
        "clean".as_ref(),
        input.as_ref(),
        "-o".as_ref(),
        out.as_os_str(),
    ];
    let (code, _, stderr) = run(&args);
    assert_eq!(code, Some(0), "{stderr}");
    let changes = std::fs::read_to_string(dir.path().join("cleaned.changes.csv")).unwrap();
    let changed_values = changes.lines().count() - 1;
    assert!(changed_values > 0);
    let (a, b) = (std::fs::read(&input).unwrap(), std::fs::read(&out).unwrap());
    assert_eq!(a.len(), b.len());
    let differing = a.iter().zip(&b).filter(|(x, y)| x != y).count();
    // robomimic's actions are f64: at most 8 bytes per changed value.
    assert!(
        differing > 0 && differing <= 8 * changed_values,
        "{differing}"
    );
    assert_eq!(verify(&out).0, Some(0));
    let (code, _, stderr) = run(&args);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("--force"), "{stderr}");
}
