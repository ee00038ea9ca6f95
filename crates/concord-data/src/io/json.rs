//! Concord's JSON schema (documented in the module above).

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::select::{self, Parts};
use super::{ReadOptions, format_error, read_error};
use crate::{ActionSpace, DataError, Dataset, Matrix};

const FORMAT: &str = "concord-dataset";
const VERSION: u32 = 1;
/// The largest source row a file may cite: trajectory ids and steps are `u32` too.
const MAX_ROW: usize = u32::MAX as usize;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonDataset {
    format: String,
    version: u32,
    state_names: Vec<String>,
    action_names: Vec<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    action_space: Option<ActionSpace>,
    states: Vec<Vec<f64>>,
    actions: Vec<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    trajectory: Option<Vec<u32>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    step: Option<Vec<u32>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    group: Option<Vec<u32>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    original_row: Option<Vec<usize>>,
}

pub(super) fn read(path: &Path, options: &ReadOptions) -> Result<Dataset, DataError> {
    let file_len = std::fs::metadata(path).map_err(read_error(path))?.len();
    // Parsed values take about as much memory as their text.
    options.limits.check(path, file_len.saturating_mul(2))?;
    let text = std::fs::read(path).map_err(read_error(path))?;
    if text.iter().all(u8::is_ascii_whitespace) {
        return Err(DataError::Empty {
            path: path.to_path_buf(),
        });
    }
    if let Some(&first) = text.iter().find(|b| !b.is_ascii_whitespace())
        && first != b'{'
    {
        return Err(format_error(
            path,
            format!(
                "line 1: expected a JSON object of format \"{FORMAT}\", found {}",
                crate::excerpt(&String::from_utf8_lossy(&text[..text.len().min(20)]))
            ),
        ));
    }
    let doc: JsonDataset = serde_json::from_slice(&text).map_err(|e| {
        format_error(
            path,
            format!(
                "line {}, column {}: {}",
                e.line(),
                e.column(),
                // serde_json ends its message with the position, given once already.
                super::one_line(
                    e.to_string()
                        .rsplit_once(" at line ")
                        .map_or(e.to_string().as_str(), |(m, _)| m)
                )
            ),
        )
    })?;
    if doc.format != FORMAT || doc.version != VERSION {
        return Err(format_error(
            path,
            format!(
                "expected format \"{FORMAT}\" version {VERSION}, found {} version {}",
                crate::excerpt(&doc.format),
                doc.version
            ),
        ));
    }
    let rows = doc.states.len();
    if rows == 0 {
        return Err(DataError::TooFewRows {
            path: path.to_path_buf(),
            rows,
        });
    }
    let lengths = [
        ("actions", Some(doc.actions.len())),
        ("trajectory", doc.trajectory.as_ref().map(Vec::len)),
        ("step", doc.step.as_ref().map(Vec::len)),
        ("group", doc.group.as_ref().map(Vec::len)),
        ("original_row", doc.original_row.as_ref().map(Vec::len)),
    ];
    for (array, len) in lengths {
        if let Some(found) = len.filter(|&n| n != rows) {
            return Err(DataError::LengthMismatch {
                path: path.to_path_buf(),
                array: array.into(),
                found,
                reference: "states".into(),
                expected: rows,
            });
        }
    }
    if let Some(rows) = &doc.original_row
        && let Some((i, &r)) = rows.iter().enumerate().find(|(_, r)| **r > MAX_ROW)
    {
        return Err(format_error(
            path,
            format!("original_row[{i}] = {r} is not a row number (at most {MAX_ROW})"),
        ));
    }
    let matrix = |what: &str, rows: &[Vec<f64>]| {
        Matrix::from_rows(rows).map_err(|e| format_error(path, format!("{what}: {e}")))
    };
    let parts = Parts {
        states: matrix("states", &doc.states)?,
        actions: matrix("actions", &doc.actions)?,
        state_names: doc.state_names,
        action_names: doc.action_names,
        trajectory: doc.trajectory,
        step: doc.step,
        group: doc.group,
        original_row: doc.original_row,
        declared: doc.action_space,
    };
    for (what, m, names) in [
        ("states", &parts.states, &parts.state_names),
        ("actions", &parts.actions, &parts.action_names),
    ] {
        if m.cols() != names.len() {
            return Err(format_error(
                path,
                format!(
                    "{what} rows have {} values for {} names",
                    m.cols(),
                    names.len()
                ),
            ));
        }
    }
    let parts = select::reselect(path, parts, options)?;
    select::assemble(path, parts, options)
}

pub(super) fn write(out: &mut impl Write, data: &Dataset) -> std::io::Result<()> {
    let rows = |m: &Matrix| m.iter_rows().map(<[f64]>::to_vec).collect();
    let doc = JsonDataset {
        format: FORMAT.into(),
        version: VERSION,
        state_names: data.state_names().to_vec(),
        action_names: data.action_names().to_vec(),
        action_space: Some(data.action_space().clone()),
        states: rows(data.states()),
        actions: rows(data.actions()),
        trajectory: Some(data.trajectory().to_vec()),
        step: Some(data.step().to_vec()),
        group: data
            .group()
            .iter()
            .any(|&g| g != 0)
            .then(|| data.group().to_vec()),
        original_row: Some(data.original_row().to_vec()),
    };
    serde_json::to_writer(&mut *out, &doc)?;
    out.write_all(b"\n")
}
