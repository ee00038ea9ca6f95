//! `concord demo`: the cleaned agent beats the dirty one, and every file it names exists.

use serde_json::Value;

mod common;
use common::run;

#[test]
fn the_cleaned_agent_beats_the_dirty_one_and_the_named_files_exist() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let (code, stdout, stderr) = run(&["demo".as_ref(), "--out".as_ref(), out.as_os_str()]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        stdout.contains("dirty data") && stdout.contains("cleaned data"),
        "{stdout}"
    );
    let wrote = stdout
        .lines()
        .find(|l| l.starts_with("wrote "))
        .expect("a 'wrote' line");
    let names = wrote
        .trim_start_matches("wrote ")
        .split(" in ")
        .next()
        .unwrap();
    for name in names.split(", ") {
        assert!(out.join(name).is_file(), "{name} missing");
    }
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let (dirty, clean) = (&summary["dirty"], &summary["cleaned"]);
    assert!(
        clean["successes"].as_u64() >= dirty["successes"].as_u64(),
        "{summary}"
    );
    assert!(
        clean["mean_reward"].as_f64() > dirty["mean_reward"].as_f64(),
        "{summary}"
    );
    assert_eq!(summary["conflict_metric"]["remaining"], 0, "{summary}");
}
