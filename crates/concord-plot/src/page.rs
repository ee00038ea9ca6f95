//! Self-contained HTML report pages that link the SVG figures: the `index.html` of
//! `cargo xtask reproduce` and the report of `concord audit`.

use std::fmt::Write as _;
use std::path::Path;

/// An HTML page: a title, an introduction and sections, each optionally with a figure, a
/// list of checks, a table and links.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Page {
    /// The `<title>` and the top heading.
    pub title: String,
    /// Paragraphs under the heading (separated by blank lines).
    pub intro: String,
    /// The body, in order.
    pub sections: Vec<Section>,
}

/// One section of a [`Page`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Section {
    /// The section heading (also its entry in the page's contents).
    pub heading: String,
    /// Paragraphs (separated by blank lines).
    pub text: String,
    /// Relative href of an SVG shown in the section.
    pub image: Option<String>,
    /// Claims with their measurement, bar and verdict.
    pub checks: Vec<CheckRow>,
    /// A table of values.
    pub table: Option<Table>,
    /// Links to related files (JSON, CSV, ...).
    pub links: Vec<Link>,
}

/// A claim, what was measured, the bar it had to meet, and whether it did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CheckRow {
    /// What is claimed.
    pub claim: String,
    /// The measured value.
    pub measured: String,
    /// The criterion.
    pub bar: String,
    /// Whether the measurement meets the bar.
    pub pass: bool,
}

/// A table: a header row and body rows (rows may be shorter or longer than the header).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    /// Column headings.
    pub header: Vec<String>,
    /// Body cells, row by row.
    pub rows: Vec<Vec<String>>,
}

/// A link with its visible text.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Link {
    /// The visible text.
    pub label: String,
    /// Relative or absolute href.
    pub href: String,
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;\
color:#222;line-height:1.45}h1{margin-bottom:.2em}h2{margin-top:2em;border-bottom:1px solid #ccc}\
img{max-width:100%;border:1px solid #ddd}table{border-collapse:collapse;margin:1em 0}\
th,td{border:1px solid #ccc;padding:.3em .6em;text-align:left;vertical-align:top}\
th{background:#f3f3f3}.pass{color:#1a7f37;font-weight:bold}.fail{color:#c62828;font-weight:bold}\
tr.fail-row{background:#fdecea}.summary{font-size:1.15em;padding:.5em .8em;display:inline-block}\
.summary.pass{background:#e6f4ea}.summary.fail{background:#fdecea}nav ul{columns:2}";

impl Page {
    /// The page as one HTML5 document: inline CSS, no scripts, every string escaped. Images
    /// and links keep their hrefs as given (relative to the page).
    pub fn to_html(&self) -> String {
        let mut html = String::new();
        let checks: Vec<&CheckRow> = self.sections.iter().flat_map(|s| &s.checks).collect();
        // `write!` into a `String` cannot fail; the results are ignored for that reason.
        let _ = write!(
            html,
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
             <title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{}</h1>\n",
            escape(&self.title),
            escape(&self.title)
        );
        if !checks.is_empty() {
            let failed = checks.iter().filter(|c| !c.pass).count();
            let (class, text) = if failed == 0 {
                ("pass", format!("All {} checks pass.", checks.len()))
            } else {
                ("fail", format!("{failed} of {} checks FAIL.", checks.len()))
            };
            let _ = writeln!(html, "<p class=\"summary {class}\">{text}</p>");
        }
        push_paragraphs(&mut html, &self.intro);
        if self.sections.len() > 1 {
            html.push_str("<nav><ul>\n");
            for (i, s) in self.sections.iter().enumerate() {
                let _ = writeln!(
                    html,
                    "<li><a href=\"#s{}\">{}</a>{}</li>",
                    i + 1,
                    escape(&s.heading),
                    verdict_suffix(&s.checks)
                );
            }
            html.push_str("</ul></nav>\n");
        }
        for (i, s) in self.sections.iter().enumerate() {
            push_section(&mut html, i + 1, s);
        }
        html.push_str("</body>\n</html>\n");
        html
    }
}

/// " — pass" / " — FAIL" after a contents entry whose section has checks.
fn verdict_suffix(checks: &[CheckRow]) -> &'static str {
    if checks.is_empty() {
        ""
    } else if checks.iter().all(|c| c.pass) {
        " — <span class=\"pass\">pass</span>"
    } else {
        " — <span class=\"fail\">FAIL</span>"
    }
}

fn push_section(html: &mut String, number: usize, s: &Section) {
    let _ = writeln!(
        html,
        "<section id=\"s{number}\">\n<h2>{}</h2>",
        escape(&s.heading)
    );
    push_paragraphs(html, &s.text);
    if let Some(image) = &s.image {
        let href = escape(image);
        let _ = writeln!(
            html,
            "<p><a href=\"{href}\"><img src=\"{href}\" alt=\"{}\"></a></p>",
            escape(&s.heading)
        );
    }
    if !s.checks.is_empty() {
        html.push_str(
            "<table>\n<tr><th>claim</th><th>measured</th><th>bar</th><th>verdict</th></tr>\n",
        );
        for c in &s.checks {
            let (row, class, verdict) = if c.pass {
                ("", "pass", "✓ pass")
            } else {
                (" class=\"fail-row\"", "fail", "✗ FAIL")
            };
            let _ = writeln!(
                html,
                "<tr{row}><td>{}</td><td>{}</td><td>{}</td><td class=\"{class}\">{verdict}</td></tr>",
                escape(&c.claim),
                escape(&c.measured),
                escape(&c.bar)
            );
        }
        html.push_str("</table>\n");
    }
    if let Some(table) = &s.table {
        html.push_str("<table>\n<tr>");
        for h in &table.header {
            let _ = write!(html, "<th>{}</th>", escape(h));
        }
        html.push_str("</tr>\n");
        for row in &table.rows {
            html.push_str("<tr>");
            for cell in row {
                let _ = write!(html, "<td>{}</td>", escape(cell));
            }
            html.push_str("</tr>\n");
        }
        html.push_str("</table>\n");
    }
    if !s.links.is_empty() {
        html.push_str("<ul>\n");
        for link in &s.links {
            let _ = writeln!(
                html,
                "<li><a href=\"{}\">{}</a></li>",
                escape(&link.href),
                escape(&link.label)
            );
        }
        html.push_str("</ul>\n");
    }
    html.push_str("</section>\n");
}

fn push_paragraphs(html: &mut String, text: &str) {
    for paragraph in text.split("\n\n").map(str::trim).filter(|p| !p.is_empty()) {
        let _ = writeln!(html, "<p>{}</p>", escape(paragraph));
    }
}

/// `text` safe inside HTML elements and double- or single-quoted attributes.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

impl Page {
    /// The files the page refers to, in page order: every image and link href that is
    /// relative, without its `?query` or `#fragment` (in-page anchors and absolute URLs
    /// name no file of the page's own).
    pub fn local_files(&self) -> Vec<&str> {
        self.hrefs().filter_map(|h| local_file(h)).collect()
    }

    fn hrefs(&self) -> impl Iterator<Item = &String> {
        self.sections
            .iter()
            .flat_map(|s| s.image.iter().chain(s.links.iter().map(|l| &l.href)))
    }
}

/// The file an href names relative to its page, if any.
fn local_file(href: &str) -> Option<&str> {
    let path = href.split(['#', '?']).next().unwrap_or_default();
    (!(path.is_empty() || is_absolute_url(path))).then_some(path)
}

/// The hrefs of `page` (images and links) that are relative and do not name an existing
/// file under `html_dir`, in page order. Absolute URLs (`scheme:`), in-page anchors (`#...`)
/// and a `?query`/`#fragment` suffix are not checked.
pub fn missing_links(html_dir: &Path, page: &Page) -> Vec<String> {
    page.hrefs()
        .filter(|href| local_file(href).is_some_and(|path| !html_dir.join(path).is_file()))
        .cloned()
        .collect()
}

/// `scheme:...` per RFC 3986 (a letter, then letters, digits, `+`, `-`, `.`), or `//host`.
fn is_absolute_url(href: &str) -> bool {
    if href.starts_with("//") {
        return true;
    }
    match href.split_once(':') {
        Some((scheme, _)) => {
            scheme.starts_with(|c: char| c.is_ascii_alphabetic())
                && scheme
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || matches!(c, '+' | '-' | '.'))
        }
        None => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn page() -> Page {
        Page {
            title: "Report <1> & \"friends\"".into(),
            intro: "First paragraph.\n\nSecond <b>paragraph</b>.".into(),
            sections: vec![
                Section {
                    heading: "fig 3.5".into(),
                    text: "Conflicts & more.".into(),
                    image: Some("fig3_5.svg".into()),
                    checks: vec![
                        CheckRow {
                            claim: "x < y".into(),
                            measured: "0.3".into(),
                            bar: "< 0.5".into(),
                            pass: true,
                        },
                        CheckRow {
                            claim: "CVA 'mean'".into(),
                            measured: "0.9".into(),
                            bar: "< 0.5".into(),
                            pass: false,
                        },
                    ],
                    table: Some(Table {
                        header: vec!["a".into(), "b<".into()],
                        rows: vec![vec!["1".into(), "2&".into()]],
                    }),
                    links: vec![Link {
                        label: "data".into(),
                        href: "fig3_5.json".into(),
                    }],
                },
                Section {
                    heading: "about".into(),
                    links: vec![
                        Link {
                            label: "thesis".into(),
                            href: "https://example.org/thesis.pdf".into(),
                        },
                        Link {
                            label: "top".into(),
                            href: "#s1".into(),
                        },
                    ],
                    ..Section::default()
                },
            ],
        }
    }

    #[test]
    fn every_string_is_escaped() {
        let html = page().to_html();
        assert!(html.contains("<title>Report &lt;1&gt; &amp; &quot;friends&quot;</title>"));
        assert!(html.contains("<p>Second &lt;b&gt;paragraph&lt;/b&gt;.</p>"));
        assert!(html.contains("<td>CVA &#39;mean&#39;</td>"));
        assert!(html.contains("<th>b&lt;</th>") && html.contains("<td>2&amp;</td>"));
        assert!(!html.contains("<b>"));
        assert_eq!(
            escape("<a href='x'>&</a>"),
            "&lt;a href=&#39;x&#39;&gt;&amp;&lt;/a&gt;"
        );
    }

    #[test]
    fn verdicts_and_summary_are_shown() {
        let html = page().to_html();
        assert!(html.contains("1 of 2 checks FAIL."));
        assert!(html.contains("✓ pass") && html.contains("✗ FAIL"));
        assert!(html.contains("<tr class=\"fail-row\">"));
        let mut all_pass = page();
        all_pass.sections[0].checks[1].pass = true;
        assert!(all_pass.to_html().contains("All 2 checks pass."));
    }

    #[test]
    fn html_is_self_contained() {
        let html = page().to_html();
        assert!(html.starts_with("<!DOCTYPE html>"));
        assert!(!html.contains("<script") && !html.contains("<link"));
        assert!(html.contains("<img src=\"fig3_5.svg\""));
        assert!(html.contains("<a href=\"#s2\">about</a>"));
    }

    #[test]
    fn local_files_are_the_relative_hrefs_without_anchors_or_urls() {
        assert_eq!(page().local_files(), ["fig3_5.svg", "fig3_5.json"]);
    }

    #[test]
    fn missing_links_lists_only_absent_relative_files() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(
            missing_links(dir.path(), &page()),
            ["fig3_5.svg", "fig3_5.json"]
        );
        std::fs::write(dir.path().join("fig3_5.svg"), "<svg/>").unwrap();
        assert_eq!(missing_links(dir.path(), &page()), ["fig3_5.json"]);
        assert!(is_absolute_url("mailto:a@b") && is_absolute_url("//cdn/x"));
        assert!(!is_absolute_url("fig.svg") && !is_absolute_url("1:2.svg"));
    }
}
