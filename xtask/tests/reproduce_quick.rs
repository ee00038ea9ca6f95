//! `cargo xtask reproduce --quick` end to end: it writes one JSON file per table with its
//! parameters, data and checks, and the checks that hold on the quick subset pass.
//!
//! Not every check holds yet: with the default Option Class configuration the benchmark
//! datasets keep a few converging pairs after cleaning, so Table 4.4's success bars and
//! Table 4.3's "every cleaned agent >= 24/25" fail (the run then exits non-zero). This test
//! pins the claims that do hold and checks the rest are reported, not hidden.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

fn read(dir: &Path, name: &str) -> Value {
    let text = std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn check<'a>(file: &'a Value, claim_start: &str) -> &'a Value {
    file["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["claim"].as_str().unwrap().starts_with(claim_start))
        .unwrap_or_else(|| panic!("no check '{claim_start}...' in {file}"))
}

#[test]
fn the_quick_reproduction_writes_checked_tables() {
    let out = std::env::temp_dir().join(format!("concord-reproduce-quick-{}", std::process::id()));
    let run = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["reproduce", "--quick", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    let every_check_passed = !stdout.contains("[FAIL]");
    assert_eq!(run.status.success(), every_check_passed, "{stdout}");

    let table4_3 = read(&out, "table4_3");
    assert_eq!(table4_3["quick"], true);
    assert_eq!(table4_3["data"]["obstacle2d"].as_array().unwrap().len(), 2);
    assert_eq!(
        table4_3["parameters"]["dataset_seeds"],
        serde_json::json!([1, 2])
    );
    for claim in [
        "Obstacle2D: the dirty agents fail",
        "TwoGoal1D: every cleaned agent",
    ] {
        assert_eq!(check(&table4_3, claim)["pass"], true, "{claim}: {table4_3}");
    }

    let table4_4 = read(&out, "table4_4");
    assert_eq!(table4_4["data"]["runs"].as_array().unwrap().len(), 4);
    // Every failed check in the files is reported on stdout, none is hidden.
    let failed_in_files = [&table4_3, &table4_4]
        .iter()
        .flat_map(|f| f["checks"].as_array().unwrap())
        .filter(|c| c["pass"] == false)
        .count();
    assert_eq!(
        stdout.matches("[FAIL]").count(),
        failed_in_files,
        "{stdout}"
    );
    std::fs::remove_dir_all(&out).unwrap();
}
