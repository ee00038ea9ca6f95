//! The bad-input corpus of `fixtures/bad/` (its `cases.tsv` lists every case: file,
//! arguments, and the exact error line). `concord inspect`, `conflict` and `clean` must each
//! exit with code 2 and print exactly that one line, which names the file (and the line and
//! column where the format has them) — never a panic, never a flood.

use std::path::{Path, PathBuf};

mod common;

fn bad_dir() -> PathBuf {
    common::fixtures().join("bad")
}

struct Case {
    file: String,
    args: Vec<String>,
    expected: String,
}

fn cases() -> Vec<Case> {
    let text = std::fs::read_to_string(bad_dir().join("cases.tsv")).unwrap();
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|line| {
            let fields: Vec<&str> = line.split('\t').collect();
            assert_eq!(fields.len(), 3, "cases.tsv: {line}");
            Case {
                file: fields[0].to_owned(),
                args: fields[1].split_whitespace().map(str::to_owned).collect(),
                expected: fields[2].to_owned(),
            }
        })
        .collect()
}

/// Runs `concord <command> FILE ARGS..` (with an output for `clean`): exit code, stderr.
fn run(command: &str, file: &Path, args: &[String], out: &Path) -> (Option<i32>, String) {
    let mut all = vec![command.to_owned(), file.display().to_string()];
    if command == "clean" {
        all.extend(["-o".to_owned(), out.display().to_string()]);
    }
    all.extend(args.iter().cloned());
    let (code, _, stderr) = common::run(&all);
    (code, stderr)
}

#[test]
fn every_case_exits_2_with_its_one_line_in_every_command() {
    let cases = cases();
    assert!(cases.len() >= 100, "only {} cases", cases.len());
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.csv");
    let mut failures = Vec::new();
    for case in &cases {
        let path = bad_dir().join(&case.file);
        let want = format!(
            "concord: error: {}",
            case.expected.replace("{file}", &path.display().to_string())
        );
        for command in ["inspect", "conflict", "clean"] {
            let (code, stderr) = run(command, &path, &case.args, &out);
            let ok = code == Some(2) && stderr.lines().count() == 1 && stderr.trim_end() == want;
            if !ok {
                failures.push(format!(
                    "{command} {} {:?}: exit {code:?}\n  want {want}\n  got  {}",
                    case.file,
                    case.args,
                    stderr.trim_end()
                ));
            }
        }
    }
    assert!(!out.exists(), "a failed clean wrote its output");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_file_in_fixtures_bad_has_a_case() {
    let cases = cases();
    let mut missing = Vec::new();
    for entry in std::fs::read_dir(bad_dir()).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        let own = ["README.md", "cases.tsv", "make_bad.py"];
        if !own.contains(&name.as_str()) && !cases.iter().any(|c| c.file == name) {
            missing.push(name);
        }
    }
    assert!(missing.is_empty(), "no case for {missing:?}");
}

/// Bad arguments: exit 2 and one line naming the flag.
#[test]
fn bad_arguments_name_their_flag() {
    let file = bad_dir().join("valid_for_args.csv");
    let file = file.display().to_string();
    let cases: &[(&[&str], &str)] = &[
        (
            &["--discrete", "vx"],
            "--discrete vx: expected COL=V1,V2,...",
        ),
        (
            &["--discrete", "vx=a"],
            "--discrete vx=a: 'a' is not a finite number (expected COL=V1,V2,...)",
        ),
        (
            &["--continuous", "vx=1,-1"],
            "--continuous vx=1,-1: continuous action bounds [1, -1] must be finite with low <= high",
        ),
        (
            &["--continuous", "vx=-1"],
            "--continuous vx=-1: expected COL=LOW,HIGH",
        ),
        (
            &["--discrete", "vx=1", "--continuous", "vx=-1,1"],
            "--discrete/--continuous: column 'vx' is given a kind twice",
        ),
        (
            &["--discrete", "=1"],
            "--discrete =1: no column name before '='",
        ),
    ];
    for (args, want) in cases {
        let mut all = vec!["inspect", file.as_str()];
        all.extend(args.iter());
        let (code, _, stderr) = common::run(&all);
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        assert_eq!(
            stderr.trim_end(),
            format!("concord: error: {want}"),
            "{args:?}"
        );
    }
    let (code, _, _) = common::run(&["inspect", "--no-such-flag"]);
    assert_eq!(code, Some(2));
}

/// Negative numbers are values, not flags (`--threshold -0.5` used to be "unexpected
/// argument '-0'").
#[test]
fn negative_numbers_parse_as_values() {
    let file = bad_dir().join("valid_for_args.csv");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.csv");
    let (code, _, stderr) = common::run(&[
        "clean".as_ref(),
        file.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--threshold".as_ref(),
        "-0.5".as_ref(),
    ]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("threshold -0.5: expected a number in [0, 1]"),
        "{stderr}"
    );
    let (code, _, stderr) = common::run(&[
        "conflict".as_ref(),
        file.as_os_str(),
        "--sigma".as_ref(),
        "-1".as_ref(),
    ]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(!stderr.contains("unexpected argument"), "{stderr}");
}

/// `--top 1000000000000` used to abort allocating the top-pair heap.
#[test]
fn a_huge_top_does_not_allocate_for_it() {
    let file = bad_dir().join("valid_for_args.csv").display().to_string();
    let (code, stdout, stderr) = common::run(&[
        "conflict",
        &file,
        "--top",
        "1000000000000",
        "--json",
        "--progress",
        "never",
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let rows = v["rows"].as_u64().unwrap();
    let listed = v["dimensions"][0]["top_pairs"].as_array().unwrap().len() as u64;
    assert!(listed <= rows * (rows - 1) / 2);
}
