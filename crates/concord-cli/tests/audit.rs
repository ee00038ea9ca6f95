//! `concord audit` on the Obstacle2D fixture: a report whose HTML references only files that
//! exist, an `audit.json` with the documented keys in which the lateral action conflicts more
//! than the forward one, a `points.csv` with every row, an input left as it was, and exit
//! code 2 on bad input.

use std::collections::{BTreeMap, BTreeSet};
use std::ffi::OsStr;
use std::path::Path;
use std::process::Command;

use serde_json::Value;

mod common;
use common::{fixture, run};

/// The README's settings for this fixture, and a short network schedule to stay fast.
const SETTINGS: [&str; 7] = [
    "--continuous",
    "a_x=-1,1",
    "--continuous",
    "a_y=-1,1",
    "--epochs",
    "50",
    "--quiet",
];

fn args<'a>(input: &'a Path, report: &'a Path) -> Vec<&'a OsStr> {
    let mut args: Vec<&OsStr> = vec![
        "audit".as_ref(),
        input.as_os_str(),
        "--report".as_ref(),
        report.as_os_str(),
    ];
    args.extend(SETTINGS.iter().map(OsStr::new));
    args
}

fn audit(input: &Path, report: &Path) -> (Option<i32>, String, String) {
    run(&args(input, report))
}

/// [`audit`] with rayon's global pool at `threads` threads.
fn audit_on_threads(input: &Path, report: &Path, threads: &str) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_concord"))
        .args(args(input, report))
        .env("RAYON_NUM_THREADS", threads)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `points.csv` as one map of column name to field per line (the fixture's names hold no
/// comma, so a plain split reads it).
fn points_csv(path: &Path) -> Vec<BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|line| {
            let fields: Vec<&str> = line.split(',').collect();
            assert_eq!(fields.len(), header.len(), "{line}");
            header
                .iter()
                .zip(fields)
                .map(|(h, f)| ((*h).to_owned(), f.to_owned()))
                .collect()
        })
        .collect()
}

fn files_in(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

/// Every `href="..."` and `src="..."` of an HTML text.
fn references(html: &str) -> Vec<String> {
    let mut out = Vec::new();
    for attribute in ["href=\"", "src=\""] {
        for (at, _) in html.match_indices(attribute) {
            let rest = &html[at + attribute.len()..];
            out.push(rest[..rest.find('"').unwrap()].to_owned());
        }
    }
    out
}

fn number(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn writes_a_consistent_report_and_leaves_the_input_alone() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("demos.csv");
    std::fs::copy(fixture("obstacle2d_demos.csv"), &input).unwrap();
    let before = std::fs::read(&input).unwrap();
    let report = dir.path().join("audit").join("nested");
    let (code, stdout, stderr) = audit_on_threads(&input, &report, "1");
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stdout.contains("index.html"), "{stdout}");

    // Only the report directory was added, and the input is byte for byte the same.
    assert_eq!(std::fs::read(&input).unwrap(), before);
    assert_eq!(
        files_in(dir.path()),
        BTreeSet::from(["audit".to_owned(), "demos.csv".to_owned()])
    );

    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    let links = references(&html);
    for name in [
        "audit.json",
        "points.csv",
        "conflict.svg",
        "uncertainty.svg",
        "clusters.svg",
        "histograms.svg",
    ] {
        assert!(links.iter().any(|l| l == name), "index.html lacks {name}");
    }
    for link in links.iter().filter(|l| !l.starts_with('#')) {
        assert!(report.join(link).is_file(), "index.html names {link}");
    }

    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("audit.json")).unwrap()).unwrap();
    // The published schema (docs/audit.md), pinned: every key, nothing renamed or lost.
    let keys = |v: &Value| -> BTreeSet<String> { v.as_object().unwrap().keys().cloned().collect() };
    let set =
        |names: &[&str]| -> BTreeSet<String> { names.iter().map(|s| (*s).to_owned()).collect() };
    assert_eq!(json["schema_version"], 3);
    assert_eq!(
        keys(&json),
        set(&[
            "schema_version",
            "file",
            "rows",
            "trajectories",
            "state_columns",
            "action_columns",
            "plot_axes",
            "conflict",
            "uncertainty",
            "option_classes",
            "files",
            "output_set",
        ])
    );
    let dimension = &json["conflict"]["dimensions"][0];
    assert_eq!(
        keys(dimension),
        set(&[
            "name",
            "action_range",
            "matrix_mean",
            "max",
            "mean_point_max",
            "top_pairs"
        ])
    );
    assert_eq!(
        keys(&dimension["top_pairs"][0]),
        set(&[
            "i",
            "j",
            "conflict",
            "original_i",
            "original_j",
            "trajectory_i",
            "trajectory_j"
        ])
    );
    let classes = &json["option_classes"];
    assert_eq!(
        keys(classes),
        set(&[
            "detector",
            "mean_nn_distance",
            "eps",
            "channels",
            "would_change",
            "classes"
        ])
    );
    assert_eq!(
        keys(&classes["channels"][0]),
        set(&[
            "dimensions",
            "threshold",
            "selected",
            "hysteresis_added",
            "clusters",
            "classes",
            "changed"
        ])
    );
    assert_eq!(
        keys(&classes["classes"][0]),
        set(&[
            "id",
            "dimensions",
            "rows",
            "trajectories",
            "fringe_rows",
            "histogram",
            "label",
            "rejected",
            "reason",
            "scores",
            "would_change",
            "changes",
        ])
    );
    assert_eq!(
        keys(&classes["classes"][0]["scores"]),
        set(&["min", "mean", "max"])
    );
    assert_eq!(
        keys(&classes["classes"][0]["histogram"][0][0]),
        set(&["low", "high", "count"])
    );
    assert_eq!(json["rows"], 1027);
    assert_eq!(json["trajectories"], 20);
    assert_eq!(json["action_columns"], serde_json::json!(["a_x", "a_y"]));
    assert_eq!(
        json["plot_axes"],
        serde_json::json!({"x": "x", "y": "y", "weights": null})
    );
    let plots: BTreeSet<String> = json["files"]["plots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap().to_owned())
        .collect();
    let mut written = files_in(&report);
    assert_eq!(keys(&json["files"]), set(&["html", "points", "plots"]));
    assert_eq!(json["files"]["points"], "points.csv");
    assert!(
        written.remove("audit.json")
            && written.remove("index.html")
            && written.remove("points.csv")
            && written.remove(".audit.json.concord.lock"),
        "{written:?}"
    );
    assert_eq!(plots, written, "files.plots lists exactly the SVGs written");
    for plot in &plots {
        let svg = std::fs::read_to_string(report.join(plot)).unwrap();
        assert!(
            svg.contains("<svg") && svg.trim_end().ends_with("</svg>"),
            "{plot}"
        );
    }

    // The lateral action conflicts below the obstacle; the forward one barely does.
    let conflict = &json["conflict"]["dimensions"];
    let (lateral, forward) = (&conflict[0], &conflict[1]);
    assert_eq!(lateral["name"], "a_x");
    assert_eq!(lateral["action_range"], serde_json::json!([-1.0, 1.0]));
    assert!(
        number(&lateral["matrix_mean"]) > 1.5 * number(&forward["matrix_mean"]),
        "{conflict}"
    );
    assert!(number(&lateral["max"]) > 2.0 * number(&forward["max"]));
    let variance = &json["uncertainty"]["dimensions"];
    assert!(number(&variance[0]["mean_variance"]) > number(&variance[1]["mean_variance"]));
    assert_eq!(json["uncertainty"]["method"], "split");
    // The network is trained once, inside the Option Class step, and is the one `concord
    // uncertainty --method split` trains with the same settings: every prediction agrees.
    let mut args = vec![
        "uncertainty",
        input.to_str().unwrap(),
        "--method",
        "split",
        "--json",
    ];
    args.extend(SETTINGS);
    let (code, stdout, stderr) = run(&args);
    assert_eq!(code, Some(0), "{stderr}");
    let alone: Value = serde_json::from_str(&stdout).unwrap();
    let predictions = alone["predictions"].as_array().unwrap();
    assert_eq!(alone["estimator"], json["uncertainty"]["estimator"]);

    // Per point: one column per field and action column, the same predictions as `concord
    // uncertainty` to the last digit, and the class memberships match the classes.
    let points = points_csv(&report.join("points.csv"));
    assert_eq!(points.len(), 1027);
    let mut columns = vec!["row", "trajectory", "step"]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
    for field in [
        "max_conflict",
        "conflict_partner",
        "mean",
        "variance",
        "class",
    ] {
        columns.extend(["a_x", "a_y"].map(|a| format!("{field}.{a}")));
    }
    let first_line = std::fs::read_to_string(report.join("points.csv")).unwrap();
    assert_eq!(first_line.lines().next().unwrap(), columns.join(","));
    let value = |p: &BTreeMap<String, String>, key: &str| -> f64 { p[key].parse().unwrap() };
    for (i, p) in points.iter().enumerate() {
        assert_eq!(p["row"], i.to_string());
        assert!(value(p, "variance.a_x") >= 0.0);
        assert!(value(p, "max_conflict.a_x") >= 0.0);
        assert_eq!(p["row"], predictions[i]["row"].to_string());
        for (k, a) in ["a_x", "a_y"].iter().enumerate() {
            for field in ["mean", "variance"] {
                assert_eq!(
                    value(p, &format!("{field}.{a}")),
                    number(&predictions[i][field][k]),
                    "{field} of row {i}"
                );
            }
        }
        let partner = &p["conflict_partner.a_x"];
        assert!(partner.is_empty() || partner.parse::<usize>().unwrap() < 1027);
    }
    let classes = &json["option_classes"];
    let list = classes["classes"].as_array().unwrap();
    assert!(
        !list.is_empty(),
        "the lateral conflict forms an option class"
    );
    let mut would_change = 0;
    for class in list {
        assert_eq!(class["dimensions"], serde_json::json!(["a_x"]));
        let id = class["id"].as_u64().unwrap().to_string();
        let rows: BTreeSet<u64> = class["rows"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r.as_u64().unwrap())
            .collect();
        let members: BTreeSet<u64> = points
            .iter()
            .filter(|p| p["class.a_x"] == id)
            .map(|p| p["row"].parse().unwrap())
            .collect();
        assert_eq!(rows, members);
        let changes = class["changes"].as_array().unwrap();
        assert_eq!(class["would_change"], changes.len());
        for change in changes {
            assert!(rows.contains(&change["row"].as_u64().unwrap()));
            assert_ne!(change["old"], change["new"]);
            // What would change is the file's value now.
            let row = change["row"].as_u64().unwrap() as usize;
            let line = String::from_utf8_lossy(&before)
                .lines()
                .nth(row + 1)
                .unwrap()
                .to_owned();
            let a_x: f64 = line.split(',').nth(4).unwrap().parse().unwrap();
            assert_eq!(a_x, number(&change["old"]), "row {row}");
        }
        would_change += changes.len();
    }
    assert!(would_change > 0);
    assert_eq!(classes["would_change"], would_change);

    // A second audit into the same directory replaces nothing without --force.
    let (code, _, stderr) = audit_on_threads(&input, &report, "1");
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("audit.json already exists there; pass --force"),
        "{stderr}"
    );

    // The same seed gives the same report, on any number of threads.
    let again = dir.path().join("again");
    let (code, _, stderr) = audit_on_threads(&input, &again, "2");
    assert_eq!(code, Some(0), "{stderr}");
    for file in ["audit.json", "points.csv"] {
        assert_eq!(
            std::fs::read(report.join(file)).unwrap(),
            std::fs::read(again.join(file)).unwrap(),
            "{file}"
        );
    }

    // The files are one output set sealed by audit.json: whole, `concord verify` says so;
    // a changed member, it names the file.
    let listed: BTreeSet<String> = json["output_set"]["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["path"].as_str().unwrap().to_owned())
        .collect();
    let mut members = plots.clone();
    members.extend(["points.csv".to_owned(), "index.html".to_owned()]);
    assert_eq!(listed, members);
    let (code, stdout, stderr) = run(&["verify".as_ref(), report.as_os_str()]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stdout.contains("the output set is whole"), "{stdout}");
    std::fs::write(report.join("points.csv"), "row\n").unwrap();
    let (code, _, stderr) = run(&["verify".as_ref(), report.as_os_str()]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("points.csv: differs from its report"),
        "{stderr}"
    );
}

/// The fixture with two more state columns in front, a clock and the trajectory's context:
/// the first two columns no longer see the lateral conflict, the audit's plane still does.
#[test]
fn wide_states_are_drawn_across_the_conflict() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("wide.csv");
    let text = std::fs::read_to_string(fixture("obstacle2d_demos.csv")).unwrap();
    let mut lines = text.lines();
    let mut wide = String::from("trajectory,step,clock,context,x,y,a_x,a_y\n");
    assert_eq!(lines.next(), Some("trajectory,step,x,y,a_x,a_y"));
    for line in lines {
        let (trajectory, rest) = line.split_once(',').unwrap();
        let (step, rest) = rest.split_once(',').unwrap();
        let clock = step.parse::<f64>().unwrap() / 100.0;
        let context = 0.01 * trajectory.parse::<f64>().unwrap();
        wide.push_str(&format!("{trajectory},{step},{clock},{context},{rest}\n"));
    }
    std::fs::write(&input, wide).unwrap();
    let report = dir.path().join("report");
    let (code, _, stderr) = audit(&input, &report);
    assert_eq!(code, Some(0), "{stderr}");
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("audit.json")).unwrap()).unwrap();
    assert_eq!(
        json["state_columns"],
        serde_json::json!(["clock", "context", "x", "y"])
    );
    let axes = &json["plot_axes"];
    let across: Vec<f64> = axes["weights"]["x"]
        .as_array()
        .unwrap()
        .iter()
        .map(number)
        .collect();
    assert_eq!(across.len(), 4);
    // Across is the lateral position, where the two sides part; the context never moves.
    assert!(across[2] > 0.9, "{axes}");
    assert!(across[1].abs() < 1e-9, "{axes}");
    assert!(
        axes["x"].as_str().unwrap().starts_with("across: "),
        "{axes}"
    );
    assert!(axes["y"].as_str().unwrap().starts_with("along: "), "{axes}");
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    assert!(html.contains("where two options part"), "{html}");
}

#[test]
fn bad_input_exits_with_code_2_and_one_line_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    let bad = common::fixtures().join("bad").join("ragged.csv");
    // Without the fixture's settings: their columns are not this file's.
    let (code, _, stderr) = run(&[
        "audit".as_ref(),
        bad.as_os_str(),
        "--report".as_ref(),
        report.as_os_str(),
        "--quiet".as_ref(),
    ]);
    assert_eq!(code, Some(2), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains(&format!(
            "{}:3: 4 field(s), but the header has 5",
            bad.display()
        )),
        "{stderr}"
    );
    assert!(!report.exists(), "nothing is written for a bad input");

    let missing = dir.path().join("no_such_file.csv");
    let (code, _, stderr) = audit(&missing, &report);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!("{}: cannot read", missing.display())),
        "{stderr}"
    );

    // A report directory that is a file, and a report that would replace the input.
    let input = Path::new(&fixture("obstacle2d_demos.csv")).to_path_buf();
    let (code, _, stderr) = audit(&input, &input);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("not a directory"), "{stderr}");
    let inside = dir.path().join("audit.json");
    std::fs::copy(fixture("obstacle2d_demos.json"), &inside).unwrap();
    let before = std::fs::read(&inside).unwrap();
    let (code, _, stderr) = audit(&inside, dir.path());
    assert_eq!(code, Some(2), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains(&format!(
            "--report {}: audit.json there would replace the input {}",
            dir.path().display(),
            inside.display()
        )),
        "{stderr}"
    );
    // audit has no --force to suggest.
    assert!(!stderr.contains("--force"), "{stderr}");
    assert_eq!(std::fs::read(&inside).unwrap(), before);
}

/// An audit that finds no class draws no histograms: run with `--force` into an earlier
/// report, it removes that report's `histograms.svg` in the same commit, and the directory
/// verifies.
#[test]
fn a_plot_not_drawn_again_goes_with_the_set() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    let (code, _, stderr) = audit(Path::new(&fixture("obstacle2d_demos.csv")), &report);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(report.join("histograms.svg").is_file());

    // Four demonstrators side by side, all going straight up: nothing conflicts.
    let calm = dir.path().join("calm.csv");
    let mut text = String::from("trajectory,step,x,y,a_x,a_y\n");
    for t in 0..4 {
        for s in 0..30 {
            let (x, y) = (0.1 * f64::from(t), 0.03 * f64::from(s));
            text.push_str(&format!("{t},{s},{x},{y},0,1\n"));
        }
    }
    std::fs::write(&calm, text).unwrap();
    let mut again = args(&calm, &report);
    again.push("--force".as_ref());
    let (code, _, stderr) = run(&again);
    assert_eq!(code, Some(0), "{stderr}");
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("audit.json")).unwrap()).unwrap();
    assert_eq!(json["option_classes"]["classes"], serde_json::json!([]));
    assert!(!report.join("histograms.svg").exists());
    let (code, _, stderr) = run(&["verify".as_ref(), report.as_os_str()]);
    assert_eq!(code, Some(0), "{stderr}");
}
