//! LeRobot datasets (codebase versions v2.1 and v3.0), read from the dataset's root
//! directory and written back as a complete dataset.
//!
//! Both versions keep frames in parquet files under `data/` (v2.1: one file per episode,
//! `data/chunk-000/episode_000000.parquet`; v3.0: several episodes per file,
//! `data/chunk-000/file-000.parquet`) and describe them in `meta/info.json`. The files are
//! read in path order, which is the frame order of the dataset (the zero-padded names
//! sort as numbers), so row `i` of the [`Dataset`] is frame `i` of the data files.
//!
//! Roles: states are the `observation.state` feature (more vector features with
//! `--states observation.state,observation.velocity`), actions the `action` feature; each
//! column of a vector feature is named `<feature>.<name>` after the feature's `names` in
//! `meta/info.json` (`<feature>.<i>` where it has none). The trajectory is `episode_index`,
//! the step `frame_index` and the group `task_index`. Images and videos are not read.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::cast::AsArray;
use arrow_array::types::{
    Float32Type, Float64Type, Int8Type, Int16Type, Int32Type, Int64Type, UInt8Type, UInt16Type,
    UInt32Type, UInt64Type,
};
use arrow_array::{
    Array, ArrayRef, FixedSizeListArray, Float32Array, Float64Array, Int64Array, ListArray,
    RecordBatch,
};
use arrow_buffer::OffsetBuffer;
use arrow_schema::{DataType, Schema};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::file::properties::WriterProperties;
use serde_json::Value;

use super::select::{self, ColumnRole, ColumnUse, Parts};
use super::{Columns, Loaded, OptionalColumn, ReadOptions, format_error, read_error};
use crate::{DataError, Dataset, Matrix};

const STATE_FEATURE: &str = "observation.state";
const ACTION_FEATURE: &str = "action";
pub(super) const EPISODE: &str = "episode_index";
const FRAME: &str = "frame_index";
pub(super) const TASK: &str = "task_index";

/// Whether `path` is the root of a LeRobot dataset.
pub fn is_dataset(path: &Path) -> bool {
    path.join("meta").join("info.json").is_file()
}

/// Whether Concord can delete episodes from the LeRobot dataset `root` (what
/// `concord clean --resolve drop-episodes` does to a dataset written back): a v3.0 dataset
/// without video features. An error says why not, in one line naming `meta/info.json`.
pub fn can_drop_episodes(root: &Path) -> Result<(), DataError> {
    let info = read_info(root)?;
    let path = root.join("meta").join("info.json");
    if info.version != "v3.0" {
        return Err(format_error(
            &path,
            format!(
                "Concord deletes episodes from LeRobot v3.0 datasets (as LeRobot's own \
                 delete_episodes does), this one is {}: convert it with LeRobot's \
                 convert_dataset_v21_to_v30 first, or write the kept rows to a .csv or .json \
                 file",
                info.version
            ),
        ));
    }
    if let Some(video) = info
        .features
        .keys()
        .find(|k| info.dtype(k) == Some("video"))
    {
        return Err(format_error(
            &path,
            format!(
                "feature '{video}' is a video, and deleting episodes re-encodes video \
                 files, which Concord does not do: write the kept rows to a .csv or .json \
                 file instead, and delete the dropped episodes from the dataset with the \
                 lerobot-edit-dataset --operation.type delete_episodes command clean prints \
                 then"
            ),
        ));
    }
    Ok(())
}

/// `meta/info.json`, as far as Concord needs it.
pub(super) struct Info {
    pub version: String,
    /// Every feature with its `dtype`, `shape` and `names`, by key.
    pub features: BTreeMap<String, Value>,
}

fn read_info(root: &Path) -> Result<Info, DataError> {
    let path = root.join("meta").join("info.json");
    let text = std::fs::read_to_string(&path).map_err(read_error(&path))?;
    let value: Value = serde_json::from_str(&text)
        .map_err(|e| format_error(&path, format!("line {}: {e}", e.line())))?;
    let version = value
        .get("codebase_version")
        .and_then(Value::as_str)
        .ok_or_else(|| format_error(&path, "no \"codebase_version\""))?
        .to_owned();
    if !matches!(version.as_str(), "v2.0" | "v2.1" | "v3.0") {
        return Err(format_error(
            &path,
            format!("codebase_version {version} is not supported (v2.1 and v3.0 are)"),
        ));
    }
    let features = value
        .get("features")
        .and_then(Value::as_object)
        .ok_or_else(|| format_error(&path, "no \"features\" object"))?
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    Ok(Info { version, features })
}

impl Info {
    fn dtype(&self, key: &str) -> Option<&str> {
        self.features.get(key)?.get("dtype")?.as_str()
    }

    /// Column names of a vector feature: `<key>.<name>` from its `names` (a list, or
    /// LeRobot's older `{"motors": [...]}` form), else `<key>.<i>`.
    fn column_names(&self, key: &str, width: usize) -> Vec<String> {
        let names = self.features.get(key).and_then(|f| f.get("names"));
        let list = match names {
            Some(Value::Array(list)) => Some(list.clone()),
            Some(Value::Object(map)) if map.len() == 1 => {
                map.values().next().and_then(Value::as_array).cloned()
            }
            _ => None,
        };
        let list: Option<Vec<String>> = list
            .filter(|l| l.len() == width)
            .and_then(|l| l.iter().map(|v| v.as_str().map(str::to_owned)).collect());
        match list {
            Some(names) => names.iter().map(|n| format!("{key}.{n}")).collect(),
            None => (0..width).map(|i| format!("{key}.{i}")).collect(),
        }
    }

    fn is_media(&self, key: &str) -> bool {
        matches!(self.dtype(key), Some("image" | "video"))
    }
}

/// The data files in frame order.
pub(super) fn data_files(root: &Path) -> Result<Vec<PathBuf>, DataError> {
    let files = parquet_files(&root.join("data"))?;
    if files.is_empty() {
        return Err(format_error(root, "no parquet files under data/"));
    }
    Ok(files)
}

/// Every parquet file under `dir`, sorted by path.
pub(super) fn parquet_files(dir: &Path) -> Result<Vec<PathBuf>, DataError> {
    let mut files = Vec::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(dir) = pending.pop() {
        for entry in std::fs::read_dir(&dir).map_err(read_error(&dir))? {
            let path = entry.map_err(read_error(&dir))?.path();
            if path.is_dir() {
                pending.push(path);
            } else if path.extension().is_some_and(|e| e == "parquet") {
                files.push(path);
            }
        }
    }
    files.sort();
    Ok(files)
}

/// One column of a parquet file as numbers: `width` values per row (a list column's, nested
/// lists flattened row by row; a scalar column's one value).
pub(super) struct Numbers {
    pub width: usize,
    /// The length of each list level (empty for a scalar column); `width` is their product.
    pub shape: Vec<usize>,
    /// Whether the values are integers in the file.
    pub integer: bool,
    pub values: Vec<f64>,
}

fn numbers(path: &Path, name: &str, array: &dyn Array) -> Result<Numbers, DataError> {
    let bad = |what: String| format_error(path, format!("column '{name}': {what}"));
    let (shape, leaves) = flatten(array, &bad, 0)?;
    let width = shape.iter().product::<usize>();
    let values = scalars(leaves.as_ref())
        .ok_or_else(|| bad(format!("type {} is not numeric", array.data_type())))?;
    if let Some(what) = super::non_finite(&values, width) {
        return Err(bad(what));
    }
    Ok(Numbers {
        width,
        shape,
        integer: leaves.data_type().is_integer(),
        values,
    })
}

/// The length of each list level of `array` (the same in every row) and the values below
/// the innermost one; `depth` is how many levels lie above `array`.
fn flatten(
    array: &dyn Array,
    bad: &dyn Fn(String) -> DataError,
    depth: usize,
) -> Result<(Vec<usize>, ArrayRef), DataError> {
    if array.null_count() > 0 {
        return Err(bad("has missing values".into()));
    }
    let rows = array.len();
    let (width, child): (usize, ArrayRef) = match array.data_type() {
        DataType::FixedSizeList(_, size) => {
            let list = array.as_fixed_size_list();
            let width = usize::try_from(*size).map_err(|_| bad("negative list size".into()))?;
            (width, list.values().slice(0, rows * width))
        }
        DataType::List(_) => {
            let list = array.as_list::<i32>();
            let offsets = list.offsets();
            let first = offsets.first() as usize;
            let last = offsets.last() as usize;
            let width = (last - first).checked_div(rows).unwrap_or(0);
            if let Some(i) = (0..rows).find(|&i| list.value_length(i) as usize != width) {
                let row = if depth == 0 { "row" } else { "nested list" };
                return Err(bad(format!(
                    "{row} {i} has {} values, the first {row} {width}",
                    list.value_length(i)
                )));
            }
            (width, list.values().slice(first, last - first))
        }
        _ => return Ok((Vec::new(), array.slice(0, rows))),
    };
    let (mut shape, leaves) = flatten(child.as_ref(), bad, depth + 1)?;
    shape.insert(0, width);
    Ok((shape, leaves))
}

/// A primitive array's values as `f64` (`None` for a non-numeric type).
// One cast for every type: `From` does not exist for the 64-bit integers.
#[allow(clippy::cast_lossless)]
fn scalars(array: &dyn Array) -> Option<Vec<f64>> {
    macro_rules! widen {
        ($($t:ty),*) => {
            $(if let Some(a) = array.as_primitive_opt::<$t>() {
                return Some(a.values().iter().map(|&v| v as f64).collect());
            })*
        };
    }
    widen!(
        Float64Type,
        Float32Type,
        Int64Type,
        Int32Type,
        Int16Type,
        Int8Type,
        UInt64Type,
        UInt32Type,
        UInt16Type,
        UInt8Type
    );
    array.as_boolean_opt().map(|a| {
        a.iter()
            .map(|v| f64::from(u8::from(v == Some(true))))
            .collect()
    })
}

/// Which feature keys of the data files play which role.
struct Selection {
    states: Vec<String>,
    actions: Vec<String>,
    trajectory: Option<String>,
    step: Option<String>,
    group: Option<String>,
}

fn select_keys(
    root: &Path,
    schema: &Schema,
    info: &Info,
    options: &ReadOptions,
) -> Result<Selection, DataError> {
    let fields: Vec<String> = schema
        .fields()
        .iter()
        .map(|f| f.name().clone())
        .filter(|n| !info.is_media(n))
        .collect();
    let keys =
        |choice: &Columns, default: &str| choice.choose(root, &fields, || vec![default.to_owned()]);
    let states = keys(&options.states, STATE_FEATURE)?;
    let actions = keys(&options.actions, ACTION_FEATURE)?;
    let optional = |choice: &OptionalColumn, default: &str| -> Result<Option<String>, DataError> {
        match choice {
            OptionalColumn::Absent => Ok(None),
            OptionalColumn::Named(n) if fields.contains(n) => Ok(Some(n.clone())),
            OptionalColumn::Named(n) => Err(super::unknown_column(root, n, &fields)),
            OptionalColumn::Auto => Ok(fields.iter().any(|f| f == default).then(|| default.into())),
        }
    };
    Ok(Selection {
        states,
        actions,
        trajectory: optional(&options.trajectory, EPISODE)?,
        step: optional(&options.step, FRAME)?,
        group: optional(&options.group, TASK)?,
    })
}

/// Reads the selected columns of every data file, in frame order.
pub(super) struct Frames {
    /// Rows of each data file, in order.
    pub rows_per_file: Vec<usize>,
    pub columns: HashMap<String, Numbers>,
}

pub(super) fn read_frames(files: &[PathBuf], keys: &[&str]) -> Result<Frames, DataError> {
    let mut columns: HashMap<String, Numbers> = HashMap::new();
    let mut rows_per_file = Vec::with_capacity(files.len());
    for file in files {
        let mut rows = 0;
        for batch in batches(file, Some(keys))? {
            rows += batch.num_rows();
            for &key in keys {
                let array = batch
                    .column_by_name(key)
                    .ok_or_else(|| format_error(file, format!("no column '{key}'")))?;
                let part = numbers(file, key, array.as_ref())?;
                let slot = columns.entry(key.to_owned()).or_insert(Numbers {
                    width: part.width,
                    shape: part.shape.clone(),
                    integer: part.integer,
                    values: Vec::new(),
                });
                if slot.shape != part.shape {
                    return Err(format_error(
                        file,
                        format!(
                            "column '{key}' has rows of shape {:?}, earlier files {:?}",
                            part.shape, slot.shape
                        ),
                    ));
                }
                slot.values.extend_from_slice(&part.values);
            }
        }
        rows_per_file.push(rows);
    }
    // Files without a row leave a key unseen: it reads as an empty scalar column (so that
    // every key the caller asked for is there to index).
    for &key in keys {
        columns.entry(key.to_owned()).or_insert(Numbers {
            width: 1,
            shape: Vec::new(),
            integer: false,
            values: Vec::new(),
        });
    }
    Ok(Frames {
        rows_per_file,
        columns,
    })
}

/// Every record batch of a parquet file, optionally only some top-level columns.
fn batches(file: &Path, keys: Option<&[&str]>) -> Result<Vec<RecordBatch>, DataError> {
    let parquet_error = |e: parquet::errors::ParquetError| format_error(file, e.to_string());
    let handle = File::open(file).map_err(read_error(file))?;
    let mut builder = ParquetRecordBatchReaderBuilder::try_new(handle).map_err(parquet_error)?;
    if let Some(keys) = keys {
        let schema = builder.schema().clone();
        let roots: Vec<usize> = keys
            .iter()
            .map(|k| {
                schema
                    .index_of(k)
                    .map_err(|_| format_error(file, format!("no column '{k}'")))
            })
            .collect::<Result<_, _>>()?;
        let mask = parquet::arrow::ProjectionMask::roots(builder.parquet_schema(), roots);
        builder = builder.with_projection(mask);
    }
    let reader = builder.build().map_err(parquet_error)?;
    reader
        .map(|b| b.map_err(|e| format_error(file, e.to_string())))
        .collect()
}

pub(super) fn file_schema(file: &Path) -> Result<Arc<Schema>, DataError> {
    let handle = File::open(file).map_err(read_error(file))?;
    let builder = ParquetRecordBatchReaderBuilder::try_new(handle)
        .map_err(|e| format_error(file, e.to_string()))?;
    Ok(builder.schema().clone())
}

/// Reads a LeRobot dataset directory.
pub(super) fn read(root: &Path, options: &ReadOptions) -> Result<Loaded, DataError> {
    let info = read_info(root)?;
    let files = data_files(root)?;
    let schema = file_schema(&files[0])?;
    let selection = select_keys(root, &schema, &info, options)?;
    let mut keys: Vec<&str> = selection
        .states
        .iter()
        .chain(&selection.actions)
        .map(String::as_str)
        .collect();
    for key in [&selection.trajectory, &selection.step, &selection.group]
        .into_iter()
        .flatten()
    {
        keys.push(key);
    }
    let frames = read_frames(&files, &keys)?;
    let rows: usize = frames.rows_per_file.iter().sum();
    let gather = |features: &[String]| -> Result<(Matrix, Vec<String>), DataError> {
        let mut names = Vec::new();
        let parts: Vec<&Numbers> = features.iter().map(|k| &frames.columns[k]).collect();
        for (key, part) in features.iter().zip(&parts) {
            names.extend(info.column_names(key, part.width));
        }
        let width: usize = parts.iter().map(|p| p.width).sum();
        let mut values = Vec::with_capacity(rows * width);
        for i in 0..rows {
            for part in &parts {
                values.extend_from_slice(&part.values[i * part.width..(i + 1) * part.width]);
            }
        }
        Ok((Matrix::new(rows, width, values)?, names))
    };
    let (states, state_names) = gather(&selection.states)?;
    let (actions, action_names) = gather(&selection.actions)?;
    let index = |key: &Option<String>| {
        key.as_ref()
            .map(|key| indices(root, key, &frames.columns[key].values))
            .transpose()
    };
    let parts = Parts {
        states,
        actions,
        state_names,
        action_names,
        trajectory: index(&selection.trajectory)?,
        step: index(&selection.step)?,
        group: index(&selection.group)?,
        original_row: None,
        declared: None,
    };
    let data = select::assemble(root, parts, options)?;
    let columns = roles(&schema, &info, &selection, options);
    let mut warnings = Vec::new();
    if selection.trajectory.is_none() && options.trajectory == OptionalColumn::Auto {
        warnings.push(format!(
            "no '{EPISODE}' column; every frame is read as one trajectory"
        ));
    }
    Ok(Loaded {
        data,
        columns,
        warnings,
    })
}

/// A column of indices (episodes, frames, tasks) of the dataset `root` as integers.
pub(super) fn indices(root: &Path, name: &str, values: &[f64]) -> Result<Vec<u32>, DataError> {
    values
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            select::as_index(v).ok_or_else(|| {
                format_error(
                    root,
                    format!("frame {i}, column '{name}': {v} is not a non-negative integer"),
                )
            })
        })
        .collect()
}

/// The role of every column of the data files, and of every video feature.
fn roles(
    schema: &Schema,
    info: &Info,
    selection: &Selection,
    options: &ReadOptions,
) -> Vec<ColumnRole> {
    let by = |choice_is_auto: bool, flag: &str, default: &str| {
        if choice_is_auto {
            format!("LeRobot's '{default}' feature")
        } else {
            format!("named by {flag}")
        }
    };
    let mut names: Vec<String> = schema.fields().iter().map(|f| f.name().clone()).collect();
    for key in info.features.keys() {
        if !names.contains(key) {
            names.push(key.clone());
        }
    }
    names
        .into_iter()
        .map(|name| {
            let is = |key: &Option<String>| key.as_deref() == Some(name.as_str());
            let (used_as, reason) = if selection.states.contains(&name) {
                (
                    ColumnUse::State,
                    by(options.states == Columns::Auto, "--states", STATE_FEATURE),
                )
            } else if selection.actions.contains(&name) {
                (
                    ColumnUse::Action,
                    by(
                        options.actions == Columns::Auto,
                        "--actions",
                        ACTION_FEATURE,
                    ),
                )
            } else if is(&selection.trajectory) {
                (ColumnUse::Trajectory, format!("LeRobot's '{EPISODE}'"))
            } else if is(&selection.step) {
                (ColumnUse::Step, format!("LeRobot's '{FRAME}'"))
            } else if is(&selection.group) {
                (ColumnUse::Group, format!("LeRobot's '{TASK}'"))
            } else if info.is_media(&name) {
                (
                    ColumnUse::Unused,
                    "an image or video: not read, left untouched".into(),
                )
            } else if let Some(kind) = select::bookkeeping(&name) {
                (
                    ColumnUse::Unused,
                    format!("{kind}, never a state; left untouched"),
                )
            } else {
                (
                    ColumnUse::Unused,
                    "not selected (--states to use it); left untouched".into(),
                )
            };
            ColumnRole {
                name,
                used_as,
                reason,
            }
        })
        .collect()
}

/// One data file's rows, and whether any of their actions changed.
struct FileActions {
    file: PathBuf,
    rows: std::ops::Range<usize>,
    changed: bool,
}

/// Creates the directory `output` (not atomic: see `create_like_input`) holding `data`, read
/// from the LeRobot dataset `input`, as a complete dataset:
/// every file copied byte for byte, except the data files whose actions changed (rewritten
/// with only the `action` column's values replaced) and the action statistics of
/// `meta/stats.json` (and of each changed episode) recomputed. When `data` holds only some
/// of the input's frames, they must be whole episodes with their actions unchanged: the
/// others are deleted, and the dataset renumbered, as LeRobot deletes episodes
/// (`lerobot_drop`; v3.0 datasets without videos only, see [`can_drop_episodes`]).
pub(super) fn write_back(
    input: &Path,
    options: &ReadOptions,
    output: &Path,
    data: &Dataset,
) -> Result<(), DataError> {
    let info = read_info(input)?;
    let files = data_files(input)?;
    let schema = file_schema(&files[0])?;
    let selection = select_keys(input, &schema, &info, options)?;
    let [action_key] = &selection.actions[..] else {
        return Err(format_error(
            input,
            "writing a LeRobot dataset back needs exactly one action feature",
        ));
    };
    let frames = read_frames(&files, &[action_key.as_str(), EPISODE])?;
    let rows: usize = frames.rows_per_file.iter().sum();
    let before = &frames.columns[action_key.as_str()];
    if data.action_dim() != before.width {
        return Err(format_error(
            input,
            format!(
                "the dataset has {} action columns, '{action_key}' has {}",
                data.action_dim(),
                before.width
            ),
        ));
    }
    // Fewer rows than frames: episodes were dropped (more is an error below).
    if data.len() < rows {
        return super::lerobot_drop::write(input, &info, output, &files, &frames, action_key, data);
    }
    let episodes = &frames.columns[EPISODE].values;
    let after = super::dropin::actions_in_source_order(input, data, rows)?;
    let mut start = 0;
    let plan: Vec<FileActions> = files
        .iter()
        .zip(&frames.rows_per_file)
        .map(|(file, &n)| {
            let range = start..start + n;
            start += n;
            let k = before.width;
            let changed = before.values[range.start * k..range.end * k]
                .iter()
                .zip(after.as_slice()[range.start * k..range.end * k].iter())
                .any(|(a, b)| a.to_bits() != b.to_bits());
            FileActions {
                file: file.clone(),
                rows: range,
                changed,
            }
        })
        .collect();
    let changed_episodes: Vec<u32> = {
        let mut set = std::collections::BTreeSet::new();
        let k = before.width;
        for (i, &episode) in episodes.iter().enumerate().take(rows) {
            if before.values[i * k..(i + 1) * k]
                .iter()
                .zip(after.row(i))
                .any(|(a, b)| a.to_bits() != b.to_bits())
            {
                set.insert(episode as u32);
            }
        }
        set.into_iter().collect()
    };
    std::fs::create_dir(output).map_err(write_error(output))?;
    copy_tree(input, output, &|_| false)?;
    for part in plan.iter().filter(|p| p.changed) {
        let k = after.cols();
        let values = Matrix::new(
            part.rows.len(),
            k,
            after.as_slice()[part.rows.start * k..part.rows.end * k].to_vec(),
        )?;
        rewrite_columns(
            &part.file,
            &in_output(input, output, &part.file)?,
            std::slice::from_ref(&(0..part.rows.len())),
            &[(action_key, values)],
        )?;
    }
    if !changed_episodes.is_empty() {
        super::lerobot_stats::update(
            input,
            output,
            &info.version,
            action_key,
            &after,
            episodes,
            &changed_episodes,
        )?;
    }
    Ok(())
}

/// Where the input's `file` goes in `output` (its directories created).
pub(super) fn in_output(input: &Path, output: &Path, file: &Path) -> Result<PathBuf, DataError> {
    let relative = file
        .strip_prefix(input)
        .map_err(|_| format_error(file, "outside the dataset's directory"))?;
    let target = output.join(relative);
    if let Some(parent) = target.parent() {
        std::fs::create_dir_all(parent).map_err(write_error(parent))?;
    }
    Ok(target)
}

/// Copies every file and directory of `from` into the (existing, empty) `to`, but those
/// for which `skip` (given the path in `from`) is true.
pub(super) fn copy_tree(
    from: &Path,
    to: &Path,
    skip: &dyn Fn(&Path) -> bool,
) -> Result<(), DataError> {
    for entry in std::fs::read_dir(from).map_err(read_error(from))? {
        let entry = entry.map_err(read_error(from))?;
        let source = entry.path();
        if skip(&source) {
            continue;
        }
        let target = to.join(entry.file_name());
        let kind = entry.file_type().map_err(read_error(&source))?;
        if kind.is_dir() {
            std::fs::create_dir(&target).map_err(write_error(&target))?;
            copy_tree(&source, &target, skip)?;
        } else {
            std::fs::copy(&source, &target).map_err(write_error(&target))?;
        }
    }
    Ok(())
}

pub(super) fn write_error(path: &Path) -> impl FnOnce(std::io::Error) -> DataError + '_ {
    move |source| DataError::Write {
        path: path.to_path_buf(),
        source,
    }
}

/// Rewrites one parquet file with only the rows `keep` (ranges of row numbers, ascending)
/// and some columns' values replaced: `(name, values)` with one matrix row per kept row.
/// The schema (with its metadata), every other column, the compression and the row-group
/// size are kept.
pub(super) fn rewrite_columns(
    source: &Path,
    target: &Path,
    keep: &[std::ops::Range<usize>],
    replacements: &[(&str, Matrix)],
) -> Result<(), DataError> {
    let handle = File::open(source).map_err(read_error(source))?;
    let builder = ParquetRecordBatchReaderBuilder::try_new(handle)
        .map_err(|e| format_error(source, e.to_string()))?;
    let schema = builder.schema().clone();
    let compression = builder
        .metadata()
        .row_groups()
        .first()
        .and_then(|g| g.columns().first())
        .map(|c| c.compression());
    let row_group_rows = builder
        .metadata()
        .row_groups()
        .iter()
        .map(|g| g.num_rows().max(1) as usize)
        .max()
        .unwrap_or(1 << 20);
    let reader = builder
        .build()
        .map_err(|e| format_error(source, e.to_string()))?;
    let columns: Vec<(usize, &Matrix)> = replacements
        .iter()
        .map(|(name, values)| {
            schema
                .index_of(name)
                .map(|j| (j, values))
                .map_err(|_| format_error(source, format!("no column '{name}'")))
        })
        .collect::<Result<_, _>>()?;
    let mut props = WriterProperties::builder().set_max_row_group_row_count(Some(row_group_rows));
    if let Some(c) = compression {
        props = props.set_compression(c);
    }
    let out = File::create(target).map_err(write_error(target))?;
    let fail = |e: parquet::errors::ParquetError| format_error(target, e.to_string());
    let mut writer =
        ArrowWriter::try_new(out, schema.clone(), Some(props.build())).map_err(fail)?;
    let (mut next, mut written) = (0, 0);
    for batch in reader {
        let batch = batch.map_err(|e| format_error(source, e.to_string()))?;
        let batch_rows = next..next + batch.num_rows();
        next = batch_rows.end;
        for range in keep {
            let (start, end) = (
                range.start.max(batch_rows.start),
                range.end.min(batch_rows.end),
            );
            if start >= end {
                continue;
            }
            let part = batch.slice(start - batch_rows.start, end - start);
            let mut arrays: Vec<ArrayRef> = part.columns().to_vec();
            for &(j, values) in &columns {
                arrays[j] = replaced(
                    source,
                    arrays[j].as_ref(),
                    values,
                    written..written + end - start,
                )?;
            }
            written += end - start;
            let part = RecordBatch::try_new(schema.clone(), arrays)
                .map_err(|e| format_error(target, e.to_string()))?;
            writer.write(&part).map_err(fail)?;
        }
    }
    writer.close().map_err(fail)?;
    if let Some(range) = keep.iter().find(|r| r.end > next) {
        return Err(format_error(
            source,
            format!("{next} rows, but rows up to {} were to be kept", range.end),
        ));
    }
    if let Some((_, values)) = columns.iter().find(|(_, v)| v.rows() != written) {
        return Err(format_error(
            source,
            format!(
                "{written} rows kept, but {} replacement values",
                values.rows()
            ),
        ));
    }
    Ok(())
}

/// A list (or scalar) column of the same type with `rows` of `values` as its values.
fn replaced(
    path: &Path,
    array: &dyn Array,
    values: &Matrix,
    rows: std::ops::Range<usize>,
) -> Result<ArrayRef, DataError> {
    let k = values.cols();
    let slice = values
        .as_slice()
        .get(rows.start * k..rows.end * k)
        .ok_or_else(|| format_error(path, "fewer replacement values than rows"))?;
    let child = |like: &DataType| -> Result<ArrayRef, DataError> {
        match like {
            // Labels are values some demonstrator gave, so narrowing is exact.
            DataType::Float32 => Ok(Arc::new(Float32Array::from_iter_values(
                slice.iter().map(|&v| v as f32),
            ))),
            DataType::Float64 => Ok(Arc::new(Float64Array::from_iter_values(
                slice.iter().copied(),
            ))),
            DataType::Int64 => Ok(Arc::new(Int64Array::from_iter_values(
                slice.iter().map(|&v| v as i64),
            ))),
            other => Err(format_error(
                path,
                format!("values of type {other} cannot be written back"),
            )),
        }
    };
    let fail = |e: arrow_schema::ArrowError| format_error(path, e.to_string());
    match array.data_type() {
        DataType::FixedSizeList(field, size) => {
            let list = array.as_fixed_size_list();
            let new = FixedSizeListArray::try_new(
                field.clone(),
                *size,
                child(field.data_type())?,
                list.nulls().cloned(),
            )
            .map_err(fail)?;
            Ok(Arc::new(new))
        }
        DataType::List(field) => {
            let list = array.as_list::<i32>();
            if let Some(i) = (0..list.len()).find(|&i| list.value_length(i) as usize != k) {
                return Err(format_error(
                    path,
                    format!("row {i} has {} values, not {k}", list.value_length(i)),
                ));
            }
            let offsets = OffsetBuffer::from_lengths(std::iter::repeat_n(k, list.len()));
            let new = ListArray::try_new(
                field.clone(),
                offsets,
                child(field.data_type())?,
                list.nulls().cloned(),
            )
            .map_err(fail)?;
            Ok(Arc::new(new))
        }
        scalar if k == 1 => child(scalar),
        other => Err(format_error(
            path,
            format!("a column of type {other} cannot be written back"),
        )),
    }
}
