//! robomimic and Minari HDF5 files, read with the pure-Rust `hdf5-pure` crate and written
//! back by patching the action values in a byte copy of the input.
//!
//! **robomimic** (also MimicGen, LIBERO): `data/demo_N/{obs/<key>, actions, rewards, dones,
//! states}` with attributes `total` and `env_args` on `data`, `num_samples` on each demo,
//! and filter keys under `mask/`. States are the low-dimensional `obs` keys (every 1-D or
//! 2-D numeric dataset, images excluded; `--states eef_pos,joint_feat` to choose), actions
//! `actions`, the trajectory the demo's number `N`, the step the row within the demo. The
//! `states` dataset is the simulator's state, not an observation, and is not read.
//!
//! **Minari**: `episode_N/{observations, actions, rewards, terminations, truncations}`,
//! where `observations` has one row more than `actions` (the final observation) and is a
//! dataset or, for a dictionary observation space, a group of datasets. Row `t` pairs
//! observation `t` with action `t`.
//!
//! Demos and episodes are read in the order of their numbers. Columns are named
//! `<key>` (a 1-D dataset) or `<key>.<i>` (column `i` of a 2-D one).
//!
//! A cleaned file is the input copied byte for byte, with the changed values of each
//! episode's `actions` written over their raw bytes (same type, same byte order): every
//! other group, dataset, attribute, mask and byte is unchanged.

use std::path::Path;

use hdf5_pure::{DType, File};

use super::select::{self, ColumnRole, ColumnUse, Parts};
use super::{Columns, Limits, Loaded, ReadOptions, format_error};
use crate::{DataError, Dataset, Matrix};

/// The two layouts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Robomimic,
    Minari,
}

/// One demo or episode: its number and group path.
struct Episode {
    number: u32,
    group: String,
}

fn hdf5_error(path: &Path) -> impl Fn(hdf5_pure::Error) -> DataError + '_ {
    move |e| format_error(path, e.to_string())
}

/// The numbered groups `prefix<N>` among `names`, by number.
fn numbered(names: &[String], prefix: &str, parent: &str) -> Vec<Episode> {
    let mut found: Vec<Episode> = names
        .iter()
        .filter_map(|name| {
            let number = name.strip_prefix(prefix)?.parse::<u32>().ok()?;
            Some(Episode {
                number,
                group: format!("{parent}{name}"),
            })
        })
        .collect();
    found.sort_by_key(|e| e.number);
    found
}

fn layout(path: &Path, file: &File) -> Result<(Kind, Vec<Episode>), DataError> {
    let err = hdf5_error(path);
    let top = file.root().groups().map_err(&err)?;
    if top.iter().any(|g| g == "data") {
        let demos = file.group("data").map_err(&err)?.groups().map_err(&err)?;
        let episodes = numbered(&demos, "demo_", "data/");
        if !episodes.is_empty() {
            return Ok((Kind::Robomimic, episodes));
        }
    }
    let episodes = numbered(&top, "episode_", "");
    if !episodes.is_empty() {
        return Ok((Kind::Minari, episodes));
    }
    Err(format_error(
        path,
        format!(
            "neither a robomimic file (data/demo_N groups) nor a Minari file (episode_N \
             groups); top-level groups: {}",
            top.join(", ")
        ),
    ))
}

/// A numeric dataset as rows of `f64`, with its row count and width.
struct Table {
    rows: usize,
    width: usize,
    values: Vec<f64>,
}

fn table(path: &Path, file: &File, name: &str, limits: &Limits) -> Result<Table, DataError> {
    let err = hdf5_error(path);
    let dataset = file.dataset(name).map_err(&err)?;
    let shape = dataset.shape().map_err(&err)?;
    let (rows, width) = match shape[..] {
        [rows] => (rows as usize, 1),
        [rows, width] => (rows as usize, width as usize),
        _ => {
            return Err(format_error(
                path,
                format!("'{name}' has shape {shape:?}; expected 1 or 2 dimensions"),
            ));
        }
    };
    if !is_numeric(&dataset.dtype().map_err(&err)?) {
        return Err(format_error(path, format!("'{name}' is not numeric")));
    }
    // Checked before reading: a declared shape is only a claim (compressed data can be
    // far larger than the file, a damaged header far larger still).
    limits.check(
        path,
        (rows as u64).saturating_mul(width as u64).saturating_mul(8),
    )?;
    let values = dataset.read_f64().map_err(&err)?;
    // A damaged file can declare one shape and hold another (found by `cargo xtask fuzz`).
    if rows.checked_mul(width) != Some(values.len()) {
        return Err(format_error(
            path,
            format!(
                "'{name}' declares shape {shape:?} but holds {} values",
                values.len()
            ),
        ));
    }
    if let Some(what) = super::non_finite(&values, width) {
        return Err(format_error(path, format!("'{name}' {what}")));
    }
    Ok(Table {
        rows,
        width,
        values,
    })
}

fn is_numeric(dtype: &DType) -> bool {
    matches!(
        dtype,
        DType::F32
            | DType::F64
            | DType::I8
            | DType::I16
            | DType::I32
            | DType::I64
            | DType::U8
            | DType::U16
            | DType::U32
            | DType::U64
    )
}

/// Whether a dataset is a low-dimensional numeric one (not an image).
fn is_low_dim(file: &File, name: &str) -> bool {
    file.dataset(name).is_ok_and(|d| {
        d.shape().is_ok_and(|s| s.len() <= 2) && d.dtype().is_ok_and(|t| is_numeric(&t))
    })
}

/// Where an episode's observations are: the group of per-key datasets (robomimic's
/// `obs`, a Minari dictionary space) or one dataset (a Minari box space).
enum Observations {
    Keys(String),
    Single(String),
}

fn observations(
    path: &Path,
    file: &File,
    kind: Kind,
    episode: &str,
) -> Result<Observations, DataError> {
    let err = hdf5_error(path);
    let group = file.group(episode).map_err(&err)?;
    match kind {
        Kind::Robomimic => Ok(Observations::Keys(format!("{episode}/obs"))),
        Kind::Minari
            if group
                .groups()
                .map_err(&err)?
                .iter()
                .any(|g| g == "observations") =>
        {
            Ok(Observations::Keys(format!("{episode}/observations")))
        }
        Kind::Minari => Ok(Observations::Single(format!("{episode}/observations"))),
    }
}

/// The state keys (dataset names within the observation group) and the action dataset
/// name, by the options, checked against the first episode.
struct Keys {
    states: Vec<String>,
    action: String,
    /// Every observation key of the first episode, for the roles.
    all_observations: Vec<String>,
}

fn keys(
    path: &Path,
    file: &File,
    kind: Kind,
    first: &Episode,
    options: &ReadOptions,
) -> Result<Keys, DataError> {
    let err = hdf5_error(path);
    let observed = observations(path, file, kind, &first.group)?;
    let all_observations = match &observed {
        Observations::Keys(group) => file.group(group).map_err(&err)?.datasets().map_err(&err)?,
        Observations::Single(_) => vec!["observations".to_owned()],
    };
    let low_dim: Vec<String> = all_observations
        .iter()
        .filter(|k| match &observed {
            Observations::Keys(group) => is_low_dim(file, &format!("{group}/{k}")),
            Observations::Single(name) => is_low_dim(file, name),
        })
        .cloned()
        .collect();
    let states = options.states.choose(path, &low_dim, || low_dim.clone())?;
    if states.is_empty() {
        return Err(format_error(
            path,
            format!("'{}' has no low-dimensional observations", first.group),
        ));
    }
    let episode_datasets = file
        .group(&first.group)
        .map_err(&err)?
        .datasets()
        .map_err(&err)?;
    let action = match &options.actions {
        Columns::Auto => "actions".to_owned(),
        Columns::Names(names) if names.len() == 1 => names[0].clone(),
        _ => {
            return Err(format_error(
                path,
                "--actions names one dataset of each episode (default 'actions')",
            ));
        }
    };
    if !episode_datasets.contains(&action) {
        return Err(super::unknown_column(path, &action, &episode_datasets));
    }
    Ok(Keys {
        states,
        action,
        all_observations,
    })
}

fn column_names(key: &str, width: usize) -> Vec<String> {
    if width == 1 {
        vec![key.to_owned()]
    } else {
        (0..width).map(|i| format!("{key}.{i}")).collect()
    }
}

/// Reads a robomimic or Minari file.
pub(super) fn read(path: &Path, options: &ReadOptions) -> Result<Loaded, DataError> {
    let file = File::open(path).map_err(hdf5_error(path))?;
    let (kind, episodes) = layout(path, &file)?;
    let keys = keys(path, &file, kind, &episodes[0], options)?;
    let mut states = Vec::new();
    let mut actions = Vec::new();
    let mut trajectory = Vec::new();
    let mut step = Vec::new();
    let mut state_names: Option<Vec<String>> = None;
    let mut action_names: Option<Vec<String>> = None;
    for episode in &episodes {
        let action = table(
            path,
            &file,
            &format!("{}/{}", episode.group, keys.action),
            &options.limits,
        )?;
        let n = action.rows;
        let observed = observations(path, &file, kind, &episode.group)?;
        let mut parts = Vec::new();
        let mut names = Vec::new();
        for key in &keys.states {
            let name = match &observed {
                Observations::Keys(group) => format!("{group}/{key}"),
                Observations::Single(name) => name.clone(),
            };
            let t = table(path, &file, &name, &options.limits)?;
            // Minari stores the final observation too; robomimic one per action.
            let expected = if kind == Kind::Minari { n + 1 } else { n };
            if t.rows != expected {
                return Err(format_error(
                    path,
                    format!(
                        "'{name}' has {} rows for {n} actions (expected {expected})",
                        t.rows
                    ),
                ));
            }
            names.extend(column_names(key, t.width));
            parts.push(t);
        }
        for i in 0..n {
            for part in &parts {
                states.extend_from_slice(&part.values[i * part.width..(i + 1) * part.width]);
            }
        }
        let these_actions = column_names(&keys.action, action.width);
        for (seen, these) in [
            (&mut state_names, names),
            (&mut action_names, these_actions),
        ] {
            match seen {
                Some(first) if *first != these => {
                    return Err(format_error(
                        path,
                        format!(
                            "'{}' has other columns ({}) than the first episode ({})",
                            episode.group,
                            these.join(", "),
                            first.join(", ")
                        ),
                    ));
                }
                Some(_) => {}
                None => *seen = Some(these),
            }
        }
        actions.extend_from_slice(&action.values);
        trajectory.extend(std::iter::repeat_n(episode.number, n));
        step.extend((0..n).map(|i| u32::try_from(i).unwrap_or(u32::MAX)));
    }
    let state_names = state_names.unwrap_or_default();
    let action_names = action_names.unwrap_or_default();
    let rows = trajectory.len();
    let parts = Parts {
        states: Matrix::new(rows, state_names.len(), states)?,
        actions: Matrix::new(rows, action_names.len(), actions)?,
        state_names,
        action_names,
        trajectory: Some(trajectory),
        step: Some(step),
        group: None,
        original_row: None,
        declared: None,
    };
    let data = select::assemble(path, parts, options)?;
    Ok(Loaded {
        columns: roles(kind, &keys, options),
        data,
        warnings: Vec::new(),
    })
}

fn roles(kind: Kind, keys: &Keys, options: &ReadOptions) -> Vec<ColumnRole> {
    let role = |name: &str, used_as, reason: &str| ColumnRole {
        name: name.to_owned(),
        used_as,
        reason: reason.to_owned(),
    };
    let observation = if kind == Kind::Robomimic {
        "obs"
    } else {
        "observations"
    };
    let mut roles: Vec<ColumnRole> = keys
        .all_observations
        .iter()
        .map(|k| {
            let name = format!("{observation}/{k}");
            if keys.states.contains(k) {
                let reason = if options.states == Columns::Auto {
                    "a low-dimensional observation"
                } else {
                    "named by --states"
                };
                role(&name, ColumnUse::State, reason)
            } else {
                role(
                    &name,
                    ColumnUse::Unused,
                    "an image or unselected observation; left untouched",
                )
            }
        })
        .collect();
    roles.push(role(
        &keys.action,
        ColumnUse::Action,
        "the episode's actions",
    ));
    let group = if kind == Kind::Robomimic {
        "data/demo_N"
    } else {
        "episode_N"
    };
    roles.push(role(
        group,
        ColumnUse::Trajectory,
        "the demo or episode number N",
    ));
    roles
}

/// Writes `data`, read from `input`, as a copy of `input` whose `actions` datasets hold the
/// cleaned values; every other byte of the file is copied unchanged.
///
/// The values are written over the raw bytes of each changed `actions` dataset, found from
/// its data layout: a contiguous run, or the chunks of an unfiltered chunked dataset.
/// HDF5 stores no checksum over raw data, so nothing else in the file has to change — and
/// nothing does, whatever object-header version wrote the file (h5py writes version 1).
/// A compressed or compact `actions` dataset cannot be rewritten at the same size and is
/// refused before anything is written.
pub(super) fn write_back(
    input: &Path,
    options: &ReadOptions,
    output: &Path,
    data: &Dataset,
) -> Result<(), DataError> {
    let source = File::open(input).map_err(hdf5_error(input))?;
    let (kind, episodes) = layout(input, &source)?;
    let keys = keys(input, &source, kind, &episodes[0], options)?;
    let mut plan: Vec<(RawFloats, std::ops::Range<usize>)> = Vec::new();
    let mut start = 0;
    let mut before = Vec::new();
    for episode in &episodes {
        let name = format!("{}/{}", episode.group, keys.action);
        let t = table(input, &source, &name, &options.limits)?;
        plan.push((
            RawFloats::locate(input, &source, &name)?,
            start..start + t.rows,
        ));
        start += t.rows;
        before.extend(t.values);
    }
    drop(source);
    let after = super::dropin::actions_in_source_order(input, data, start)?;
    let k = after.cols();
    let changed: Vec<_> = plan
        .iter()
        .filter(|(_, rows)| {
            let range = rows.start * k..rows.end * k;
            let (new, old) = (&after.as_slice()[range.clone()], &before[range]);
            new.iter().zip(old).any(|(a, b)| a.to_bits() != b.to_bits())
        })
        .collect();
    if output.exists() {
        return Err(DataError::Write {
            path: output.to_path_buf(),
            source: std::io::ErrorKind::AlreadyExists.into(),
        });
    }
    let write_error = |source| DataError::Write {
        path: output.to_path_buf(),
        source,
    };
    std::fs::copy(input, output).map_err(write_error)?;
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(output)
        .map_err(write_error)?;
    let values = |rows: &std::ops::Range<usize>| rows.start * k..rows.end * k;
    // The located bytes must hold the values the reader decoded: a check, before anything
    // is overwritten, that every layout was understood.
    for (raw, rows) in &changed {
        raw.expect(input, output, &mut file, &before[values(rows)])?;
    }
    for (raw, rows) in &changed {
        raw.overwrite(output, &mut file, &after.as_slice()[values(rows)])?;
    }
    file.sync_all().map_err(write_error)
}

/// Where a dataset's floating-point values lie in the file, and how they are encoded.
#[derive(Debug)]
struct RawFloats {
    /// The dataset's path, for errors.
    name: String,
    /// Runs of consecutive values: a file offset and the row-major indices it holds.
    runs: Vec<(u64, std::ops::Range<usize>)>,
    /// 4 or 8 bytes per value.
    size: usize,
    big_endian: bool,
}

impl RawFloats {
    fn locate(path: &Path, file: &File, name: &str) -> Result<Self, DataError> {
        use hdf5_pure::{Datatype, DatatypeByteOrder, Layout};
        let err = hdf5_error(path);
        let refuse = |why: String| {
            format_error(
                path,
                format!(
                    "'{name}' {why}, so its values cannot be rewritten in place; clean to .csv or .json instead"
                ),
            )
        };
        let dataset = file.dataset(name).map_err(&err)?;
        let (size, big_endian) = match dataset.datatype().map_err(&err)? {
            Datatype::FloatingPoint {
                size: size @ (4 | 8),
                byte_order,
                ..
            } if byte_order != DatatypeByteOrder::Vax
                && matches!(dataset.dtype().map_err(&err)?, DType::F32 | DType::F64) =>
            {
                (size as usize, byte_order == DatatypeByteOrder::BigEndian)
            }
            _ => return Err(refuse("does not hold IEEE 32- or 64-bit floats".into())),
        };
        let shape = dataset.shape().map_err(&err)?;
        let (rows, cols) = match shape[..] {
            [rows] => (rows, 1),
            [rows, cols] => (rows, cols),
            _ => return Err(refuse(format!("has shape {shape:?}"))),
        };
        // `write_back` has read these values already, so the product is bounded.
        let whole = usize::try_from(rows.saturating_mul(cols)).unwrap_or(usize::MAX);
        let runs = match dataset.layout().map_err(&err)? {
            Layout::Contiguous {
                address: Some(address),
                size: bytes,
            } if Some(bytes) == whole.checked_mul(size).map(|b| b as u64) => {
                vec![(address, 0..whole)]
            }
            Layout::Chunked { chunk_shape, .. } => {
                if !dataset.filter_pipeline().is_empty() {
                    return Err(refuse(
                        "is stored compressed (a filtered chunked dataset)".into(),
                    ));
                }
                let (chunk_rows, chunk_cols) = match chunk_shape[..] {
                    [r] => (r, 1),
                    [r, c] => (r, c),
                    _ => return Err(refuse(format!("has chunks of shape {chunk_shape:?}"))),
                };
                let mut runs = Vec::new();
                // A damaged file can claim any chunk shape, offset or address.
                let malformed = || refuse("has chunks that do not tile it".into());
                let row_bytes = chunk_cols.checked_mul(size as u64).ok_or_else(malformed)?;
                for chunk in dataset.chunks().map_err(&err)? {
                    if Some(chunk.storage_size) != chunk_rows.checked_mul(row_bytes) {
                        return Err(refuse("has chunks of an unexpected stored size".into()));
                    }
                    let r0 = chunk.offset.first().copied().ok_or_else(malformed)?;
                    let c0 = chunk.offset.get(1).copied().unwrap_or(0);
                    if r0 >= rows || c0 >= cols {
                        return Err(malformed());
                    }
                    // A chunk is stored whole, edge chunks padded: row `i` of the chunk
                    // holds the dataset's row r0 + i from column c0 on. Every index is
                    // below `whole`, which the values already read bound.
                    let width = chunk_cols.min(cols - c0) as usize;
                    for i in 0..chunk_rows.min(rows - r0) {
                        let first = ((r0 + i) * cols + c0) as usize;
                        let at = chunk
                            .address
                            .checked_add(i * row_bytes)
                            .ok_or_else(malformed)?;
                        runs.push((at, first..first + width));
                    }
                }
                // Together the chunks must cover every value exactly once.
                let mut covered = vec![false; whole];
                for (_, range) in &runs {
                    for c in &mut covered[range.clone()] {
                        if std::mem::replace(c, true) {
                            return Err(malformed());
                        }
                    }
                }
                if covered.contains(&false) {
                    return Err(refuse("has chunks that were never written".into()));
                }
                runs
            }
            Layout::Compact { .. } => {
                return Err(refuse(
                    "is stored inside its object header (compact)".into(),
                ));
            }
            other => return Err(refuse(format!("has the storage layout {other:?}"))),
        };
        Ok(Self {
            name: name.to_owned(),
            runs,
            size,
            big_endian,
        })
    }

    fn encode(&self, value: f64) -> Vec<u8> {
        // Labels are values some demonstrator gave, so narrowing to f32 is exact.
        match (self.size, self.big_endian) {
            (4, false) => (value as f32).to_le_bytes().to_vec(),
            (4, true) => (value as f32).to_be_bytes().to_vec(),
            (_, false) => value.to_le_bytes().to_vec(),
            (_, true) => value.to_be_bytes().to_vec(),
        }
    }

    /// Each run's file offset and the bytes `values` (the whole dataset's) give it.
    fn encoded<'v>(&'v self, values: &'v [f64]) -> impl Iterator<Item = (u64, Vec<u8>)> + 'v {
        self.runs.iter().map(|(at, range)| {
            let bytes = values[range.clone()]
                .iter()
                .flat_map(|&v| self.encode(v))
                .collect();
            (*at, bytes)
        })
    }

    fn overwrite(
        &self,
        path: &Path,
        file: &mut std::fs::File,
        values: &[f64],
    ) -> Result<(), DataError> {
        use std::io::{Seek, SeekFrom, Write};
        let write_error = |source| DataError::Write {
            path: path.to_path_buf(),
            source,
        };
        for (at, bytes) in self.encoded(values) {
            file.seek(SeekFrom::Start(at)).map_err(write_error)?;
            file.write_all(&bytes).map_err(write_error)?;
        }
        Ok(())
    }

    /// Checks that `file` (the copy of `input` at `path`) holds `values` where this layout
    /// says they are.
    fn expect(
        &self,
        input: &Path,
        path: &Path,
        file: &mut std::fs::File,
        values: &[f64],
    ) -> Result<(), DataError> {
        use std::io::{Read, Seek, SeekFrom};
        let read_error = |source| DataError::Write {
            path: path.to_path_buf(),
            source,
        };
        for (at, expected) in self.encoded(values) {
            let mut bytes = vec![0; expected.len()];
            file.seek(SeekFrom::Start(at)).map_err(read_error)?;
            file.read_exact(&mut bytes).map_err(read_error)?;
            if bytes != expected {
                return Err(format_error(
                    input,
                    format!(
                        "'{}': the raw values at byte {at} are not the ones read; its layout \
                         was not understood, so no actions were written",
                        self.name
                    ),
                ));
            }
        }
        Ok(())
    }
}
