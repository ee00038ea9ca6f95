//! Episodes deleted from a LeRobot v3.0 dataset and the rest renumbered, as LeRobot's own
//! `delete_episodes` does it (`lerobot.datasets.dataset_tools`, lerobot 0.4.4):
//!
//! - data files: the kept episodes' frames, in order, with every column as it was but
//!   `index` (0, 1, .. over the kept frames in frame order), `episode_index` (0, 1, .. over
//!   the kept episodes in order) and `task_index` (0, 1, .. over the tasks the kept
//!   episodes use); a file left without frames is not written, the others keep their paths,
//!   so each episode's `data/chunk_index` and `data/file_index` still point to its file;
//! - `meta/episodes/*.parquet`: the kept episodes' rows, `episode_index`,
//!   `dataset_from_index` and `dataset_to_index` renumbered, every other column as it was:
//!   the per-episode statistics too (LeRobot copies them, so those of `index`,
//!   `episode_index` and `task_index` describe the input's numbering);
//! - `meta/tasks.parquet`: the tasks the kept episodes use, renumbered;
//! - `meta/info.json`: `total_episodes`, `total_frames`, `total_tasks` and `splits`
//!   (`{"train": "0:<episodes>"}`) replaced, every other byte kept;
//! - `meta/stats.json`: aggregated from the kept episodes' statistics
//!   ([`lerobot_stats::aggregate`](super::lerobot_stats::aggregate));
//!
//! and every other file copied byte for byte. Where LeRobot's output differs: it numbers the kept
//! tasks in the order of a Python set of their texts (which changes from run to run; Concord
//! keeps the input's order), and writes every file anew (one row group per file, one
//! `meta/episodes` file, `meta/info.json` from its defaults but for the features), where
//! Concord keeps the input's layout. Videos would have to be cut and re-encoded: a dataset
//! with video features is refused ([`can_drop_episodes`](super::lerobot::can_drop_episodes)).

use std::collections::{BTreeMap, BTreeSet};
use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use serde_json::value::RawValue;

use super::lerobot::{
    EPISODE, Frames, Info, Numbers, TASK, can_drop_episodes, copy_tree, file_schema, in_output,
    indices, parquet_files, read_frames, rewrite_columns, write_error,
};
use super::{format_error, read_error};
use crate::{DataError, Dataset, Matrix};

const INDEX: &str = "index";

/// Creates `output` holding the episodes of the LeRobot dataset `input` whose frames `data`
/// holds (read from `input`'s data `files`, whose `frames` hold `action_key` and
/// `episode_index`), renumbered (module docs). Every frame of an episode must be in `data`
/// or none, with its action unchanged.
pub(super) fn write(
    input: &Path,
    info: &Info,
    output: &Path,
    files: &[PathBuf],
    frames: &Frames,
    action_key: &str,
    data: &Dataset,
) -> Result<(), DataError> {
    can_drop_episodes(input)?;
    let kept = kept_frames(input, &frames.columns[action_key], data)?;
    let episode_of = frame_indices(input, EPISODE, &frames.columns[EPISODE], kept.len())?;
    let task_of = frame_indices(
        input,
        TASK,
        &read_frames(files, &[TASK])?.columns[TASK],
        kept.len(),
    )?;
    let plan = Renumbering {
        episodes: renumber_episodes(input, &episode_of, &kept)?,
        tasks: renumber(kept_values(&task_of, &kept)),
        kept,
        episode_of,
        task_of,
    };

    std::fs::create_dir(output).map_err(write_error(output))?;
    let meta = input.join("meta");
    let (data_dir, episodes_dir) = (input.join("data"), meta.join("episodes"));
    let stats_path = meta.join("stats.json");
    copy_tree(input, output, &|p| {
        p == data_dir || p == episodes_dir || p == stats_path
    })?;
    let spans = write_data(input, output, files, &frames.rows_per_file, &plan)?;
    let stats = write_episodes(input, output, &plan.episodes, &spans)?;
    write_tasks(input, output, &plan.tasks)?;
    set_totals(
        &output.join("meta").join("info.json"),
        plan.episodes.len(),
        data.len(),
        plan.tasks.len(),
    )?;
    let features: Vec<&str> = info.features.keys().map(String::as_str).collect();
    let aggregated = super::lerobot_stats::aggregate(&episodes_dir, &stats, &features)?;
    if !aggregated.is_empty() {
        let path = output.join("meta").join("stats.json");
        super::lerobot_stats::write_json(&path, &aggregated.into())?;
    }
    Ok(())
}

/// The per-frame index column `name` (one integer per frame, `frames` of them).
fn frame_indices(
    input: &Path,
    name: &str,
    column: &Numbers,
    frames: usize,
) -> Result<Vec<u32>, DataError> {
    if column.width != 1 || column.values.len() != frames {
        return Err(format_error(
            input,
            format!(
                "column '{name}' holds {} values of width {} for {frames} frames; expected one integer per frame",
                column.values.len(),
                column.width
            ),
        ));
    }
    indices(input, name, &column.values)
}

/// Which input frames are kept, and the new numbers of their episodes and tasks.
struct Renumbering {
    /// Per input frame, whether it is kept.
    kept: Vec<bool>,
    /// Per input frame, its episode and its task.
    episode_of: Vec<u32>,
    task_of: Vec<u32>,
    /// The kept episodes and tasks: old number -> new.
    episodes: BTreeMap<u32, u32>,
    tasks: BTreeMap<u32, u32>,
}

/// Per input frame, whether `data` holds it; an error if `data` holds a row that is not an
/// input frame or changes a kept frame's action (`before`: the input's actions).
fn kept_frames(input: &Path, before: &Numbers, data: &Dataset) -> Result<Vec<bool>, DataError> {
    let k = before.width;
    let frames = before.values.len() / k.max(1);
    let mut kept = vec![false; frames];
    for (i, &r) in data.original_row().iter().enumerate() {
        let slot = kept.get_mut(r).ok_or_else(|| {
            format_error(
                input,
                format!("row {r} of the dataset is not one of the input's {frames} frames"),
            )
        })?;
        // A dataset's original rows are distinct and it has at least one, so no frame is
        // counted twice and at least one episode is kept.
        *slot = true;
        let old = &before.values[r * k..(r + 1) * k];
        if old
            .iter()
            .zip(data.actions().row(i))
            .any(|(a, b)| a.to_bits() != b.to_bits())
        {
            return Err(format_error(
                input,
                format!(
                    "frame {r}: deleting episodes writes the kept episodes' actions as they \
                     are, and the dataset changes this one (relabel, or drop, not both)"
                ),
            ));
        }
    }
    Ok(kept)
}

/// The values at the kept positions.
fn kept_values<'a>(values: &'a [u32], kept: &'a [bool]) -> impl Iterator<Item = u32> + 'a {
    values
        .iter()
        .zip(kept)
        .filter(|(_, k)| **k)
        .map(|(&v, _)| v)
}

/// Old number -> new: the distinct `values` in ascending order, numbered from 0.
fn renumber(values: impl Iterator<Item = u32>) -> BTreeMap<u32, u32> {
    let distinct: BTreeSet<u32> = values.collect();
    distinct.into_iter().zip(0..).collect()
}

/// The kept episodes renumbered; an error if one is kept in part.
fn renumber_episodes(
    input: &Path,
    episode_of: &[u32],
    kept: &[bool],
) -> Result<BTreeMap<u32, u32>, DataError> {
    let mut frames: BTreeMap<u32, (usize, usize)> = BTreeMap::new();
    for (&e, &k) in episode_of.iter().zip(kept) {
        let (kept, all) = frames.entry(e).or_default();
        *kept += usize::from(k);
        *all += 1;
    }
    if let Some((e, (kept, all))) = frames.iter().find(|(_, (k, a))| 0 < *k && k < a) {
        return Err(format_error(
            input,
            format!(
                "episode {e}: {kept} of its {all} frames are kept; LeRobot deletes whole \
                 episodes (read the dataset with its episode_index as the trajectory)"
            ),
        ));
    }
    Ok(renumber(kept_values(episode_of, kept)))
}

/// Where each kept episode's frames are in the output: `dataset_from_index..dataset_to_index`.
type Spans = BTreeMap<u32, Range<usize>>;

/// Writes the kept frames of every data file (`rows` frames each), renumbered; returns
/// each new episode's span.
fn write_data(
    input: &Path,
    output: &Path,
    files: &[PathBuf],
    rows: &[usize],
    plan: &Renumbering,
) -> Result<Spans, DataError> {
    let mut spans = Spans::new();
    let (mut start, mut index) = (0, 0);
    for (file, &n) in files.iter().zip(rows) {
        let rows = start..start + n;
        start += n;
        let keep = runs(&plan.kept[rows.clone()]);
        if keep.is_empty() {
            continue;
        }
        let (mut new_index, mut new_episode, mut new_task) = (Vec::new(), Vec::new(), Vec::new());
        for r in rows.filter(|&r| plan.kept[r]) {
            let episode = plan.episodes[&plan.episode_of[r]];
            let span = spans.entry(episode).or_insert(index..index);
            if span.end != index {
                return Err(format_error(
                    file,
                    format!(
                        "the frames of episode {} are not consecutive",
                        plan.episode_of[r]
                    ),
                ));
            }
            span.end += 1;
            new_index.push(index as f64);
            new_episode.push(f64::from(episode));
            new_task.push(f64::from(plan.tasks[&plan.task_of[r]]));
            index += 1;
        }
        rewrite_columns(
            file,
            &in_output(input, output, file)?,
            &keep,
            &[
                (INDEX, column(new_index)?),
                (EPISODE, column(new_episode)?),
                (TASK, column(new_task)?),
            ],
        )?;
    }
    Ok(spans)
}

/// One value per row.
fn column(values: Vec<f64>) -> Result<Matrix, DataError> {
    Matrix::new(values.len(), 1, values)
}

/// Writes the kept episodes' rows of every `meta/episodes` file, renumbered; returns their
/// `stats/*` columns.
fn write_episodes(
    input: &Path,
    output: &Path,
    episodes: &BTreeMap<u32, u32>,
    spans: &Spans,
) -> Result<Vec<(String, Numbers)>, DataError> {
    let mut stats: Vec<(String, Numbers)> = Vec::new();
    let mut seen = BTreeSet::new();
    for file in parquet_files(&input.join("meta").join("episodes"))? {
        let schema = file_schema(&file)?;
        let stat_columns: Vec<&str> = schema
            .fields()
            .iter()
            .map(|f| f.name().as_str())
            .filter(|n| n.starts_with("stats/"))
            .collect();
        let mut keys = stat_columns.clone();
        keys.push(EPISODE);
        let meta = read_frames(std::slice::from_ref(&file), &keys)?;
        let old = indices(&file, EPISODE, &meta.columns[EPISODE].values)?;
        let kept: Vec<bool> = old.iter().map(|e| episodes.contains_key(e)).collect();
        let keep = runs(&kept);
        if keep.is_empty() {
            continue;
        }
        let (mut new_episode, mut from, mut to) = (Vec::new(), Vec::new(), Vec::new());
        for e in kept_values(&old, &kept) {
            let new = episodes[&e];
            if !seen.insert(new) {
                return Err(format_error(&file, format!("episode {e} has two rows")));
            }
            let span = spans.get(&new).cloned().unwrap_or_default();
            new_episode.push(f64::from(new));
            from.push(span.start as f64);
            to.push(span.end as f64);
        }
        rewrite_columns(
            &file,
            &in_output(input, output, &file)?,
            &keep,
            &[
                (EPISODE, column(new_episode)?),
                ("dataset_from_index", column(from)?),
                ("dataset_to_index", column(to)?),
            ],
        )?;
        for name in stat_columns {
            let numbers = &meta.columns[name];
            let values = numbers
                .values
                .chunks(numbers.width.max(1))
                .zip(&kept)
                .filter(|(_, k)| **k)
                .flat_map(|(row, _)| row.iter().copied());
            match stats.iter_mut().find(|(n, _)| n == name) {
                Some((_, all)) if all.shape == numbers.shape => all.values.extend(values),
                Some(_) => {
                    return Err(format_error(
                        &file,
                        format!("column '{name}' has another shape than in earlier files"),
                    ));
                }
                None => stats.push((
                    name.to_owned(),
                    Numbers {
                        width: numbers.width,
                        shape: numbers.shape.clone(),
                        integer: numbers.integer,
                        values: values.collect(),
                    },
                )),
            }
        }
    }
    if let Some((old, _)) = episodes.iter().find(|(_, new)| !seen.contains(new)) {
        return Err(format_error(
            &input.join("meta").join("episodes"),
            format!("episode {old} has frames but no row here"),
        ));
    }
    Ok(stats)
}

/// Rewrites `meta/tasks.parquet` with the kept tasks, renumbered, unless every task is kept
/// under its own number (the input's copy stays then).
fn write_tasks(input: &Path, output: &Path, tasks: &BTreeMap<u32, u32>) -> Result<(), DataError> {
    let path = input.join("meta").join("tasks.parquet");
    if !path.is_file() {
        return Ok(());
    }
    let old = indices(
        &path,
        TASK,
        &read_frames(std::slice::from_ref(&path), &[TASK])?.columns[TASK].values,
    )?;
    let kept: Vec<bool> = old.iter().map(|t| tasks.contains_key(t)).collect();
    let new: Vec<f64> = kept_values(&old, &kept)
        .map(|t| f64::from(tasks[&t]))
        .collect();
    if new.len() != tasks.len() {
        return Err(format_error(
            &path,
            format!(
                "the kept episodes use {} tasks, {} of them listed here",
                tasks.len(),
                new.len()
            ),
        ));
    }
    if tasks.iter().all(|(old, new)| old == new) && new.len() == old.len() {
        return Ok(());
    }
    rewrite_columns(
        &path,
        &in_output(input, output, &path)?,
        &runs(&kept),
        &[(TASK, column(new)?)],
    )
}

/// The ranges of consecutive `true`s.
fn runs(flags: &[bool]) -> Vec<Range<usize>> {
    let mut runs: Vec<Range<usize>> = Vec::new();
    for (i, _) in flags.iter().enumerate().filter(|(_, f)| **f) {
        match runs.last_mut() {
            Some(run) if run.end == i => run.end += 1,
            _ => runs.push(i..i + 1),
        }
    }
    runs
}

/// The top-level entries of a JSON object, their values as written.
struct Entries<'a>(Vec<(String, &'a RawValue)>);

impl<'de> Deserialize<'de> for Entries<'de> {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Visit;
        impl<'de> serde::de::Visitor<'de> for Visit {
            type Value = Entries<'de>;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a JSON object")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<Self::Value, A::Error> {
                let mut entries = Vec::new();
                while let Some(entry) = map.next_entry()? {
                    entries.push(entry);
                }
                Ok(Entries(entries))
            }
        }
        deserializer.deserialize_map(Visit)
    }
}

/// Sets the totals of `meta/info.json` (`path`) as LeRobot does after deleting episodes:
/// `total_episodes`, `total_frames`, `total_tasks`, and `splits` to `{"train": "0:<episodes>"}`
/// (four-space indent, as LeRobot writes it). Every other byte of the file is kept.
fn set_totals(path: &Path, episodes: usize, frames: usize, tasks: usize) -> Result<(), DataError> {
    let text = std::fs::read_to_string(path).map_err(read_error(path))?;
    let entries: Entries<'_> = serde_json::from_str(&text)
        .map_err(|e| format_error(path, format!("line {}: {e}", e.line())))?;
    let mut edits: Vec<(Range<usize>, String)> = Vec::new();
    for (key, value) in [
        ("total_episodes", episodes.to_string()),
        ("total_frames", frames.to_string()),
        ("total_tasks", tasks.to_string()),
        (
            "splits",
            format!("{{\n        \"train\": \"0:{episodes}\"\n    }}"),
        ),
    ] {
        let raw = entries
            .0
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, raw)| raw.get())
            .ok_or_else(|| format_error(path, format!("no \"{key}\"")))?;
        // `raw` is a slice of `text`: its offset is the distance between their starts.
        let start = (raw.as_ptr() as usize)
            .checked_sub(text.as_ptr() as usize)
            .filter(|start| start + raw.len() <= text.len())
            .ok_or_else(|| format_error(path, format!("\"{key}\" not found in the text")))?;
        edits.push((start..start + raw.len(), value));
    }
    edits.sort_by_key(|(range, _)| std::cmp::Reverse(range.start));
    let mut text = text;
    for (range, value) in edits {
        text.replace_range(range, &value);
    }
    std::fs::write(path, text).map_err(write_error(path))
}
