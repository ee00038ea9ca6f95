//! `cargo xtask reproduce --quick` for the uncertainty and conflict figures of Chapter 3 and
//! Appendix A: each writes a figure with its thesis panels, and every check passes.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

/// Each figure and its number of panels (thesis sub-figures).
const FIGURES: [(&str, usize); 10] = [
    ("fig3_3", 2),
    ("fig3_4", 2),
    ("fig3_5", 3),
    ("fig3_6", 4),
    ("fig3_7", 2),
    ("fig3_8", 2),
    ("figA_1", 3),
    ("figA_2", 3),
    ("figA_3", 4),
    ("figA_4", 4),
];

fn run(out: &Path, threads: &str) -> String {
    let run = Command::new(env!("CARGO_BIN_EXE_xtask"))
        // This build, not the release build a dev-profile xtask hands benchmarks over to.
        .env("CONCORD_XTASK_IN_PLACE", "1")
        .env("RAYON_NUM_THREADS", threads)
        .args(["reproduce", "--quick", "--out"])
        .arg(out)
        .arg("--only")
        .args(FIGURES.map(|(name, _)| name))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
    assert!(
        run.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    stdout
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap()
}

#[test]
fn the_chapter_3_figures_reproduce_with_passing_checks() {
    let out = std::env::temp_dir().join(format!("concord-figures3-{}", std::process::id()));
    let stdout = run(&out, "2");
    assert!(!stdout.contains("[FAIL]"), "{stdout}");
    for (name, panels) in FIGURES {
        let file: Value = serde_json::from_str(&read(&out.join(format!("{name}.json")))).unwrap();
        assert_eq!(file["name"], name);
        assert_eq!(file["quick"], true);
        let figure = &file["figure"];
        assert_eq!(figure["name"], name);
        let drawn = figure["panels"].as_array().unwrap();
        assert_eq!(drawn.len(), panels, "{name}");
        for panel in drawn {
            assert!(!panel["layers"].as_array().unwrap().is_empty(), "{name}");
            assert!(!panel["x"]["label"].as_str().unwrap().is_empty(), "{name}");
        }
        let checks = file["checks"].as_array().unwrap();
        assert!(checks.len() >= 3, "{name}: {checks:?}");
        for c in checks {
            assert_eq!(c["pass"], true, "{name}: {c}");
        }
    }
    // Every training point of the 1-D figures is drawn in red, as in the thesis.
    let fig3_3: Value = serde_json::from_str(&read(&out.join("fig3_3.json"))).unwrap();
    let red = fig3_3["figure"]["panels"][0]["layers"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["colour"] == "red")
        .unwrap();
    assert_eq!(red["x"].as_array().unwrap().len(), 20);

    // Fixed seeds: a second run, on one thread, writes the same files.
    let again = out.join("again");
    run(&again, "1");
    for (name, _) in FIGURES {
        let file = format!("{name}.json");
        assert_eq!(read(&out.join(&file)), read(&again.join(&file)), "{name}");
    }
    std::fs::remove_dir_all(&out).unwrap();
}
