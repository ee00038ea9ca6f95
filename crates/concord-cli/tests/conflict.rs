//! `concord conflict` on the hand-made `fixtures/conflict/steer.csv`, whose conflicts can be
//! worked out by hand (see `fixtures/conflict/README.md`), and on bad input.

use serde_json::Value;

mod common;
use common::{fixture, run};

fn conflict_json(extra: &[&str]) -> Value {
    let file = fixture("conflict/steer.csv");
    let mut args = vec!["conflict", file.as_str(), "--json"];
    args.extend_from_slice(extra);
    let (code, stdout, stderr) = run(&args);
    assert_eq!(code, Some(0), "{stderr}");
    serde_json::from_str(&stdout).expect("conflict --json prints JSON")
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn assert_close(a: f64, b: f64) {
    assert!(
        (a - b).abs() <= 1e-12 * a.abs().max(b.abs()),
        "{a:e} vs {b:e}"
    );
}

#[test]
fn json_has_the_documented_keys_and_the_hand_computed_values() {
    let v = conflict_json(&[]);
    assert_eq!(v["sigma"], 0.1);
    assert_eq!(v["rows"], 6);
    assert_eq!(v["mode"], "exact");
    assert_eq!(v["tolerance"], Value::Null);
    assert_eq!(v["evaluated_pairs"], 15);
    assert_eq!(v["joint"], Value::Null);
    let dims = v["dimensions"].as_array().unwrap();
    assert_eq!(dims.len(), 2);
    for d in dims {
        for key in [
            "name",
            "matrix_mean",
            "max",
            "point_max",
            "point_partner",
            "point_mean",
            "top_pairs",
            "error_bound",
        ] {
            assert!(d.get(key).is_some(), "no key {key}");
        }
    }

    // The one opposing pair (rows 1 and 4 steer +1 and -1 at the same state) makes the
    // two episodes conflict in a_steer, with one row each of their six.
    let episodes = v["episode_conflicts"].as_array().unwrap();
    assert_eq!(episodes.len(), 1, "{v}");
    let e = &episodes[0];
    assert_eq!(
        (&e["episode"], &e["other"], &e["pairs"]),
        (&0.into(), &1.into(), &1.into())
    );
    assert_eq!((&e["rows"], &e["other_rows"]), (&1.into(), &1.into()));
    assert_close(e["share"].as_f64().unwrap(), 2.0 / 6.0);
    assert_eq!(e["dimensions"], serde_json::json!(["a_steer"]));

    // Centre to corner: delta^2 = 0.25, weight exp(-0.25 / 0.02).
    let w = (-12.5f64).exp();
    let steer = &dims[0];
    assert_eq!(steer["name"], "a_steer");
    let point_max = numbers(&steer["point_max"]);
    let expected = [0.5 * w, 1.0, 0.5 * w, 0.5 * w, 1.0, 0.5 * w];
    for (a, b) in point_max.iter().zip(expected) {
        assert_close(*a, b);
    }
    assert_eq!(
        steer["point_partner"],
        serde_json::json!([1, 4, 1, 1, 1, 1])
    );
    assert_close(
        steer["matrix_mean"].as_f64().unwrap(),
        (2.0 + 8.0 * w) / 36.0,
    );
    assert_close(
        numbers(&steer["point_mean"])[1],
        (1.0 + 4.0 * 0.5 * w) / 5.0,
    );
    assert_eq!(steer["max"], 1.0);
    let top = &steer["top_pairs"][0];
    assert_eq!(
        (&top["i"], &top["j"], &top["conflict"]),
        (&1.into(), &4.into(), &1.0.into())
    );
    assert_eq!(
        (&top["original_i"], &top["original_j"]),
        (&1.into(), &4.into())
    );
    assert_eq!(
        (&top["trajectory_i"], &top["trajectory_j"]),
        (&0.into(), &1.into())
    );
    assert_eq!(steer["error_bound"]["point_max"], 0.0);

    // Speed: rows 3 (1.0) and 5 (0.0) differ most, but from opposite corners; the top pairs
    // are the centre rows against them, tied, in (i, j) order.
    let speed = &dims[1];
    let pairs: Vec<(u64, u64)> = speed["top_pairs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p["i"].as_u64().unwrap(), p["j"].as_u64().unwrap()))
        .collect();
    assert_eq!(pairs[..4], [(1, 3), (1, 5), (3, 4), (4, 5)]);
    assert_close(speed["max"].as_f64().unwrap(), 0.5 * w);
}

#[test]
fn sigma_top_joint_and_pruned_change_what_they_should() {
    let v = conflict_json(&["--sigma", "0.5", "--top", "1", "--joint"]);
    let steer = &v["dimensions"][0];
    assert_close(
        numbers(&steer["point_max"])[0],
        0.5 * (-0.25f64 / 0.5).exp(),
    );
    assert_eq!(steer["top_pairs"].as_array().unwrap().len(), 1);
    let joint = &v["joint"];
    assert_eq!(joint["name"], "joint");
    // Rows 1 and 4: steer differs by 1, speed by 0, so ||dy|| / sqrt(2).
    assert_close(
        joint["top_pairs"][0]["conflict"].as_f64().unwrap(),
        0.5f64.sqrt(),
    );

    let v = conflict_json(&["--pruned", "0.001"]);
    assert_eq!(
        (&v["mode"], &v["tolerance"]),
        (&"pruned".into(), &0.001.into())
    );
    let bound = &v["dimensions"][0]["error_bound"];
    for key in ["point_max", "point_mean", "matrix_mean", "exact_above"] {
        assert!(bound[key].as_f64().unwrap() <= 0.001);
    }
    assert_eq!(v["dimensions"][0]["top_pairs"][0]["conflict"], 1.0);
}

#[test]
fn text_summary_names_the_conflicting_rows() {
    let (code, stdout, stderr) = run(&["conflict", &fixture("conflict/steer.csv"), "--quiet"]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        stdout.contains("6 rows, sigma 0.1, 15 of 15 pairs evaluated (exact)"),
        "{stdout}"
    );
    let line = stdout
        .lines()
        .find(|l| l.trim_start().starts_with("1.000000"))
        .expect("the top pair's line");
    let fields: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(fields, ["1.000000", "1", "0", "4", "1"]);
    assert!(stdout.contains("a_speed: most conflicting pairs"));
}

#[test]
fn bad_input_exits_with_2_and_one_line() {
    let steer = fixture("conflict/steer.csv");
    let nan = fixture("bad/not_finite_nan.csv");
    for args in [
        vec!["conflict", nan.as_str()],
        vec!["conflict", steer.as_str(), "--sigma", "0"],
        vec!["conflict", steer.as_str(), "--sigma", "-1"],
        vec!["conflict", steer.as_str(), "--pruned", "1.5"],
        vec!["conflict", steer.as_str(), "--actions", "nope"],
        vec!["conflict", steer.as_str(), "--top", "many"],
    ] {
        let (code, stdout, stderr) = run(&args);
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        assert!(stdout.is_empty(), "{args:?}: {stdout}");
        assert!(!stderr.trim().is_empty(), "{args:?}");
    }
    let (_, _, stderr) = run(&["conflict", steer.as_str(), "--sigma", "0"]);
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("sigma"), "{stderr}");
}
