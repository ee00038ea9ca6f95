//! `cargo xtask reproduce`: the thesis' figures and tables regenerated from fixed seeds,
//! each checked against the claims the thesis makes about it (SPEC §9).
//!
//! Every reproduction writes `DIR/<name>.json` with its `parameters` (seeds included), its
//! `data` and a `checks` array of `{claim, measured, bar, pass}`; a figure's data is also
//! in that JSON and drawn to `DIR/<figure name>.svg` (each figure is named after its
//! reproduction; a table has no SVG), and `DIR/index.html` links every reproduction that
//! ran with its figure, its checks and its JSON (written also when a check fails or a
//! reproduction stops with an error). Every file is written atomically. The run fails when
//! any check fails. Wall times go to stderr only, so the same command writes the same files.
//!
//! The schema, the claims and the measured results of a full run, with the checks that
//! fail there, are in `docs/reproduce.md`.

mod demo_aleatoric;
mod fig4_11;
mod fig4_12;
mod fig4_3;
mod fig4_5;
mod fig4_6;
mod fig4_7;
mod fig4_8;
mod fig4_9;
mod fig_b1;
mod fig_b2;
mod figkit;
mod hgdagger;
mod oc_figures;
pub mod sensitivity;
mod table4_1;
mod table4_2;
mod table4_3;
mod table4_4;
mod toy1d;
mod toy2d;

use std::path::Path;
use std::time::Instant;

use concord_data::io::write_with;
use concord_plot::{CheckRow, Figure, Link, Page, Section, Table, missing_links};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

/// What every reproduction receives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Options {
    /// Fewer datasets, seeds and rollouts: a smoke run well under a minute.
    pub quick: bool,
    /// Added to every seed that draws a reproduction's data (0: the reproduction itself).
    /// The sensitivity run ([`sensitivity`]) draws other data from the same generators
    /// with it, to see which checks' measured values depend on the data.
    pub data_shift: u64,
}

impl Options {
    /// The reproduction's own data: nothing shifted.
    pub fn new(quick: bool) -> Self {
        Self {
            quick,
            data_shift: 0,
        }
    }

    /// The seed that draws the data the reproduction names by `seed`.
    pub fn data_seed(&self, seed: u64) -> u64 {
        seed + self.data_shift
    }
}

/// The two Option Class configurations every Chapter 4 reproduction runs side by side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Configuration {
    /// `OptionClassConfig::thesis`: the thesis' step as written.
    Thesis,
    /// `OptionClassConfig::default`: Concord's step.
    Default,
}

impl Configuration {
    /// Both, in the order the output lists them.
    pub const BOTH: [Configuration; 2] = [Configuration::Thesis, Configuration::Default];

    /// The key under `data.configurations` and the tag on the terminal.
    pub fn name(self) -> &'static str {
        match self {
            Configuration::Thesis => "thesis",
            Configuration::Default => "default",
        }
    }
}

/// A thesis claim, what was measured, the bar fixed before measuring, and whether it holds.
/// A Chapter 4 check names the configuration it judges and the thesis' own number.
#[derive(Serialize, Deserialize)]
pub struct Check {
    claim: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    configuration: Option<Configuration>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    thesis: Option<String>,
    measured: Value,
    /// The same measurement without the correction (of the dirty data, or of the twin run
    /// without the step), where the claim is about what the correction changes: a value at
    /// its bound (0 pairs left, 25 of 25) is seen to come from the data, not the code.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    uncorrected: Option<Value>,
    bar: String,
    pass: bool,
}

/// The measurement as shown on the terminal and in the index: a JSON string without its
/// quotes, anything else as JSON.
fn value_text(value: &Value) -> String {
    match value {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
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
            configuration: None,
            thesis: None,
            measured: measured.into(),
            uncorrected: None,
            bar: bar.into(),
            pass,
        }
    }

    /// The check judges `configuration`'s result.
    fn of(mut self, configuration: Configuration) -> Self {
        self.configuration = Some(configuration);
        self
    }

    /// What the same measurement gives without the correction.
    fn uncorrected(mut self, value: impl Into<Value>) -> Self {
        self.uncorrected = Some(value.into());
        self
    }

    /// What the thesis reported for the same claim.
    fn thesis(mut self, number: impl Into<String>) -> Self {
        self.thesis = Some(number.into());
        self
    }

    /// The measurement as listed on the terminal and in the index, with the uncorrected
    /// value beside it when there is one.
    fn measured_text(&self) -> String {
        match &self.uncorrected {
            Some(u) => format!(
                "{} (uncorrected: {})",
                value_text(&self.measured),
                value_text(u)
            ),
            None => value_text(&self.measured),
        }
    }

    /// The claim with its configuration and the thesis' number, as listed on the terminal
    /// and in the index.
    fn title(&self) -> String {
        let mut title = match self.configuration {
            Some(c) => format!("[{}] {}", c.name(), self.claim),
            None => self.claim.clone(),
        };
        if let Some(number) = &self.thesis {
            title += &format!(" (thesis: {number})");
        }
        title
    }
}

/// A value shown beside the checks but not judged: it cannot fail (true by construction of
/// the data or of the code), or the thesis gives nothing to compare it with.
#[derive(Serialize)]
pub struct Recorded {
    what: String,
    value: Value,
    why: String,
}

impl Recorded {
    fn new(what: impl Into<String>, value: impl Into<Value>, why: impl Into<String>) -> Self {
        Self {
            what: what.into(),
            value: value.into(),
            why: why.into(),
        }
    }
}

/// One configuration's part of a figure: its checks, its recorded values, its
/// `data.configurations` entry and its panels.
type ConfigurationPart = (Vec<Check>, Vec<Recorded>, Value, Vec<concord_plot::Panel>);

/// What a reproduction returns: its parameters, its data (a Chapter 4 reproduction's per
/// configuration under `configurations.thesis` and `configurations.default`), the figure
/// drawn from that data (for the thesis' figures; tables have none), its checks and the
/// values it records without judging them.
pub struct Reproduced {
    parameters: Value,
    data: Value,
    figure: Option<Figure>,
    checks: Vec<Check>,
    recorded: Vec<Recorded>,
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
    Reproduction {
        name: "hgdagger",
        about: "HG-DAgger with vs without the Option Class step, discrete Obstacle2D and Reach3D, 25 rollouts",
        run: hgdagger::run,
    },
    Reproduction {
        name: "fig3_3",
        about: "Fig. 3.3: anchored-ensemble and MC-dropout uncertainty away from 20 points of x sin x",
        run: toy1d::fig3_3,
    },
    Reproduction {
        name: "fig3_4",
        about: "Fig. 3.4: a gap in the data, seen by the anchored ensemble and hardly by MC dropout",
        run: toy1d::fig3_4,
    },
    Reproduction {
        name: "fig3_5",
        about: "Fig. 3.5: conflict values, anchored ensemble and split network on conflicting labels",
        run: toy1d::fig3_5,
    },
    Reproduction {
        name: "figA_1",
        about: "Fig. A.1: epistemic and aleatoric uncertainty with conflicting right-most points",
        run: toy1d::fig_a1,
    },
    Reproduction {
        name: "figA_2",
        about: "Fig. A.2: the same with displaced, non-conflicting right-most points",
        run: toy1d::fig_a2,
    },
    Reproduction {
        name: "fig3_6",
        about: "Fig. 3.6: conflict values and aleatoric uncertainty on sparse 2-D data with a conflicting centre",
        run: toy2d::fig3_6,
    },
    Reproduction {
        name: "fig3_7",
        about: "Fig. 3.7: TwoGoal1D demonstrations and the split network's aleatoric uncertainty",
        run: demo_aleatoric::fig3_7,
    },
    Reproduction {
        name: "fig3_8",
        about: "Fig. 3.8: Obstacle2D demonstrations (lateral action) and the split network's aleatoric uncertainty",
        run: demo_aleatoric::fig3_8,
    },
    Reproduction {
        name: "figA_3",
        about: "Fig. A.3: conflict values and aleatoric uncertainty on striped 2-D targets",
        run: toy2d::fig_a3,
    },
    Reproduction {
        name: "figA_4",
        about: "Fig. A.4: conflict values and aleatoric uncertainty on chequerboard 2-D targets",
        run: toy2d::fig_a4,
    },
    Reproduction {
        name: "fig4_6",
        about: "Fig. 4.6: Option Classes (split-network detector) on Obstacle2D's lateral action, single run",
        run: fig4_6::run,
    },
    Reproduction {
        name: "fig4_3",
        about: "Fig. 4.3: kernel densities of the actions in each option class, with their peaks",
        run: fig4_3::run,
    },
    Reproduction {
        name: "fig4_5",
        about: "Fig. 4.5: Option Classes (split-network detector) on TwoGoal1D, single run",
        run: fig4_5::run,
    },
    Reproduction {
        name: "fig4_7",
        about: "Fig. 4.7: the run of Fig. 4.6 on Obstacle2D's forward action",
        run: fig4_7::run,
    },
    Reproduction {
        name: "fig4_9",
        about: "Fig. 4.9: Option Classes with the CVA detector on Obstacle2D's lateral action",
        run: fig4_9::run,
    },
    Reproduction {
        name: "fig4_8",
        about: "Fig. 4.8: iterative Option Classes on Obstacle2D's lateral action, one demonstration at a time",
        run: fig4_8::run,
    },
    Reproduction {
        name: "table4_1",
        about: "Table 4.1: CVA mean and max conflict, dirty vs cleaned, lateral action, 5 Obstacle2D datasets",
        run: table4_1::run,
    },
    Reproduction {
        name: "table4_2",
        about: "Table 4.2: the same for the forward action",
        run: table4_2::run,
    },
    Reproduction {
        name: "figB_1",
        about: "Fig. B.1: Option Classes applied repeatedly to multi-modal Obstacle2D data (three conflict regions)",
        run: fig_b1::run,
    },
    Reproduction {
        name: "figB_2",
        about: "Fig. B.2: the same with a high threshold (0.75), four passes: progressive correction",
        run: fig_b2::run,
    },
    Reproduction {
        name: "fig4_12",
        about: "Fig. 4.12 / Table 4.4 per set: a lone conflicting trajectory (set 4) against one conflict region (set 5)",
        run: fig4_12::run,
    },
    Reproduction {
        name: "fig4_11",
        about: "Fig. 4.11: Option Classes with the CVA on Reach3D, the realistic arm stand-in",
        run: fig4_11::run,
    },
];

/// Runs the reproductions named in `only` (all when empty), writes `out/<name>.json`, a
/// figure's `out/<name>.svg` and `out/index.html` (linking what ran, written also when a
/// check fails), and fails when a name is unknown, a file cannot be written or any check
/// fails.
pub fn run(only: &[String], out: &Path, quick: bool) -> Result<(), String> {
    let selected = crate::select(REPRODUCTIONS, only, |r| r.name, "reproduction")?;
    run_selected(&selected, out, &Options::new(quick))
}

/// [`run`] on the reproductions `selected`.
fn run_selected(selected: &[&Reproduction], out: &Path, options: &Options) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let quick = options.quick;
    let mut failed = Vec::new();
    let mut sections = Vec::new();
    for r in selected {
        eprintln!("reproduce {}: {}", r.name, r.about);
        let start = Instant::now();
        let result = match (r.run)(options) {
            Ok(result) => result,
            Err(e) => {
                write_index(out, quick, sections)?;
                let mut message = format!("{}: {e}", r.name);
                if !failed.is_empty() {
                    message += &format!(
                        "\nand earlier, {} check(s) failed:\n  {}",
                        failed.len(),
                        failed.join("\n  ")
                    );
                }
                return Err(message);
            }
        };
        for c in &result.checks {
            let verdict = if c.pass { "pass" } else { "FAIL" };
            println!(
                "{} [{verdict}] {} — measured {}, bar {}",
                r.name,
                c.title(),
                c.measured_text(),
                c.bar
            );
            if !c.pass {
                failed.push(format!("{}: {}", r.name, c.title()));
            }
        }
        for v in &result.recorded {
            println!(
                "{} [recorded] {} — {} ({})",
                r.name,
                v.what,
                value_text(&v.value),
                v.why
            );
        }
        let file = json!({
            "name": r.name,
            "about": r.about,
            "quick": quick,
            "parameters": result.parameters,
            "data": result.data,
            "figure": result.figure,
            "checks": result.checks,
            "recorded": result.recorded,
        });
        let path = out.join(format!("{}.json", r.name));
        let text = serde_json::to_string_pretty(&file).map_err(|e| e.to_string())?;
        write_text(&path, &(text + "\n"))?;
        let svg = match &result.figure {
            Some(figure) => {
                let svg = format!("{}.svg", figure.name);
                let drawn = concord_plot::render_svg(figure).map_err(|e| e.to_string())?;
                write_text(&out.join(&svg), &drawn)?;
                Some(svg)
            }
            None => None,
        };
        sections.push(index_section(r, &result, svg));
        eprintln!(
            "reproduce {}: wrote {} in {:.1} s",
            r.name,
            path.display(),
            start.elapsed().as_secs_f64()
        );
    }
    write_index(out, quick, sections)?;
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

/// The `index.html` entry of one reproduction: what it is, its figure, its checks and files.
fn index_section(r: &Reproduction, result: &Reproduced, svg: Option<String>) -> Section {
    let json = format!("{}.json", r.name);
    let mut links = vec![Link {
        label: format!("{json} (parameters, data series, checks)"),
        href: json,
    }];
    if let Some(svg) = &svg {
        links.push(Link {
            label: svg.clone(),
            href: svg.clone(),
        });
    }
    Section {
        heading: r.name.to_owned(),
        text: r.about.to_owned(),
        image: svg,
        checks: result
            .checks
            .iter()
            .map(|c| CheckRow {
                claim: c.title(),
                measured: c.measured_text(),
                bar: c.bar.clone(),
                pass: c.pass,
            })
            .collect(),
        table: recorded_table(&result.recorded),
        links,
    }
}

/// The recorded values of a section as a table (none when there are none).
fn recorded_table(recorded: &[Recorded]) -> Option<Table> {
    (!recorded.is_empty()).then(|| Table {
        header: vec![
            "recorded (shown, not judged)".into(),
            "value".into(),
            "why not a check".into(),
        ],
        rows: recorded
            .iter()
            .map(|v| vec![v.what.clone(), value_text(&v.value), v.why.clone()])
            .collect(),
    })
}

fn write_index(out: &Path, quick: bool, sections: Vec<Section>) -> Result<(), String> {
    let page = Page {
        title: "Concord: the thesis reproduced".to_owned(),
        intro: format!(
            "Written by cargo xtask reproduce{}: each section is one figure or table of the \
             thesis, regenerated from fixed seeds, with the claims the thesis makes about it \
             checked against the measurement. The JSON files hold the data series, the \
             parameters and the seeds.",
            if quick { " --quick" } else { "" }
        ),
        sections,
    };
    let missing = missing_links(out, &page);
    if !missing.is_empty() {
        return Err(format!(
            "{}: the index would link missing files: {}",
            out.display(),
            missing.join(", ")
        ));
    }
    let path = out.join("index.html");
    write_text(&path, &page.to_html())?;
    eprintln!("reproduce: wrote {}", path.display());
    Ok(())
}

/// Writes `text` to `path` atomically: a reader never sees half a file.
fn write_text(path: &Path, text: &str) -> Result<(), String> {
    write_with(path, |w| std::io::Write::write_all(w, text.as_bytes())).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reproduction whose one check fails by design (`fixtures/reproduce/failing_check.json`).
    fn failing(_: &Options) -> Result<Reproduced, String> {
        let check: Check = serde_json::from_str(include_str!(
            "../../../fixtures/reproduce/failing_check.json"
        ))
        .map_err(|e| e.to_string())?;
        Ok(Reproduced {
            parameters: json!({}),
            data: json!({}),
            figure: None,
            checks: vec![check],
            recorded: vec![Recorded::new("a value", 1, "shown only")],
        })
    }

    const FAILING: Reproduction = Reproduction {
        name: "failing_fixture",
        about: "a fixture with one failing check",
        run: failing,
    };

    #[test]
    fn a_failing_check_is_reported_in_the_result_the_json_and_the_index() {
        let dir = tempfile::tempdir().unwrap();
        let error = run_selected(&[&FAILING], dir.path(), &Options::new(true)).unwrap_err();
        assert!(
            error.contains("1 check(s) failed")
                && error.contains("[thesis] a deliberately failing check: 2 + 2 = 5 (thesis: 5)"),
            "{error}"
        );
        let file: Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("failing_fixture.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(file["checks"][0]["pass"], false);
        assert_eq!(file["checks"][0]["configuration"], "thesis");
        assert_eq!(file["recorded"][0]["what"], "a value");
        let html = std::fs::read_to_string(dir.path().join("index.html")).unwrap();
        assert!(html.contains("✗ FAIL") && html.contains("recorded (shown, not judged)"));
    }
}
