//! `concord clean` round trip on the Obstacle2D fixture: the output differs from the input
//! exactly at the rows `OUT.changes.csv` lists, a second clean changes nothing, and the input
//! is never overwritten.

use std::collections::HashSet;
use std::ffi::OsStr;
use std::path::Path;

use concord_data::io::{ReadOptions, read};
use serde_json::Value;

mod common;
use common::{fixture, run};

/// The action columns' real range, and which state each action moves.
const SETTINGS: [&str; 6] = [
    "--continuous",
    "a_x=-1,1",
    "--continuous",
    "a_y=-1,1",
    "--velocity",
    "a_x=x,a_y=y",
];

fn clean(input: &str, output: &Path, extra: &[&str]) -> (Option<i32>, String, String) {
    let mut args: Vec<&OsStr> = vec![
        "clean".as_ref(),
        input.as_ref(),
        "-o".as_ref(),
        output.as_os_str(),
    ];
    args.extend(SETTINGS.iter().chain(extra).map(OsStr::new));
    run(&args)
}

/// `(row, dimension name)` of every line of a changes CSV.
fn listed_changes(path: &Path) -> HashSet<(usize, String)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("row,trajectory,dimension,old,new,cluster")
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().unwrap(), f[2].to_owned())
        })
        .collect()
}

#[test]
fn output_differs_from_input_exactly_at_the_listed_rows_and_a_second_pass_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("obstacle2d_demos.csv");
    let out = dir.path().join("clean.csv");
    let (code, stdout, stderr) = clean(&input, &out, &["--json"]);
    assert_eq!(code, Some(0), "{stderr}");
    let summary: Value = serde_json::from_str(&stdout).unwrap();
    let changes = listed_changes(&dir.path().join("clean.changes.csv"));
    assert!(!changes.is_empty());
    let report: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("clean.report.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(report["changes"].as_array().unwrap().len(), changes.len());

    // The lateral conflicts below the obstacle are almost all resolved.
    let lateral = &summary["before_after"]["dimensions"][0];
    assert_eq!(lateral["name"], "a_x");
    let (before, after) = (
        lateral["pairs_before"].as_u64().unwrap(),
        lateral["remaining"].as_u64().unwrap(),
    );
    assert!(
        before > 50 && after * 10 < before,
        "pairs {before} -> {after}"
    );

    let options = ReadOptions::default();
    let original = read(&input, &options).unwrap();
    let cleaned = read(&out, &options).unwrap();
    assert_eq!(cleaned.states(), original.states());
    assert_eq!(cleaned.trajectory(), original.trajectory());
    let mut differing = HashSet::new();
    for r in 0..original.len() {
        for (k, name) in original.action_names().iter().enumerate() {
            if original.actions().get(r, k) != cleaned.actions().get(r, k) {
                differing.insert((original.original_row()[r], name.clone()));
            }
        }
    }
    assert_eq!(differing, changes);

    let again = dir.path().join("again.csv");
    let (code, _, stderr) = clean(out.to_str().unwrap(), &again, &[]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(listed_changes(&dir.path().join("again.changes.csv")).is_empty());
}

#[test]
fn iterative_mode_reports_every_pass() {
    let dir = tempfile::tempdir().unwrap();
    let (code, stdout, stderr) = clean(
        &fixture("obstacle2d_demos.csv"),
        &dir.path().join("it.json"),
        &["--iterative", "--detector", "cva", "--json"],
    );
    assert_eq!(code, Some(0), "{stderr}");
    let summary: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(summary["passes"].as_array().unwrap().len(), 20);
    // Written in the format the extension names.
    let data = read(dir.path().join("it.json"), &ReadOptions::default()).unwrap();
    assert_eq!(data.len(), 1027);
}

#[test]
fn refuses_to_overwrite_its_input_and_rejects_bad_settings() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("demos.csv");
    std::fs::copy(fixture("obstacle2d_demos.csv"), &input).unwrap();
    let before = std::fs::read(&input).unwrap();
    let (code, _, stderr) = clean(input.to_str().unwrap(), &input, &["--detector", "cva"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert_eq!(std::fs::read(&input).unwrap(), before);

    let out = dir.path().join("out.csv");
    for bad in [
        &["--threshold", "1.5"][..],
        &["--threshold", "high"],
        &["--mf", "0"],
        &["--radius=-1"],
    ] {
        let (code, _, stderr) = clean(input.to_str().unwrap(), &out, bad);
        assert_eq!(code, Some(2), "{bad:?}: {stderr}");
        assert!(stderr.starts_with("concord: error:"), "{stderr}");
    }
    let (code, _, stderr) = clean(
        input.to_str().unwrap(),
        &out,
        &["--resolution", "thesis", "--detector", "classifier"],
    );
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("discrete"), "{stderr}");
}

/// Per `(cluster, dimension)` of a changes CSV, how many distinct new values it wrote.
fn labels_per_class(path: &Path) -> Vec<usize> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut labels: std::collections::BTreeMap<(String, String), HashSet<String>> =
        Default::default();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        labels
            .entry((f[5].to_owned(), f[2].to_owned()))
            .or_default()
            .insert(f[4].to_owned());
    }
    labels.values().map(HashSet::len).collect()
}

#[test]
fn single_replacement_writes_one_label_per_class_where_split_writes_two() {
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("obstacle2d_demos.csv");
    let mut labels = Vec::new();
    for replacement in ["split", "single"] {
        let out = dir.path().join(format!("{replacement}.csv"));
        let (code, _, stderr) = clean(
            &input,
            &out,
            &["--resolution", "thesis", "--replacement", replacement],
        );
        assert_eq!(code, Some(0), "{stderr}");
        labels.push(labels_per_class(
            &dir.path().join(format!("{replacement}.changes.csv")),
        ));
    }
    let (split, single) = (&labels[0], &labels[1]);
    assert!(split.contains(&2), "split: {split:?}");
    assert!(
        !single.is_empty() && single.iter().all(|&n| n == 1),
        "single: {single:?}"
    );
}

#[test]
fn drops_remove_exactly_the_reported_rows_and_episodes() {
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("obstacle2d_demos.csv");
    let original = read(Path::new(&input), &ReadOptions::default()).unwrap();
    let run_with = |strategy: &str| {
        let out = dir.path().join(format!("{strategy}.csv"));
        let (code, stdout, stderr) = clean(&input, &out, &["--resolve", strategy, "--json"]);
        assert_eq!(code, Some(0), "{stderr}");
        let summary: Value = serde_json::from_str(&stdout).unwrap();
        let kept = read(&out, &ReadOptions::default()).unwrap();
        (summary, kept)
    };
    let (summary, kept) = run_with("drop-segments");
    let r = &summary["resolve"];
    assert_eq!(r["strategy"], "drop-segments", "{summary}");
    let dropped = r["dropped_rows"].as_u64().unwrap() as usize;
    assert!(dropped > 0, "{summary}");
    assert_eq!(kept.len() + dropped, original.len());
    // Kept rows keep their actions: nothing is rewritten under a drop.
    assert_eq!(summary["before_after"]["invented"], 0);

    let (summary, kept) = run_with("drop-episodes");
    let r = &summary["resolve"];
    let episodes: Vec<u64> = r["dropped_episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_u64().unwrap())
        .collect();
    assert!(!episodes.is_empty(), "{summary}");
    let listed: Vec<String> = episodes.iter().map(u64::to_string).collect();
    assert_eq!(
        r["lerobot_episode_indices"],
        format!("[{}]", listed.join(", "))
    );
    // A CSV output keeps the kept rows only: the episodes are still to be deleted in LeRobot.
    assert_eq!(r["episodes_deleted_in_output"], false);
    assert!(
        kept.trajectory()
            .iter()
            .all(|t| !episodes.contains(&u64::from(*t)))
    );
    let removed = original
        .trajectory()
        .iter()
        .filter(|t| episodes.contains(&u64::from(**t)))
        .count();
    assert_eq!(kept.len() + removed, original.len());
    // The episode table lists who conflicts with whom, strongest first.
    let table = summary["episode_conflicts"].as_array().unwrap();
    assert!(!table.is_empty());
    assert!(
        table
            .windows(2)
            .all(|w| w[0]["pairs"].as_u64() >= w[1]["pairs"].as_u64())
    );
}

/// `concord clean DATASET -o OUT_DIR --resolve ...` on a LeRobot dataset.
fn clean_lerobot(dataset: &str, out: &Path, resolve: &str) -> (Option<i32>, String, String) {
    run(&[
        "clean".as_ref(),
        dataset.as_ref(),
        "-o".as_ref(),
        out.as_os_str(),
        "--resolve".as_ref(),
        resolve.as_ref(),
    ])
}

#[test]
fn a_lerobot_dataset_drops_episodes_into_a_renumbered_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let dataset = fixture("formats/lerobot_v30");
    let out = dir.path().join("cleaned");
    let (code, stdout, stderr) = clean_lerobot(&dataset, &out, "drop-episodes");
    assert_eq!(code, Some(0), "{stderr}");
    // Concord deleted the episodes itself: no lerobot command to run.
    assert!(
        stdout.contains("renumbered as LeRobot's delete_episodes"),
        "{stdout}"
    );
    assert!(!stdout.contains("lerobot-edit-dataset"), "{stdout}");
    let report: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("cleaned.report.json")).unwrap(),
    )
    .unwrap();
    let dropped: Vec<u32> = report["resolve"]["dropped_episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d.as_u64().unwrap() as u32)
        .collect();
    assert!(!dropped.is_empty(), "the fixture's episodes conflict");
    assert_eq!(report["resolve"]["episodes_deleted_in_output"], true);
    // The output is a dataset of the kept episodes, numbered 0, 1, ..
    let options = ReadOptions::default();
    let original = read(Path::new(&dataset), &options).unwrap();
    let kept = read(&out, &options).unwrap();
    let kept_rows: Vec<usize> = (0..original.len())
        .filter(|&r| !dropped.contains(&original.trajectory()[r]))
        .collect();
    assert_eq!(kept.len(), kept_rows.len());
    assert_eq!(
        kept.states(),
        original.select_rows(&kept_rows).unwrap().states()
    );
    let episodes = 6 - dropped.len();
    assert_eq!(
        kept.trajectory_ids(),
        (0..episodes as u32).collect::<Vec<_>>()
    );
    let info: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("meta/info.json")).unwrap())
            .unwrap();
    assert_eq!(info["total_episodes"], episodes);
    assert_eq!(info["total_frames"], kept.len());
    // `concord verify` checks the dataset against the report.
    let (code, _, stderr) = run(&["verify".as_ref(), out.as_os_str()]);
    assert_eq!(code, Some(0), "{stderr}");
}

#[test]
fn a_lerobot_dataset_refuses_drop_segments_and_v21_drop_episodes_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cleaned");
    for (dataset, resolve, says) in [
        (
            "formats/lerobot_v30",
            "drop-segments",
            "cuts stretches out of episodes",
        ),
        (
            "formats/lerobot_v21",
            "drop-episodes",
            "convert_dataset_v21_to_v30",
        ),
    ] {
        let (code, _, stderr) = clean_lerobot(&fixture(dataset), &out, resolve);
        assert_eq!(code, Some(2), "{stderr}");
        assert!(stderr.contains(says), "{stderr}");
        assert!(
            stderr.contains("write the kept rows to a .csv or .json"),
            "{stderr}"
        );
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(!out.exists(), "refused before any work");
    }

    let kept = dir.path().join("kept.csv");
    let (code, stdout, stderr) =
        clean_lerobot(&fixture("formats/lerobot_v30"), &kept, "drop-segments");
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stdout.contains("drop-segments"), "{stdout}");
    assert!(read(&kept, &ReadOptions::default()).unwrap().len() < 305);
}
