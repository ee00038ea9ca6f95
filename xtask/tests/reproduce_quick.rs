//! `cargo xtask reproduce --quick` end to end: it writes one JSON file per reproduction
//! with its parameters, data, checks and recorded values; every Chapter 4 reproduction holds
//! its results per configuration (`data.configurations.thesis` and `.default`, with the same
//! fields) and judges each configuration in checks that name it; and every failed check is
//! reported (on stdout, in the files and in the exit status), none hidden. Checks may fail
//! honestly — the thesis configuration does not reach the thesis' numbers everywhere, and
//! docs/reproduce.md lists those failures — so this test asserts that failures are
//! reported, not that there are none.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

use serde_json::Value;

/// The reproductions that run the Option Class step with both configurations.
const BOTH_CONFIGURATIONS: [&str; 12] = [
    "table4_3", "table4_4", "fig4_3", "fig4_5", "fig4_6", "fig4_7", "fig4_8", "fig4_9", "fig4_11",
    "figB_1", "figB_2", "table4_1",
];

fn read(dir: &Path, name: &str) -> Value {
    let text = std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn keys(v: &Value) -> BTreeSet<&str> {
    v.as_object()
        .unwrap_or_else(|| panic!("not an object: {v}"))
        .keys()
        .map(String::as_str)
        .collect()
}

#[test]
fn the_quick_reproduction_reports_both_configurations_and_every_failure() {
    let out = std::env::temp_dir().join(format!("concord-reproduce-quick-{}", std::process::id()));
    let run = Command::new(env!("CARGO_BIN_EXE_xtask"))
        // This build, not the release build a dev-profile xtask hands benchmarks over to.
        .env("CONCORD_XTASK_IN_PLACE", "1")
        .args(["reproduce", "--quick", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    // The exit status agrees with stdout: non-zero exactly when a check failed, and then the
    // error lists as many failures as stdout shows.
    let shown = stdout.matches("[FAIL]").count();
    assert_eq!(run.status.success(), shown == 0, "{stdout}\n{stderr}");
    if shown > 0 {
        assert!(
            stderr.contains(&format!("{shown} check(s) failed")),
            "{stderr}"
        );
    }

    for name in BOTH_CONFIGURATIONS {
        let file = read(&out, name);
        assert_eq!(file["quick"], true);
        let configurations = &file["data"]["configurations"];
        assert_eq!(
            keys(configurations),
            BTreeSet::from(["default", "thesis"]),
            "{name}"
        );
        assert_eq!(
            keys(&configurations["thesis"]),
            keys(&configurations["default"]),
            "{name}: both configurations hold the same fields"
        );
        let judged: BTreeSet<&str> = file["checks"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|c| c["configuration"].as_str())
            .collect();
        assert_eq!(
            judged,
            BTreeSet::from(["default", "thesis"]),
            "{name}: each configuration is judged"
        );
    }
    let table4_4 = read(&out, "table4_4");
    for configuration in ["thesis", "default"] {
        let runs = &table4_4["data"]["configurations"][configuration]["runs"];
        assert_eq!(runs.as_array().unwrap().len(), 4, "{configuration}");
    }
    for check in table4_4["checks"].as_array().unwrap() {
        assert!(
            check["thesis"].as_str().unwrap().contains("of 25"),
            "{check}"
        );
    }

    // The files agree with stdout: a check that failed in a file was reported, and every
    // recorded value was shown.
    let (mut failed_in_files, mut recorded_in_files) = (0, 0);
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
            recorded_in_files += file["recorded"].as_array().unwrap().len();
        }
    }
    assert_eq!(shown, failed_in_files, "{stdout}");
    assert_eq!(
        stdout.matches("[recorded]").count(),
        recorded_in_files,
        "{stdout}"
    );
    assert!(recorded_in_files > 0);
    std::fs::remove_dir_all(&out).unwrap();
}
