//! `concord uncertainty` on a 1-D dataset with a conflicting region: the split network's
//! variance is far higher where demonstrations contradict each other, the JSON output has
//! the documented keys, and bad input exits with code 2.

use serde_json::Value;

mod common;
use common::run;

fn fixture() -> String {
    common::fixture("uncertainty/conflict_1d.csv")
}

fn json(extra: &[&str]) -> Value {
    let file = fixture();
    let mut args = vec!["uncertainty", file.as_str(), "--json"];
    args.extend_from_slice(extra);
    let (code, stdout, stderr) = run(&args);
    assert_eq!(code, Some(0), "{stderr}");
    serde_json::from_str(&stdout).expect("uncertainty --json prints JSON")
}

/// Per trajectory, the variances of its rows.
fn variances_by_trajectory(v: &Value) -> [Vec<f64>; 3] {
    let mut out = [Vec::new(), Vec::new(), Vec::new()];
    for p in v["predictions"].as_array().unwrap() {
        let t = p["trajectory"].as_u64().unwrap() as usize;
        out[t].push(p["variance"][0].as_f64().unwrap());
    }
    out
}

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn split_network_variance_is_high_where_demonstrations_conflict() {
    let v = json(&["--method", "split", "--seed", "3"]);
    for key in [
        "file",
        "method",
        "estimator",
        "seed",
        "epochs",
        "rows",
        "state_columns",
        "action_columns",
        "dimensions",
        "predictions",
    ] {
        assert!(v.get(key).is_some(), "no key {key}");
    }
    assert_eq!(v["method"], "split");
    assert_eq!(v["rows"], 26);
    assert_eq!(v["state_columns"], serde_json::json!(["x"]));
    assert_eq!(v["action_columns"], serde_json::json!(["a"]));
    let predictions = v["predictions"].as_array().unwrap();
    assert_eq!(predictions.len(), 26);
    for (i, p) in predictions.iter().enumerate() {
        assert_eq!(p["row"], i, "rows in file order");
        assert_eq!(p["mean"].as_array().unwrap().len(), 1);
    }
    let [clean, up, down] = variances_by_trajectory(&v);
    let conflict: Vec<f64> = up.iter().chain(&down).copied().collect();
    let ratio = conflict.iter().copied().fold(f64::INFINITY, f64::min) / median(&clean);
    assert!(
        ratio >= 10.0,
        "least conflicting variance / clean median = {ratio}"
    );
    // The mean of contradicting +1/-1 actions lies between them.
    for p in &predictions[16..] {
        assert!(p["mean"][0].as_f64().unwrap().abs() < 0.5, "{p}");
    }
    let d = &v["dimensions"][0];
    assert_eq!(d["name"], "a");
    assert!(d["max_variance"].as_f64().unwrap() >= d["median_variance"].as_f64().unwrap());
}

#[test]
fn same_seed_same_output_and_text_lists_the_conflicting_rows_first() {
    let a = json(&["--method", "anchored", "--epochs", "300", "--seed", "1"]);
    let b = json(&["--method", "anchored", "--epochs", "300", "--seed", "1"]);
    assert_eq!(a, b);
    assert_eq!(a["epochs"], 300);
    assert_eq!(a["estimator"], "anchored ensemble");
    let file = fixture();
    let (code, text, stderr) = run(&[
        "uncertainty",
        &file,
        "--method",
        "split",
        "--top",
        "3",
        "--quiet",
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(text.contains("split network on 26 rows"), "{text}");
    // The three highest-variance rows come from the conflicting trajectories 1 and 2.
    let listed: Vec<&str> = text
        .lines()
        .skip_while(|l| !l.contains("trajectory"))
        .skip(1)
        .take(3)
        .collect();
    assert_eq!(listed.len(), 3, "{text}");
    for line in listed {
        let trajectory = line.split_whitespace().nth(1).unwrap();
        assert!(trajectory == "1" || trajectory == "2", "{line}");
    }
}

#[test]
fn every_method_runs_and_bad_input_exits_with_code_2() {
    let file = fixture();
    for method in ["dropout", "ensemble"] {
        let v = json(&["--method", method, "--epochs", "50"]);
        assert_eq!(v["method"], method);
        assert!(v["predictions"][0]["variance"][0].as_f64().unwrap() > 0.0);
    }
    for args in [
        vec!["uncertainty", file.as_str(), "--method", "gaussian-process"],
        vec!["uncertainty", file.as_str()],
        vec![
            "uncertainty",
            file.as_str(),
            "--method",
            "split",
            "--epochs",
            "0",
        ],
        vec!["uncertainty", "does_not_exist.csv", "--method", "split"],
        vec![
            "uncertainty",
            file.as_str(),
            "--method",
            "split",
            "--actions",
            "nope",
        ],
    ] {
        let (code, stdout, stderr) = run(&args);
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        assert!(stdout.is_empty(), "{args:?}");
        assert!(!stderr.trim().is_empty(), "{args:?}");
    }
    let (_, _, stderr) = run(&["uncertainty", &file, "--method", "gp"]);
    assert!(
        stderr.contains("split, anchored, dropout, ensemble"),
        "{stderr}"
    );
}
