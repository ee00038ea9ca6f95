//! NumPy `.npy` (one table) and `.npz` (named arrays in a zip archive).

use std::fs::File;
use std::io::{BufReader, Read, Seek, Write};
use std::path::Path;

use npyz::{DType, NpyFile, NpyHeader, Order, TypeChar, WriterBuilder};
use zip::ZipArchive;
use zip::write::SimpleFileOptions;

use super::select::{self, Parts, as_index};
use super::{Limits, Loaded, ReadOptions, format_error, read_error};
use crate::{DataError, Dataset, Matrix};

/// A numeric array read from a `.npy` stream, as `f64`, row-major.
pub(super) struct Array {
    pub shape: Vec<usize>,
    pub values: Vec<f64>,
    /// Stored as 4-byte floats (written back the same way).
    pub single: bool,
}

impl Array {
    /// Rows and columns, treating a 1-D array as one column.
    fn as_table(&self, path: &Path, name: &str) -> Result<(usize, usize), DataError> {
        match self.shape[..] {
            [rows] => Ok((rows, 1)),
            [rows, cols] => Ok((rows, cols)),
            _ => Err(format_error(
                path,
                format!(
                    "'{name}' has shape {:?}; expected 1 or 2 dimensions",
                    self.shape
                ),
            )),
        }
    }

    fn into_matrix(self, path: &Path, name: &str) -> Result<Matrix, DataError> {
        let (rows, cols) = self.as_table(path, name)?;
        if rows == 0 {
            return Err(DataError::TooFewRows {
                path: path.to_path_buf(),
                rows,
            });
        }
        Matrix::new(rows, cols, self.values)
    }
}

/// How deeply a `.npy` header may nest brackets.
const MAX_HEADER_NESTING: usize = 4;

/// The longest `.npy` header read (NumPy itself refuses more than 10,000 bytes by default).
const MAX_HEADER: usize = 1 << 16;

/// Reads one `.npy` array from `reader`, which holds at most `available` bytes. The header
/// is checked before anything is allocated: its length, the shape (at most 2 dimensions,
/// a product that fits), and the data's size against `available` and the memory limit.
/// Bytes after the data are an error.
pub(super) fn read_array(
    path: &Path,
    name: &str,
    mut reader: impl Read,
    available: u64,
    limits: &Limits,
) -> Result<Array, DataError> {
    let bad = |message: String| format_error(path, format!("'{name}': {message}"));
    let io = |e: std::io::Error| bad(super::one_line(&e.to_string()));
    let prefix = read_prefix(&mut reader, available).map_err(&bad)?;
    let shape = declared_shape(&prefix).map_err(&bad)?;
    let remaining = available.saturating_sub(prefix.len() as u64);
    let too_big = || {
        bad(format!(
            "shape {shape:?} is larger than the {remaining} bytes the file holds"
        ))
    };
    // Checked before npyz sees the header: it multiplies the dimensions unchecked.
    let cells = shape
        .iter()
        .try_fold(1u64, |n, &d| n.checked_mul(d))
        .filter(|&n| n <= remaining)
        .ok_or_else(too_big)?;
    let header = NpyHeader::from_reader(&prefix[..]).map_err(io)?;
    let DType::Plain(ty) = header.dtype() else {
        return Err(bad("structured arrays are not supported".into()));
    };
    let item = ty.num_bytes().unwrap_or(0) as u64;
    if cells.saturating_mul(item) > remaining {
        return Err(too_big());
    }
    limits.check(path, cells.saturating_mul(8))?;
    let shape: Vec<usize> = shape.iter().map(|&d| d as usize).collect();
    let npy = NpyFile::with_header(header, &mut reader);
    let order = npy.order();
    let values: Vec<f64> = match (ty.type_char(), ty.size_field()) {
        (TypeChar::Float, 8) => npy.into_vec::<f64>().map_err(io)?,
        (TypeChar::Float, 4) => widen(npy.into_vec::<f32>().map_err(io)?, f64::from),
        (TypeChar::Int, 8) => widen(npy.into_vec::<i64>().map_err(io)?, |v| v as f64),
        (TypeChar::Int, 4) => widen(npy.into_vec::<i32>().map_err(io)?, f64::from),
        (TypeChar::Int, 2) => widen(npy.into_vec::<i16>().map_err(io)?, f64::from),
        (TypeChar::Int, 1) => widen(npy.into_vec::<i8>().map_err(io)?, f64::from),
        (TypeChar::Uint, 8) => widen(npy.into_vec::<u64>().map_err(io)?, |v| v as f64),
        (TypeChar::Uint, 4) => widen(npy.into_vec::<u32>().map_err(io)?, f64::from),
        (TypeChar::Uint, 2) => widen(npy.into_vec::<u16>().map_err(io)?, f64::from),
        (TypeChar::Uint, 1) => widen(npy.into_vec::<u8>().map_err(io)?, f64::from),
        _ => {
            return Err(bad(format!("dtype {ty} is not a real number type")));
        }
    };
    let mut extra = Vec::new();
    reader.take(1 << 20).read_to_end(&mut extra).map_err(io)?;
    if !extra.is_empty() {
        let more = if extra.len() == 1 << 20 {
            "at least "
        } else {
            ""
        };
        return Err(bad(format!(
            "{more}{} byte(s) after the data its shape {shape:?} describes",
            extra.len()
        )));
    }
    let values = match (order, &shape[..]) {
        (Order::Fortran, [rows, cols]) => fortran_to_c(&values, *rows, *cols),
        _ => values,
    };
    if let Some(what) = super::non_finite(&values, shape.get(1).copied().unwrap_or(1)) {
        return Err(format_error(path, format!("'{name}' {what}")));
    }
    let single = ty.type_char() == TypeChar::Float && ty.size_field() == 4;
    Ok(Array {
        shape,
        values,
        single,
    })
}

/// The magic string, version, header length and header of a `.npy` stream.
fn read_prefix(reader: &mut impl Read, available: u64) -> Result<Vec<u8>, String> {
    let mut prefix = vec![0u8; 10];
    reader
        .read_exact(&mut prefix)
        .map_err(|_| "too short for a .npy header".to_owned())?;
    if &prefix[..6] != b"\x93NUMPY" {
        return Err("not a .npy array (no \\x93NUMPY magic string)".into());
    }
    let (len, start) = match prefix[6] {
        1 => (usize::from(u16::from_le_bytes([prefix[8], prefix[9]])), 10),
        2 | 3 => {
            let mut more = [0u8; 2];
            reader
                .read_exact(&mut more)
                .map_err(|_| "too short for a .npy header".to_owned())?;
            prefix.extend_from_slice(&more);
            let len = u32::from_le_bytes([prefix[8], prefix[9], more[0], more[1]]);
            (usize::try_from(len).unwrap_or(usize::MAX), 12)
        }
        v => {
            return Err(format!(
                ".npy format version {v} is not supported (1, 2 or 3)"
            ));
        }
    };
    if len > MAX_HEADER {
        return Err(format!(
            "the header claims {len} bytes, more than the {MAX_HEADER} allowed"
        ));
    }
    if (start + len) as u64 > available {
        return Err(format!(
            "the header claims {len} bytes, more than the {available} bytes the file holds"
        ));
    }
    prefix.resize(start + len, 0);
    reader
        .read_exact(&mut prefix[start..])
        .map_err(|_| format!("the header claims {len} bytes, but the file ends first"))?;
    Ok(prefix)
}

/// The `shape` tuple of a `.npy` header dictionary, read before the header is handed to
/// `npyz` (which multiplies the dimensions unchecked). At most 2 dimensions.
fn declared_shape(prefix: &[u8]) -> Result<Vec<u64>, String> {
    let text = String::from_utf8_lossy(prefix);
    // npyz's parser of the header's Python literal takes exponential time in the nesting
    // of brackets (found by `cargo xtask fuzz`); a NumPy header nests at most 4 deep (a
    // structured dtype's list of tuples inside the dictionary).
    let mut depth = 0usize;
    for c in text.chars() {
        match c {
            '(' | '[' | '{' => depth += 1,
            ')' | ']' | '}' => depth = depth.saturating_sub(1),
            _ => {}
        }
        if depth > MAX_HEADER_NESTING {
            return Err(format!(
                "the header nests brackets more than {MAX_HEADER_NESTING} deep; not a NumPy header"
            ));
        }
    }
    let unreadable = || "the header has no readable 'shape' tuple".to_owned();
    let at = text.find("'shape'").ok_or_else(unreadable)?;
    let rest = &text[at + "'shape'".len()..];
    let open = rest.find('(').ok_or_else(unreadable)?;
    let close = rest[open..].find(')').ok_or_else(unreadable)? + open;
    if !rest[..open]
        .trim()
        .trim_start_matches(':')
        .trim()
        .is_empty()
    {
        return Err(unreadable());
    }
    let shape = rest[open + 1..close]
        .split(',')
        .map(str::trim)
        .filter(|d| !d.is_empty())
        .map(|d| d.parse::<u64>().map_err(|_| unreadable()))
        .collect::<Result<Vec<u64>, _>>()?;
    if shape.is_empty() || shape.len() > 2 {
        return Err(format!(
            "shape {shape:?}: expected 1 or 2 dimensions (a table of rows)"
        ));
    }
    Ok(shape)
}

fn widen<T>(values: Vec<T>, f: impl Fn(T) -> f64) -> Vec<f64> {
    values.into_iter().map(f).collect()
}

fn fortran_to_c(values: &[f64], rows: usize, cols: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(values.len());
    for i in 0..rows {
        out.extend((0..cols).map(|j| values[j * rows + i]));
    }
    out
}

pub(super) fn read_npy(path: &Path, options: &ReadOptions) -> Result<Loaded, DataError> {
    let file = File::open(path).map_err(read_error(path))?;
    let len = file.metadata().map_err(read_error(path))?.len();
    if len == 0 {
        return Err(DataError::Empty {
            path: path.to_path_buf(),
        });
    }
    let table = read_array(path, "array", BufReader::new(file), len, &options.limits)?
        .into_matrix(path, "array")?;
    let header: Vec<String> = (0..table.cols()).map(|j| format!("col_{j}")).collect();
    let numeric = vec![true; header.len()];
    let layout = select::resolve(path, &header, &numeric, options)?;
    let parts = select::split_table(path, &header, &table, &layout)?;
    let data = select::assemble(path, parts, options)?;
    Ok(select::loaded(data, layout))
}

pub(super) fn read_npz(path: &Path, options: &ReadOptions) -> Result<Dataset, DataError> {
    let file = File::open(path).map_err(read_error(path))?;
    if file.metadata().map_err(read_error(path))?.len() == 0 {
        return Err(DataError::Empty {
            path: path.to_path_buf(),
        });
    }
    let mut archive = ZipArchive::new(BufReader::new(file)).map_err(|e| {
        format_error(
            path,
            format!(
                "not a valid .npz archive: {}",
                super::one_line(&e.to_string())
            ),
        )
    })?;
    let limits = &options.limits;
    let names = &options.arrays;
    let states = member(path, &mut archive, &names.states, limits)?
        .ok_or_else(|| missing(path, &archive, &names.states))?
        .into_matrix(path, &names.states)?;
    let actions = member(path, &mut archive, &names.actions, limits)?
        .ok_or_else(|| missing(path, &archive, &names.actions))?
        .into_matrix(path, &names.actions)?;
    let rows = states.rows();
    let check_len = |array: &str, found: usize| {
        if found == rows {
            Ok(())
        } else {
            Err(DataError::LengthMismatch {
                path: path.to_path_buf(),
                array: array.into(),
                found,
                reference: names.states.clone(),
                expected: rows,
            })
        }
    };
    check_len(&names.actions, actions.rows())?;
    let mut indices = |name: &str| -> Result<Option<Vec<u32>>, DataError> {
        let Some(array) = member(path, &mut archive, name, limits)? else {
            return Ok(None);
        };
        if array.shape.len() != 1 {
            return Err(format_error(
                path,
                format!("'{name}' has shape {:?}; expected 1 dimension", array.shape),
            ));
        }
        check_len(name, array.values.len())?;
        array
            .values
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                as_index(v).ok_or_else(|| {
                    format_error(
                        path,
                        format!("'{name}'[{i}] = {v} is not a non-negative integer"),
                    )
                })
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    };
    let trajectory = indices(&names.trajectory)?;
    let step = indices(&names.step)?;
    let group = indices(&names.group)?;
    let parts = Parts {
        state_names: (0..states.cols()).map(|j| format!("state_{j}")).collect(),
        action_names: (0..actions.cols()).map(|j| format!("action_{j}")).collect(),
        states,
        actions,
        trajectory,
        step,
        group,
        original_row: None,
        declared: None,
    };
    let parts = select::reselect(path, parts, options)?;
    select::assemble(path, parts, options)
}

/// The array `name` (stored as `name.npy`), if the archive has it.
///
/// Decompression is bounded: never more than the size the archive declares for the
/// member (nor than the array's header needs, nor the memory limit), so a deflate bomb is
/// refused instead of filling memory.
pub(super) fn member<R: Read + Seek>(
    path: &Path,
    archive: &mut ZipArchive<R>,
    name: &str,
    limits: &Limits,
) -> Result<Option<Array>, DataError> {
    let entry = format!("{name}.npy");
    match archive.by_name(&entry) {
        Ok(file) => {
            let declared = file.size();
            read_array(path, name, file.take(declared), declared, limits).map(Some)
        }
        Err(zip::result::ZipError::FileNotFound) => Ok(None),
        Err(e) => Err(format_error(
            path,
            format!("'{entry}': {}", super::one_line(&e.to_string())),
        )),
    }
}

fn missing<R: Read + Seek>(path: &Path, archive: &ZipArchive<R>, name: &str) -> DataError {
    let available: Vec<&str> = archive.file_names().collect();
    format_error(
        path,
        format!(
            "no array '{name}' (the archive holds: {})",
            available.join(", ")
        ),
    )
}

/// Writes `values` as a float array of `shape`: 4-byte floats when `single` (the input's
/// own precision), else 8-byte.
pub(super) fn write_floats(
    out: impl Write,
    shape: &[u64],
    values: &[f64],
    single: bool,
) -> std::io::Result<()> {
    if single {
        write_f32(out, shape, values)
    } else {
        write_f64(out, shape, values)
    }
}

fn write_f32(out: impl Write, shape: &[u64], values: &[f64]) -> std::io::Result<()> {
    let mut writer = npyz::WriteOptions::new()
        .default_dtype()
        .shape(shape)
        .writer(out)
        .begin_nd()?;
    // Values read from a 4-byte array and labels chosen among them narrow back exactly.
    writer.extend(values.iter().map(|&v| v as f32))?;
    writer.finish()
}

pub(super) fn write_f64(out: impl Write, shape: &[u64], values: &[f64]) -> std::io::Result<()> {
    let mut writer = npyz::WriteOptions::new()
        .default_dtype()
        .shape(shape)
        .writer(out)
        .begin_nd()?;
    writer.extend(values.iter().copied())?;
    writer.finish()
}

fn write_i64(out: impl Write, values: impl ExactSizeIterator<Item = i64>) -> std::io::Result<()> {
    let mut writer = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[values.len() as u64])
        .writer(out)
        .begin_nd()?;
    writer.extend(values)?;
    writer.finish()
}

fn dims(m: &Matrix) -> [u64; 2] {
    [m.rows() as u64, m.cols() as u64]
}

/// `[trajectory, step, states.., actions..]` as one `f8` table.
pub(super) fn write_npy(out: &mut impl Write, data: &Dataset) -> std::io::Result<()> {
    let cols = 2 + data.state_dim() + data.action_dim();
    let mut values = Vec::with_capacity(data.len() * cols);
    for i in 0..data.len() {
        values.push(f64::from(data.trajectory()[i]));
        values.push(f64::from(data.step()[i]));
        values.extend_from_slice(data.states().row(i));
        values.extend_from_slice(data.actions().row(i));
    }
    write_f64(out, &[data.len() as u64, cols as u64], &values)
}

pub(super) fn write_npz<W: Write + Seek>(out: &mut W, data: &Dataset) -> std::io::Result<()> {
    let mut zip = zip::ZipWriter::new(out);
    let options = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    zip.start_file("states.npy", options)?;
    write_f64(&mut zip, &dims(data.states()), data.states().as_slice())?;
    zip.start_file("actions.npy", options)?;
    write_f64(&mut zip, &dims(data.actions()), data.actions().as_slice())?;
    zip.start_file("trajectory.npy", options)?;
    write_i64(&mut zip, data.trajectory().iter().map(|&t| i64::from(t)))?;
    zip.start_file("step.npy", options)?;
    write_i64(&mut zip, data.step().iter().map(|&s| i64::from(s)))?;
    zip.finish()?;
    Ok(())
}
