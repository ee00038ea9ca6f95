//! `cargo xtask reproduce --quick` end to end: it writes one JSON file per reproduction
//! with its parameters, data and checks, every check passes, and the run exits zero. The
//! exit status and stdout agree with the files: a failed check would be reported, not
//! hidden.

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
    assert!(run.status.success(), "{stdout}");
    assert!(!stdout.contains("[FAIL]"), "{stdout}");

    let table4_3 = read(&out, "table4_3");
    assert_eq!(table4_3["quick"], true);
    // Two datasets at two training budgets.
    assert_eq!(table4_3["data"]["obstacle2d"].as_array().unwrap().len(), 4);
    assert_eq!(
        table4_3["parameters"]["dataset_seeds"],
        serde_json::json!([1, 2])
    );
    for claim in [
        "Obstacle2D, 80 epochs: every agent cloned from cleaned data",
        "Obstacle2D, 80 epochs: every cleaned agent earns",
        "Obstacle2D, both budgets: the dirty agents fail",
        "TwoGoal1D, both budgets: every cleaned agent",
    ] {
        assert_eq!(check(&table4_3, claim)["pass"], true, "{claim}: {table4_3}");
    }

    let table4_4 = read(&out, "table4_4");
    assert_eq!(table4_4["data"]["runs"].as_array().unwrap().len(), 4);
    for claim in ["single-run Option Classes", "iterative Option Classes"] {
        assert_eq!(check(&table4_4, claim)["pass"], true, "{claim}: {table4_4}");
    }

    let hgdagger = read(&out, "hgdagger");
    let runs = hgdagger["data"]["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    for run in runs {
        assert!(run["conflict_free"]["successes"].is_u64(), "{run}");
    }
    for claim in [
        "Obstacle2D: the final novice with the Option Class step",
        "Obstacle2D: the no-OC twin does measurably worse",
        "Reach3D: the final novice with the Option Class step",
        "Reach3D: the no-OC twin does measurably worse",
    ] {
        assert_eq!(check(&hgdagger, claim)["pass"], true, "{claim}: {hgdagger}");
    }
    // The files agree with stdout: a check that failed in a file would have been reported.
    let mut failed_in_files = 0;
    for entry in std::fs::read_dir(&out).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "json") {
            let file: Value =
                serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
            failed_in_files += file["checks"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|c| c["pass"] == false)
                .count();
        }
    }
    assert_eq!(
        stdout.matches("[FAIL]").count(),
        failed_in_files,
        "{stdout}"
    );
    std::fs::remove_dir_all(&out).unwrap();
}
