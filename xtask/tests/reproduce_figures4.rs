//! `cargo xtask reproduce --quick` for the Option Class figures and Tables 4.1/4.2: every
//! file is written with its figure's panels (the shared ones once, then each configuration's)
//! or, for a table, its rows per configuration; every world panel carries its obstacle, every
//! after-panel its changed rows; and the exit status says whether a check failed.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

/// Each reproduction and its figure's panel count (`None`: a table).
const EXPECTED: [(&str, Option<usize>); 11] = [
    ("fig4_3", None),
    ("fig4_5", Some(10)),
    ("fig4_6", Some(10)),
    ("fig4_7", Some(10)),
    ("fig4_8", Some(11)),
    ("fig4_9", Some(10)),
    ("fig4_11", Some(14)),
    ("figB_1", Some(9)),
    ("figB_2", Some(9)),
    ("table4_1", None),
    ("table4_2", None),
];

fn read(dir: &Path, name: &str) -> Value {
    let text = std::fs::read_to_string(dir.join(format!("{name}.json")))
        .unwrap_or_else(|e| panic!("{name}.json: {e}"));
    serde_json::from_str(&text).unwrap()
}

#[test]
fn the_option_class_figures_and_tables_reproduce() {
    let out =
        std::env::temp_dir().join(format!("concord-reproduce-figures4-{}", std::process::id()));
    let run = Command::new(env!("CARGO_BIN_EXE_xtask"))
        // This build, not the release build a dev-profile xtask hands benchmarks over to.
        .env("CONCORD_XTASK_IN_PLACE", "1")
        .args(["reproduce", "--quick", "--out"])
        .arg(&out)
        .arg("--only")
        .args(EXPECTED.iter().map(|(n, _)| *n))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert_eq!(
        run.status.success(),
        !stdout.contains("[FAIL]"),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    for (name, panels) in EXPECTED {
        let file = read(&out, name);
        assert_eq!(file["quick"], true, "{name}");
        let checks = file["checks"].as_array().unwrap();
        assert!(checks.len() >= 2, "{name}: {checks:?}");
        for c in checks {
            assert!(
                c["pass"].is_boolean() && !c["bar"].as_str().unwrap().is_empty(),
                "{name}: {c}"
            );
        }
        let configurations = &file["data"]["configurations"];
        match (name, panels) {
            // One density panel per option class of each configuration.
            ("fig4_3", _) => {
                let classes: usize = ["thesis", "default"]
                    .iter()
                    .map(|c| configurations[c]["classes"].as_array().unwrap().len())
                    .sum();
                assert_eq!(file["figure"]["panels"].as_array().unwrap().len(), classes);
            }
            (_, Some(n)) => {
                let figure = &file["figure"];
                let drawn = figure["panels"].as_array().unwrap();
                assert_eq!(drawn.len(), n, "{name}");
                for p in drawn {
                    assert!(!p["x"]["label"].as_str().unwrap().is_empty(), "{name}: {p}");
                    assert!(!p["y"]["label"].as_str().unwrap().is_empty(), "{name}: {p}");
                    let layers = p["layers"].as_array().unwrap();
                    let labelled = |start: &str| {
                        layers
                            .iter()
                            .any(|l| l["label"].as_str().unwrap().starts_with(start))
                    };
                    let title = p["title"].as_str().unwrap();
                    // TwoGoal1D (fig4_5) is a line without an obstacle.
                    if name != "fig4_5" {
                        assert!(labelled("obstacle") || labelled("box"), "{name}: {title}");
                    }
                    let after = [
                        "(e) corrected",
                        "after pass",
                        "corrected after",
                        "(g) corrected",
                        "(h) corrected",
                    ];
                    if after.iter().any(|a| title.contains(a)) && name != "fig4_5" {
                        assert!(labelled("changed rows"), "{name}: {title}");
                    }
                }
            }
            (_, None) => {
                assert!(file["figure"].is_null(), "{name}");
                for c in ["thesis", "default"] {
                    let rows = configurations[c]["rows"].as_array().unwrap();
                    assert_eq!(rows.len(), 2, "{name} {c}");
                }
            }
        }
    }
    // Same command, same files: a second run writes identical JSON.
    let again = out.with_extension("again");
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        // This build, not the release build a dev-profile xtask hands benchmarks over to.
        .env("CONCORD_XTASK_IN_PLACE", "1")
        .args([
            "reproduce",
            "--quick",
            "--only",
            "fig4_6",
            "table4_1",
            "--out",
        ])
        .arg(&again)
        .output()
        .unwrap();
    for name in ["fig4_6", "table4_1"] {
        assert_eq!(read(&out, name), read(&again, name), "{name}");
    }
    std::fs::remove_dir_all(&out).unwrap();
    std::fs::remove_dir_all(&again).unwrap();
}
