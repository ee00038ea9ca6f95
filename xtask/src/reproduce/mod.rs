//! `cargo xtask reproduce`: the thesis' tables regenerated from fixed seeds, each checked
//! against the claim the thesis makes about it (SPEC §9).
//!
//! Every reproduction writes `DIR/<name>.json` with its `parameters` (seeds included), its
//! `data` and a `checks` array of `{claim, measured, bar, pass}`; the run fails when any
//! check fails. Wall times go to stderr only, so the same command writes the same files.
//!
//! The schema, the claims and the measured tables of a full run are in
//! `docs/reproduce.md` (full run 3 min on two shared cores; at the time of writing the
//! Option Class bars of both tables fail there, and are reported as failing).

mod table4_3;
mod table4_4;

use std::path::Path;
use std::time::Instant;

use serde::Serialize;
use serde_json::{Value, json};

/// What every reproduction receives.
pub struct Options {
    /// Fewer datasets, seeds and rollouts: a smoke run well under a minute.
    pub quick: bool,
}

/// A thesis claim, what was measured and whether it holds.
#[derive(Serialize)]
pub struct Check {
    claim: String,
    measured: Value,
    bar: String,
    pass: bool,
}

impl Check {
    fn new(
        claim: impl Into<String>,
        measured: impl Into<Value>,
        bar: impl Into<String>,
        pass: bool,
    ) -> Self {
        Self {
            claim: claim.into(),
            measured: measured.into(),
            bar: bar.into(),
            pass,
        }
    }
}

/// What a reproduction returns: its parameters, its data and its checks.
pub struct Reproduced {
    parameters: Value,
    data: Value,
    checks: Vec<Check>,
}

struct Reproduction {
    name: &'static str,
    about: &'static str,
    run: fn(&Options) -> Result<Reproduced, String>,
}

const REPRODUCTIONS: &[Reproduction] = &[
    Reproduction {
        name: "table4_3",
        about: "BC on dirty vs Option-Class-cleaned demonstrations, 25 rollouts (Obstacle2D, TwoGoal1D)",
        run: table4_3::run,
    },
    Reproduction {
        name: "table4_4",
        about: "Option Class success, 5 detector seeds x 5 datasets, single-run and iterative",
        run: table4_4::run,
    },
];

/// Runs the reproductions named in `only` (all when empty), writes `out/<name>.json`, and
/// fails when a name is unknown, a file cannot be written or any check fails.
pub fn run(only: &[String], out: &Path, quick: bool) -> Result<(), String> {
    let selected = crate::select(REPRODUCTIONS, only, |r| r.name, "reproduction")?;
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let options = Options { quick };
    let mut failed = Vec::new();
    for r in selected {
        eprintln!("reproduce {}: {}", r.name, r.about);
        let start = Instant::now();
        let result = (r.run)(&options)?;
        for c in &result.checks {
            let verdict = if c.pass { "pass" } else { "FAIL" };
            println!(
                "{} [{verdict}] {} — measured {}, bar {}",
                r.name, c.claim, c.measured, c.bar
            );
            if !c.pass {
                failed.push(format!("{}: {}", r.name, c.claim));
            }
        }
        let file = json!({
            "name": r.name,
            "about": r.about,
            "quick": quick,
            "parameters": result.parameters,
            "data": result.data,
            "checks": result.checks,
        });
        let path = out.join(format!("{}.json", r.name));
        let text = serde_json::to_string_pretty(&file).map_err(|e| e.to_string())?;
        std::fs::write(&path, text + "\n").map_err(|e| format!("{}: {e}", path.display()))?;
        eprintln!(
            "reproduce {}: wrote {} in {:.1} s",
            r.name,
            path.display(),
            start.elapsed().as_secs_f64()
        );
    }
    if failed.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "{} check(s) failed:\n  {}",
            failed.len(),
            failed.join("\n  ")
        ))
    }
}
