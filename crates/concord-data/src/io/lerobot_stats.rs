//! The action statistics of a LeRobot dataset, recomputed after its actions changed.
//!
//! `meta/stats.json` holds, per feature, `min`, `max`, `mean`, `std` (population), `count`
//! and, in v3.0, quantiles `q01`..`q99`. Per-episode statistics are in
//! `meta/episodes_stats.jsonl` (v2.1, one JSON line per episode) or in the
//! `stats/<feature>/<stat>` columns of `meta/episodes/chunk-*/file-*.parquet` (v3.0).
//! Only the entries of the action feature are recomputed, only for the episodes whose
//! actions changed (and the whole-dataset entry); every other entry is kept as it was.
//! Quantiles are exact, with NumPy's default linear interpolation.

use std::path::Path;

use serde_json::Value;

use super::lerobot::{read_frames, rewrite_columns, write_error};
use super::{format_error, read_error};
use crate::{DataError, Matrix};

/// Recomputes the action statistics in the staged copy `staging` of the dataset `input`.
/// `actions` are the cleaned actions of every frame, `episodes` each frame's episode and
/// `changed` the episodes whose actions differ from the input's.
pub(super) fn update(
    input: &Path,
    staging: &Path,
    version: &str,
    key: &str,
    actions: &Matrix,
    episodes: &[f64],
    changed: &[u32],
) -> Result<(), DataError> {
    let all: Vec<usize> = (0..actions.rows()).collect();
    let stats = staging.join("meta").join("stats.json");
    if stats.is_file() {
        let text = std::fs::read_to_string(&stats).map_err(read_error(&stats))?;
        let mut value: Value = serde_json::from_str(&text)
            .map_err(|e| format_error(&stats, format!("line {}: {e}", e.line())))?;
        if let Some(entry) = value.get_mut(key) {
            recompute(entry, actions, &all);
        }
        write_json(&stats, &value)?;
    }
    let rows_of = |episode: u32| -> Vec<usize> {
        (0..actions.rows())
            .filter(|&i| episodes[i] == f64::from(episode))
            .collect()
    };
    if version == "v3.0" {
        update_episode_parquet(input, staging, key, actions, &rows_of, changed)
    } else {
        update_episode_lines(staging, key, actions, &rows_of, changed)
    }
}

/// Replaces every statistic of `entry` that Concord knows, from the given rows.
fn recompute(entry: &mut Value, actions: &Matrix, rows: &[usize]) {
    let Some(map) = entry.as_object_mut() else {
        return;
    };
    for (name, slot) in map.iter_mut() {
        if let Some(values) = statistic(name, actions, rows) {
            *slot = match name.as_str() {
                "count" => Value::from(vec![rows.len() as u64]),
                _ => Value::from(values),
            };
        }
    }
}

/// One statistic per action column, by LeRobot's name for it.
fn statistic(name: &str, actions: &Matrix, rows: &[usize]) -> Option<Vec<f64>> {
    let column = |k: usize| rows.iter().map(move |&i| actions.get(i, k));
    let n = rows.len() as f64;
    let per_column = |f: &dyn Fn(usize) -> f64| (0..actions.cols()).map(f).collect();
    match name {
        "min" => Some(per_column(&|k| column(k).fold(f64::INFINITY, f64::min))),
        "max" => Some(per_column(&|k| column(k).fold(f64::NEG_INFINITY, f64::max))),
        "mean" => Some(per_column(&|k| column(k).sum::<f64>() / n)),
        "std" => Some(per_column(&|k| {
            let mean = column(k).sum::<f64>() / n;
            (column(k).map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt()
        })),
        "count" => Some(vec![n]),
        _ => {
            let q = name.strip_prefix('q')?.parse::<u32>().ok()?;
            let q = f64::from(q) / 10f64.powi(name.len() as i32 - 1);
            Some(per_column(&|k| {
                let mut sorted: Vec<f64> = column(k).collect();
                sorted.sort_by(f64::total_cmp);
                quantile(&sorted, q)
            }))
        }
    }
}

/// NumPy's default (linear) quantile of sorted values.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let Some(last) = sorted.len().checked_sub(1) else {
        return f64::NAN;
    };
    let position = q * last as f64;
    let below = position.floor() as usize;
    let above = (below + 1).min(last);
    let weight = position - below as f64;
    sorted[below] + (sorted[above] - sorted[below]) * weight
}

/// v2.1: rewrites the lines of the changed episodes in `meta/episodes_stats.jsonl`, and
/// keeps every other line byte for byte.
fn update_episode_lines(
    staging: &Path,
    key: &str,
    actions: &Matrix,
    rows_of: &dyn Fn(u32) -> Vec<usize>,
    changed: &[u32],
) -> Result<(), DataError> {
    let path = staging.join("meta").join("episodes_stats.jsonl");
    if !path.is_file() {
        return Ok(());
    }
    let text = std::fs::read_to_string(&path).map_err(read_error(&path))?;
    let mut out = String::with_capacity(text.len());
    for (number, line) in text.split_inclusive('\n').enumerate() {
        let body = line.trim_end_matches(['\n', '\r']);
        let mut value: Value = match serde_json::from_str(body) {
            Ok(v) => v,
            Err(_) if body.trim().is_empty() => {
                out.push_str(line);
                continue;
            }
            Err(e) => return Err(format_error(&path, format!("line {}: {e}", number + 1))),
        };
        let episode = value.get("episode_index").and_then(Value::as_u64);
        match episode.and_then(|e| u32::try_from(e).ok()) {
            Some(e) if changed.contains(&e) => {
                if let Some(entry) = value.get_mut("stats").and_then(|s| s.get_mut(key)) {
                    recompute(entry, actions, &rows_of(e));
                }
                out.push_str(
                    &serde_json::to_string(&value)
                        .map_err(|e| format_error(&path, e.to_string()))?,
                );
                out.push_str(&line[body.len()..]);
            }
            _ => out.push_str(line),
        }
    }
    std::fs::write(&path, out).map_err(write_error(&path))
}

/// v3.0: rewrites the `stats/<key>/*` columns of the episode metadata files that hold a
/// changed episode.
fn update_episode_parquet(
    input: &Path,
    staging: &Path,
    key: &str,
    actions: &Matrix,
    rows_of: &dyn Fn(u32) -> Vec<usize>,
    changed: &[u32],
) -> Result<(), DataError> {
    let dir = input.join("meta").join("episodes");
    if !dir.is_dir() {
        return Ok(());
    }
    let prefix = format!("stats/{key}/");
    for file in super::lerobot::parquet_files(&dir)? {
        let schema = super::lerobot::file_schema(&file)?;
        let stat_columns: Vec<String> = schema
            .fields()
            .iter()
            .map(|f| f.name().clone())
            .filter(|n| n.starts_with(&prefix))
            .collect();
        let mut keys: Vec<&str> = stat_columns.iter().map(String::as_str).collect();
        keys.push("episode_index");
        let frames = read_frames(std::slice::from_ref(&file), &keys)?;
        let episode_ids = &frames.columns["episode_index"].values;
        if !episode_ids
            .iter()
            .any(|&e| changed.iter().any(|&c| f64::from(c) == e))
        {
            continue;
        }
        let mut replacements = Vec::new();
        for column in &stat_columns {
            let name = &column[prefix.len()..];
            let old = &frames.columns[column.as_str()];
            let mut values = old.values.clone();
            for (row, &episode) in episode_ids.iter().enumerate() {
                let e = episode as u32;
                if !changed.contains(&e) {
                    continue;
                }
                if let Some(new) = statistic(name, actions, &rows_of(e))
                    && new.len() == old.width
                {
                    values[row * old.width..(row + 1) * old.width].copy_from_slice(&new);
                }
            }
            replacements.push((
                column.as_str(),
                Matrix::new(episode_ids.len(), old.width, values)?,
            ));
        }
        let relative = file
            .strip_prefix(input)
            .map_err(|_| format_error(&file, "outside the dataset's directory"))?;
        rewrite_columns(&file, &staging.join(relative), &replacements)?;
    }
    Ok(())
}

/// Pretty JSON with LeRobot's four-space indent.
fn write_json(path: &Path, value: &Value) -> Result<(), DataError> {
    let mut out = Vec::new();
    let formatter = serde_json::ser::PrettyFormatter::with_indent(b"    ");
    let mut serializer = serde_json::Serializer::with_formatter(&mut out, formatter);
    serde::Serialize::serialize(value, &mut serializer)
        .map_err(|e| format_error(path, e.to_string()))?;
    std::fs::write(path, out).map_err(write_error(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_like_numpy() {
        let sorted = [1.0, 2.0, 3.0, 4.0];
        // numpy.quantile([1, 2, 3, 4], [0, 0.01, 0.5, 0.99, 1]) = 1, 1.03, 2.5, 3.97, 4
        assert_eq!(quantile(&sorted, 0.0), 1.0);
        assert!((quantile(&sorted, 0.01) - 1.03).abs() < 1e-12);
        assert_eq!(quantile(&sorted, 0.5), 2.5);
        assert!((quantile(&sorted, 0.99) - 3.97).abs() < 1e-12);
        assert_eq!(quantile(&sorted, 1.0), 4.0);
    }

    #[test]
    fn statistics_by_lerobot_name() {
        let actions = Matrix::from_rows(&[[1.0, 0.0], [3.0, 0.0], [5.0, 1.0]]).unwrap();
        let rows = [0, 1, 2];
        assert_eq!(statistic("min", &actions, &rows).unwrap(), vec![1.0, 0.0]);
        assert_eq!(statistic("max", &actions, &rows).unwrap(), vec![5.0, 1.0]);
        assert_eq!(statistic("mean", &actions, &rows).unwrap()[0], 3.0);
        let std = statistic("std", &actions, &rows).unwrap()[0];
        assert!((std - (8.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(statistic("q50", &actions, &rows).unwrap()[0], 3.0);
        assert_eq!(statistic("q10", &actions, &rows).unwrap()[0], 1.4);
        assert!(statistic("histogram", &actions, &rows).is_none());
    }
}
