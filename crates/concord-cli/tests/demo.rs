//! `concord demo`: the cleaned agent beats the dirty one, every strategy is in the table,
//! and every file it names exists, its plots included (with the changed rows marked).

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
        [
            "raw",
            "relabel",
            "drop-segments",
            "drop-episodes",
            "episode"
        ]
        .iter()
        .all(|name| stdout.contains(name)),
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
    // A second demo into the same directory replaces nothing without --force, and says so
    // before any work.
    let before = std::fs::read(out.join("summary.json")).unwrap();
    let (code, _, stderr) = run(&["demo".as_ref(), "--out".as_ref(), out.as_os_str()]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("pass --force"), "{stderr}");
    assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), before);
    // The plots: SVG documents showing the arena with its obstacle, labelled axes, the
    // colour bar of each coloured panel and the rollouts' legend.
    for (svg, texts) in [
        (
            "demonstrations.svg",
            &[
                "(a) raw demonstrations",
                "(b) relabel",
                "changed rows (",
                "state x",
                "state y",
                "lateral action a_x",
            ][..],
        ),
        (
            "conflict.svg",
            &["conflict value (a_x)", "conflict value (a_y)"][..],
        ),
        (
            "rollouts.svg",
            &["(b) trained on relabel data", "success ("][..],
        ),
    ] {
        assert!(
            names.split(", ").any(|n| n == svg),
            "{svg} not named in {wrote}"
        );
        let text = std::fs::read_to_string(out.join(svg)).unwrap();
        assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"));
        for expected in texts.iter().chain(&["obstacle"]) {
            assert!(text.contains(expected), "{svg} lacks {expected:?}");
        }
    }
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let (dirty, clean) = (&summary["dirty"], &summary["cleaned"]);
    let count = |e: &Value, key: &str| {
        e[key]
            .as_u64()
            .unwrap_or_else(|| panic!("{key} is not a count: {summary}"))
    };
    let reward = |e: &Value| {
        e["mean_reward"]
            .as_f64()
            .unwrap_or_else(|| panic!("mean_reward is not a number: {summary}"))
    };
    assert!(
        count(clean, "successes") >= count(dirty, "successes"),
        "{summary}"
    );
    assert!(reward(clean) > reward(dirty), "{summary}");
    assert_eq!(summary["conflict_metric"]["remaining"], 0, "{summary}");
    assert_eq!(summary["conflict_metric"]["invented"], 0, "{summary}");
    let strategies = summary["strategies"].as_array().expect("strategies");
    assert_eq!(strategies.len(), 4, "{summary}");
    assert!(summary["episode_conflicts"].is_array(), "{summary}");
}
