//! `cargo xtask reproduce` writes `index.html` beside the JSON files: it links every
//! reproduction that ran, shows its checks, references only files that exist, and each
//! figure it shows is an SVG carrying the figure's panel titles and axis labels as text.

use std::process::Command;

use serde_json::Value;

/// `text` escaped as plotters' SVG backend writes it.
fn svg_escaped(text: &str) -> String {
    text.chars()
        .map(|c| match c {
            '<' => "&lt;".to_owned(),
            '>' => "&gt;".to_owned(),
            '&' => "&amp;".to_owned(),
            '"' => "&quot;".to_owned(),
            '\'' => "&apos;".to_owned(),
            other => other.to_string(),
        })
        .collect()
}

/// Values of every `attr="..."` in `html`, in order.
fn attribute_values<'a>(html: &'a str, attr: &str) -> Vec<&'a str> {
    let key = format!(" {attr}=\"");
    html.match_indices(&key)
        .map(|(at, _)| {
            let rest = &html[at + key.len()..];
            &rest[..rest.find('"').unwrap()]
        })
        .collect()
}

#[test]
fn the_index_links_existing_files_and_shows_each_figure_with_its_labels() {
    // Fig. 3.3 is the cheapest figure (two small ensembles, well under a second quick).
    let name = "fig3_3";
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path();
    let run = Command::new(env!("CARGO_BIN_EXE_xtask"))
        // This build, not the release build a dev-profile xtask hands benchmarks over to.
        .env("CONCORD_XTASK_IN_PLACE", "1")
        .args(["reproduce", "--quick", "--only", name, "--out"])
        .arg(out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert_eq!(run.status.success(), !stdout.contains("[FAIL]"), "{stdout}");

    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && !html.contains("<script"));
    let hrefs: Vec<&str> = attribute_values(&html, "href")
        .into_iter()
        .chain(attribute_values(&html, "src"))
        .filter(|h| !h.starts_with('#'))
        .collect();
    for file in [format!("{name}.json"), format!("{name}.svg")] {
        assert!(
            hrefs.contains(&file.as_str()),
            "index does not link {file}: {hrefs:?}"
        );
    }
    for href in &hrefs {
        assert!(
            !href.contains(':') && out.join(href).is_file(),
            "index.html references {href}, which is not a file in {}",
            out.display()
        );
    }

    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join(format!("{name}.json"))).unwrap())
            .unwrap();
    let checks = json["checks"].as_array().unwrap();
    assert!(!checks.is_empty());
    let verdicts = html.matches("✓ pass").count() + html.matches("✗ FAIL").count();
    assert_eq!(verdicts, checks.len());

    let figure = &json["figure"];
    for svg_href in attribute_values(&html, "src") {
        let svg = std::fs::read_to_string(out.join(svg_href)).unwrap();
        assert!(
            svg.starts_with("<svg") || svg.starts_with("<?xml"),
            "{svg_href}"
        );
        assert!(
            svg.trim_end().ends_with("</svg>"),
            "{svg_href} is truncated"
        );
        for panel in figure["panels"].as_array().unwrap() {
            for text in [&panel["title"], &panel["x"]["label"], &panel["y"]["label"]] {
                let text = svg_escaped(text.as_str().unwrap());
                assert!(svg.contains(&text), "{svg_href} lacks the text {text:?}");
            }
        }
    }
}
