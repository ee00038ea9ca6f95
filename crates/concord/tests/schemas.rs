//! Pins the published schemas: `report.json` and `changes.csv` of a small fixed cleaning, and
//! `conflict --json` of its data, must
//! equal the golden files in `fixtures/schema/` byte for byte. A refactor in a library crate
//! that renames, drops or reorders a key fails here; a deliberate change bumps
//! `schema_version` and re-blesses the files with `CONCORD_BLESS=1 cargo test -p concord
//! --test schemas`.

use std::path::PathBuf;

use concord::{
    CleanParams, ConflictParams, Dataset, DetectorKind, Matrix, ResolutionKind, Silent, schema,
};

/// Six trajectories across x in [0, 1]; on [0.4, 0.6] the even ones steer -1, the others +1.
fn two_demonstrators() -> Dataset {
    let mut states = Vec::new();
    let mut actions = Vec::new();
    let mut trajectory = Vec::new();
    for t in 0..6u32 {
        for s in 0..20 {
            let x = f64::from(s) / 19.0 + 0.002 * f64::from(t);
            let conflicted = (0.4..0.6).contains(&x);
            states.push([x]);
            actions.push([if conflicted && t % 2 == 0 { -1.0 } else { 1.0 }]);
            trajectory.push(t);
        }
    }
    Dataset::builder(
        Matrix::from_rows(&states).unwrap(),
        Matrix::from_rows(&actions).unwrap(),
    )
    .state_names(vec!["x".into()])
    .action_names(vec!["a_x".into()])
    .trajectory(trajectory)
    .build()
    .unwrap()
}

fn golden(name: &str, actual: &str) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/schema")
        .join(name);
    if std::env::var_os("CONCORD_BLESS").is_some() {
        std::fs::write(&path, actual).unwrap();
        return;
    }
    let expected = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (bless with CONCORD_BLESS=1)", path.display()));
    assert_eq!(
        actual,
        expected,
        "{} changed: bump the schema version",
        path.display()
    );
}

fn cleaning() -> concord::Cleaning {
    // The thesis rule fills every part of the schema (channels, histograms, labels); the
    // joint default leaves this 1-D fixture unchanged.
    CleanParams {
        resolution: ResolutionKind::Thesis,
        detector: DetectorKind::Cva,
        seed: 4,
        ..CleanParams::default()
    }
    .check()
    .unwrap()
    .clean(&two_demonstrators())
    .unwrap()
}

#[test]
fn report_json_is_pinned() {
    let cleaning = cleaning();
    assert!(
        !cleaning.report.changes.is_empty(),
        "the fixture must change something"
    );
    let report = cleaning.report_view();
    assert_eq!(report.schema_version, schema::REPORT_VERSION);
    golden("report-v1.json", &(report.to_json() + "\n"));
}

#[test]
fn changes_csv_is_pinned() {
    let mut csv = Vec::new();
    cleaning().write_changes_csv(&mut csv).unwrap();
    golden("changes-v1.csv", &String::from_utf8(csv).unwrap());
}

#[test]
fn conflict_json_is_pinned() {
    let data = two_demonstrators();
    let settings = ConflictParams {
        top_k: 3,
        joint: true,
        ..ConflictParams::default()
    }
    .check()
    .unwrap();
    let report = concord::find_pairwise_conflicts(&data, &settings, &Silent).unwrap();
    let episodes = concord::find_episode_conflicts(&data).unwrap();
    assert!(!episodes.is_empty(), "the fixture's episodes conflict");
    let conflicts = schema::Conflicts::new(&report, &episodes);
    assert_eq!(conflicts.schema_version, schema::CONFLICT_VERSION);
    golden("conflict-v1.json", &conflicts.to_json());
}

#[test]
fn audit_points_csv_is_pinned() {
    let point = |row: usize, partner: Option<usize>, class: Option<usize>| schema::AuditPoint {
        row,
        trajectory: 7,
        step: row as u32,
        max_conflict: vec![0.25, 1e-12],
        conflict_partner: vec![partner, None],
        mean: vec![-0.5, 1.0 / 3.0],
        variance: vec![0.0625, f64::NAN],
        class: vec![class, None],
    };
    let mut csv = Vec::new();
    // A name with a comma is quoted, as in `changes.csv`.
    let actions = ["a_x".to_owned(), "grip, left".to_owned()];
    schema::write_audit_points_csv(
        &actions,
        &[point(0, Some(1), Some(0)), point(1, None, None)],
        &mut csv,
    )
    .unwrap();
    assert_eq!(schema::AUDIT_VERSION, 3);
    golden("audit-points-v3.csv", &String::from_utf8(csv).unwrap());
}

#[test]
fn recorded_parameters_reproduce_the_report() {
    let first = cleaning().report_view();
    let params: CleanParams =
        serde_json::from_value(serde_json::to_value(&first.config).unwrap()).unwrap();
    let again = params.check().unwrap().clean(&two_demonstrators()).unwrap();
    assert_eq!(again.report_view(), first);
}
