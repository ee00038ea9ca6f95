//! The action statistics of a LeRobot dataset, recomputed after its actions changed.
//!
//! `meta/stats.json` holds, per feature, `min`, `max`, `mean`, `std` (population), `count`
//! and, in v3.0, quantiles `q01`..`q99`. Per-episode statistics are in
//! `meta/episodes_stats.jsonl` (v2.1, one JSON line per episode) or in the
//! `stats/<feature>/<stat>` columns of `meta/episodes/chunk-*/file-*.parquet` (v3.0).
//! Only the entries of the action feature are recomputed, only for the episodes whose
//! actions changed (and the whole-dataset entry); every other entry is kept as it was.
//! Quantiles are exact, with NumPy's default linear interpolation.
//!
//! When episodes are deleted, `meta/stats.json` is [`aggregate`]d from the kept episodes'
//! statistics, as LeRobot does it then.

use std::path::Path;

use serde_json::{Map, Value};

use super::lerobot::{Numbers, read_frames, rewrite_columns, write_error};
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
        rewrite_columns(
            &file,
            &super::lerobot::in_output(input, staging, &file)?,
            std::slice::from_ref(&(0..episode_ids.len())),
            &replacements,
        )?;
    }
    Ok(())
}

/// `meta/stats.json` from per-episode statistics, as LeRobot's `aggregate_stats` computes it
/// (`lerobot.datasets.compute_stats`): per element, the minimum of the minima, the maximum
/// of the maxima, the count-weighted mean, the pooled variance (each episode's variance plus
/// its mean's squared distance from the overall mean, weighted by its count), the summed
/// count and the count-weighted quantiles; any other statistic is left out. `columns` are
/// the `stats/<feature>/<stat>` columns of the episode metadata, one row per episode, and
/// only `features` are written (LeRobot skips a feature with a `/` in its name). `source`
/// names the metadata in errors.
pub(super) fn aggregate(
    source: &Path,
    columns: &[(String, Numbers)],
    features: &[&str],
) -> Result<Map<String, Value>, DataError> {
    let mut stats = Map::new();
    for &feature in features.iter().filter(|f| !f.contains('/')) {
        let prefix = format!("stats/{feature}/");
        let of: Vec<(&str, &Numbers)> = columns
            .iter()
            .filter_map(|(name, numbers)| Some((name.strip_prefix(&prefix)?, numbers)))
            .filter(|(stat, _)| {
                matches!(*stat, "min" | "max" | "mean" | "std" | "count") || is_quantile(stat)
            })
            .collect();
        if of.is_empty() {
            continue;
        }
        let column = |stat: &str| {
            of.iter()
                .find(|(s, _)| *s == stat)
                .map(|(_, n)| *n)
                .ok_or_else(|| format_error(source, format!("no column '{prefix}{stat}'")))
        };
        let (counts, means) = (column("count")?, column("mean")?);
        let episodes = counts.values.len();
        if episodes == 0 {
            continue;
        }
        let misshapen = |(stat, n): &&(&str, &Numbers)| {
            let width = if *stat == "count" { 1 } else { means.width };
            n.width != width || n.values.len() != episodes * width
        };
        if let Some((stat, _)) = of.iter().find(misshapen) {
            return Err(format_error(
                source,
                format!(
                    "column '{prefix}{stat}': not one value per element of '{prefix}mean' \
                     (one for a count) in each of {episodes} rows"
                ),
            ));
        }
        let total: f64 = counts.values.iter().sum();
        // Per element j, the sum over episodes e of term(e, j) weighted by e's count.
        let weighted = |k: usize, term: &dyn Fn(usize, usize) -> f64| -> Vec<f64> {
            (0..k)
                .map(|j| {
                    let sum: f64 = (0..episodes).map(|e| term(e, j) * counts.values[e]).sum();
                    sum / total
                })
                .collect()
        };
        let k = means.width;
        let mean = weighted(k, &|e, j| means.values[e * k + j]);
        let mut entry = Map::new();
        for &(stat, numbers) in &of {
            let at = |e: usize, j: usize| numbers.values[e * numbers.width + j];
            let extreme = |pick: fn(f64, f64) -> f64| -> Vec<f64> {
                (0..numbers.width)
                    .map(|j| (1..episodes).fold(at(0, j), |a, e| pick(a, at(e, j))))
                    .collect()
            };
            let (values, integer) = match stat {
                "min" => (extreme(f64::min), numbers.integer),
                "max" => (extreme(f64::max), numbers.integer),
                "mean" => (mean.clone(), false),
                "count" => (vec![total], true),
                "std" => {
                    let variance = weighted(k, &|e, j| {
                        let d = means.values[e * k + j] - mean[j];
                        at(e, j).powi(2) + d * d
                    });
                    (variance.into_iter().map(f64::sqrt).collect(), false)
                }
                _ => (weighted(k, &|e, j| at(e, j)), false),
            };
            entry.insert(stat.to_owned(), nested(&numbers.shape, &values, integer));
        }
        stats.insert(feature.to_owned(), Value::Object(entry));
    }
    Ok(stats)
}

/// Whether `stat` names a quantile, as LeRobot tells one: `q` and digits.
fn is_quantile(stat: &str) -> bool {
    stat.len() > 1 && stat.starts_with('q') && stat[1..].bytes().all(|b| b.is_ascii_digit())
}

/// `values` as nested JSON arrays of `shape` (a bare number for an empty shape), integers or
/// floats.
fn nested(shape: &[usize], values: &[f64], integer: bool) -> Value {
    match shape.split_first() {
        None => match values.first() {
            Some(&v) if integer => Value::from(v as i64),
            Some(&v) => Value::from(v),
            None => Value::Null,
        },
        Some((_, inner)) => {
            let size = inner.iter().product::<usize>().max(1);
            Value::Array(
                values
                    .chunks(size)
                    .map(|part| nested(inner, part, integer))
                    .collect(),
            )
        }
    }
}

/// Pretty JSON with LeRobot's four-space indent.
pub(super) fn write_json(path: &Path, value: &Value) -> Result<(), DataError> {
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
