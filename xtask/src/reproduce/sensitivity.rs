//! `cargo xtask reproduce --sensitivity`: does every check's measured value depend on the
//! data? A check that no data can move is true by construction and belongs in `recorded`.
//!
//! Every reproduction runs twice: on its own data, and on data drawn from the same
//! generators with every data seed shifted by [`SHIFT`] ([`Options::data_shift`]; the 1-D
//! toy figures, whose data are fixed points of a fixed function, shift their networks'
//! seed). A check's verdict:
//! - **moved**: its measured value differs between the two runs;
//! - **twin differs**: the same on both, but the same measurement of the other
//!   configuration's output (the check with the same claim under `thesis` / `default`) is
//!   different on the same data, so the measurement does read the data it is given (e.g. 0
//!   invented rows for the default, 45 for the thesis configuration);
//! - **uncorrected differs**: the same on both, but the same measurement without the
//!   correction (`Check::uncorrected`: the dirty data, the twin without the step) differs:
//!   a value at its bound (0 pairs left, 25 of 25) that the correction reached;
//! - **constant**: none of these. The run fails on any such check.
//!
//! The run writes `DIR/sensitivity.json` and fails when a check is constant, when the two
//! runs list different checks, or when a reproduction stops with an error. Whether checks
//! pass is not its business (`cargo xtask reproduce` judges that).

use std::path::Path;

use serde::Serialize;
use serde_json::{Value, json};

use super::{Check, Options, REPRODUCTIONS, Reproduction, write_text};

/// Added to every data seed in the second run: far from every seed a reproduction uses.
pub const SHIFT: u64 = 1000;

/// How a check's measured value responds to other data.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Other data, another value.
    Moved,
    /// The same value on other data, but the other configuration's output measures
    /// differently.
    TwinDiffers,
    /// The same value on other data, but the same measurement without the correction
    /// differs.
    UncorrectedDiffers,
    /// The same value whatever the data: true by construction.
    Constant,
}

/// One check of one reproduction, measured on both runs' data.
#[derive(Debug, Serialize)]
struct Sensed {
    check: String,
    measured: Value,
    measured_on_shifted_data: Value,
    verdict: Verdict,
}

/// The verdicts of a reproduction's checks, `own` on its data and `shifted` on the shifted
/// data (the same checks, in the same order).
fn sense(own: &[Check], shifted: &[Check]) -> Result<Vec<Sensed>, String> {
    if own.len() != shifted.len() {
        return Err(format!(
            "{} checks on its own data but {} on the shifted data",
            own.len(),
            shifted.len()
        ));
    }
    own.iter()
        .zip(shifted)
        .map(|(a, b)| {
            if (&a.claim, a.configuration) != (&b.claim, b.configuration) {
                return Err(format!(
                    "the checks differ between the runs: {:?} and {:?}",
                    a.title(),
                    b.title()
                ));
            }
            if let Some(u) = &a.uncorrected
                && !same_shape(u, &a.measured)
            {
                return Err(format!(
                    "{:?}: its uncorrected value is not the same measurement (another shape)",
                    a.title()
                ));
            }
            let twin_differs = || {
                own.iter().any(|t| {
                    t.claim == a.claim
                        && t.configuration.is_some()
                        && t.configuration != a.configuration
                        && t.measured != a.measured
                })
            };
            let verdict = if a.measured != b.measured {
                Verdict::Moved
            } else if twin_differs() {
                Verdict::TwinDiffers
            } else if a.uncorrected.as_ref().is_some_and(|u| *u != a.measured) {
                Verdict::UncorrectedDiffers
            } else {
                Verdict::Constant
            };
            Ok(Sensed {
                check: a.title(),
                measured: a.measured.clone(),
                measured_on_shifted_data: b.measured.clone(),
                verdict,
            })
        })
        .collect()
}

/// Whether `a` and `b` are values of one kind: the same JSON type and, for objects, the
/// same keys (an uncorrected value must be the same measurement, or any value would differ).
fn same_shape(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Object(a), Value::Object(b)) => a.keys().eq(b.keys()),
        (Value::Array(_), Value::Array(_))
        | (Value::Number(_), Value::Number(_))
        | (Value::String(_), Value::String(_))
        | (Value::Bool(_), Value::Bool(_))
        | (Value::Null, Value::Null) => true,
        _ => false,
    }
}

/// Runs the reproductions named in `only` (all when empty) on their data and on shifted
/// data, writes `out/sensitivity.json` and fails when any check is constant.
pub fn run(only: &[String], out: &Path, quick: bool) -> Result<(), String> {
    let selected = crate::select(REPRODUCTIONS, only, |r| r.name, "reproduction")?;
    run_selected(&selected, out, quick)
}

fn run_selected(selected: &[&Reproduction], out: &Path, quick: bool) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let own = Options::new(quick);
    let shifted = Options {
        data_shift: SHIFT,
        ..own
    };
    let mut reproductions = Vec::new();
    let mut constant = Vec::new();
    for r in selected {
        eprintln!("sensitivity {}: own data, then seeds + {SHIFT}", r.name);
        let a = (r.run)(&own).map_err(|e| format!("{}: {e}", r.name))?;
        let b = (r.run)(&shifted).map_err(|e| format!("{} (shifted data): {e}", r.name))?;
        let sensed = sense(&a.checks, &b.checks).map_err(|e| format!("{}: {e}", r.name))?;
        for s in &sensed {
            println!(
                "{} [{}] {} — {} / {}",
                r.name,
                match s.verdict {
                    Verdict::Moved => "moved",
                    Verdict::TwinDiffers => "twin differs",
                    Verdict::UncorrectedDiffers => "uncorrected differs",
                    Verdict::Constant => "CONSTANT",
                },
                s.check,
                super::value_text(&s.measured),
                super::value_text(&s.measured_on_shifted_data)
            );
            if s.verdict == Verdict::Constant {
                constant.push(format!("{}: {}", r.name, s.check));
            }
        }
        reproductions.push(json!({ "name": r.name, "checks": sensed }));
    }
    let file = json!({
        "quick": quick,
        "data_shift": SHIFT,
        "reproductions": reproductions,
    });
    let path = out.join("sensitivity.json");
    let text = serde_json::to_string_pretty(&file).map_err(|e| e.to_string())?;
    write_text(&path, &(text + "\n"))?;
    eprintln!("sensitivity: wrote {}", path.display());
    if constant.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "{} check(s) measure the same whatever the data (record them instead):\n  {}",
            constant.len(),
            constant.join("\n  ")
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Configuration, Reproduced};
    use super::*;

    fn check(claim: &str, configuration: Configuration, measured: i64) -> Check {
        Check::new(claim, measured, "any", true).of(configuration)
    }

    /// A value that moves with the data, two whose twins measure differently, one that
    /// differs without the correction, and one that never moves
    /// (`fixtures/reproduce/constant_check.json`).
    fn fixture(options: &Options) -> Result<Reproduced, String> {
        let constant: Check = serde_json::from_str(include_str!(
            "../../../fixtures/reproduce/constant_check.json"
        ))
        .map_err(|e| e.to_string())?;
        let shifted = options.data_shift as i64;
        Ok(Reproduced {
            parameters: json!({}),
            data: json!({}),
            figure: None,
            checks: vec![
                check("pairs left", Configuration::Thesis, 3 + shifted),
                check("invented rows", Configuration::Thesis, 45),
                check("invented rows", Configuration::Default, 0),
                check("pairs left after the pass", Configuration::Default, 0).uncorrected(12),
                constant,
            ],
            recorded: Vec::new(),
        })
    }

    const FIXTURE: Reproduction = Reproduction {
        name: "sensitivity_fixture",
        about: "checks that move, differ from a twin, differ without correction, never move",
        run: fixture,
    };

    #[test]
    fn a_check_no_data_moves_fails_the_run_and_the_others_are_told_apart() {
        let dir = tempfile::tempdir().unwrap();
        let error = run_selected(&[&FIXTURE], dir.path(), true).unwrap_err();
        assert!(
            error.starts_with("1 check(s) measure the same whatever the data")
                && error.contains("rows outside the classes that change"),
            "{error}"
        );
        let file: Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("sensitivity.json")).unwrap(),
        )
        .unwrap();
        let verdicts: Vec<&str> = file["reproductions"][0]["checks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["verdict"].as_str().unwrap())
            .collect();
        assert_eq!(
            verdicts,
            [
                "moved",
                "twin_differs",
                "twin_differs",
                "uncorrected_differs",
                "constant"
            ]
        );
        assert_eq!(
            file["reproductions"][0]["checks"][0]["measured_on_shifted_data"],
            1003
        );
    }

    #[test]
    fn runs_that_list_different_checks_are_an_error() {
        let a = [check("pairs left", Configuration::Thesis, 1)];
        let b = [check("pairs right", Configuration::Thesis, 1)];
        assert!(sense(&a, &b).unwrap_err().contains("the checks differ"));
        assert!(
            sense(&a, &[])
                .unwrap_err()
                .contains("1 checks on its own data but 0")
        );
        let other = [check("pairs left", Configuration::Thesis, 1).uncorrected("12 pairs")];
        assert!(
            sense(&other, &other)
                .unwrap_err()
                .contains("not the same measurement")
        );
    }
}
