//! NumPy `.npy` (one table) and `.npz` (named arrays in a zip archive).

use std::fs::File;
use std::io::{BufReader, Read, Seek, Write};
use std::path::Path;

use npyz::{DType, NpyFile, Order, TypeChar, WriterBuilder};
use zip::ZipArchive;
use zip::write::SimpleFileOptions;

use super::select::{self, Parts, as_index};
use super::{Loaded, ReadOptions, format_error, read_error};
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
        Matrix::new(rows, cols, self.values)
    }
}

pub(super) fn read_array(path: &Path, name: &str, reader: impl Read) -> Result<Array, DataError> {
    let bad = |e: std::io::Error| format_error(path, format!("'{name}': {e}"));
    let npy = NpyFile::new(reader).map_err(bad)?;
    let shape: Vec<usize> = npy.shape().iter().map(|&d| d as usize).collect();
    let order = npy.order();
    let DType::Plain(ty) = npy.dtype() else {
        return Err(format_error(
            path,
            format!("'{name}': structured arrays are not supported"),
        ));
    };
    let values: Vec<f64> = match (ty.type_char(), ty.size_field()) {
        (TypeChar::Float, 8) => npy.into_vec::<f64>().map_err(bad)?,
        (TypeChar::Float, 4) => widen(npy.into_vec::<f32>().map_err(bad)?, f64::from),
        (TypeChar::Int, 8) => widen(npy.into_vec::<i64>().map_err(bad)?, |v| v as f64),
        (TypeChar::Int, 4) => widen(npy.into_vec::<i32>().map_err(bad)?, f64::from),
        (TypeChar::Int, 2) => widen(npy.into_vec::<i16>().map_err(bad)?, f64::from),
        (TypeChar::Int, 1) => widen(npy.into_vec::<i8>().map_err(bad)?, f64::from),
        (TypeChar::Uint, 8) => widen(npy.into_vec::<u64>().map_err(bad)?, |v| v as f64),
        (TypeChar::Uint, 4) => widen(npy.into_vec::<u32>().map_err(bad)?, f64::from),
        (TypeChar::Uint, 2) => widen(npy.into_vec::<u16>().map_err(bad)?, f64::from),
        (TypeChar::Uint, 1) => widen(npy.into_vec::<u8>().map_err(bad)?, f64::from),
        _ => {
            return Err(format_error(
                path,
                format!("'{name}': dtype {ty} is not a real number type"),
            ));
        }
    };
    let values = match (order, &shape[..]) {
        (Order::Fortran, [rows, cols]) => fortran_to_c(&values, *rows, *cols),
        _ => values,
    };
    if let Some(pos) = values.iter().position(|v| !v.is_finite()) {
        let cols = shape.get(1).copied().unwrap_or(1).max(1);
        return Err(format_error(
            path,
            format!(
                "'{name}' row {}, column {}: {} is not a finite number",
                pos / cols,
                pos % cols,
                values[pos]
            ),
        ));
    }
    let single = ty.type_char() == TypeChar::Float && ty.size_field() == 4;
    Ok(Array {
        shape,
        values,
        single,
    })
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
    if file.metadata().map_err(read_error(path))?.len() == 0 {
        return Err(DataError::Empty {
            path: path.to_path_buf(),
        });
    }
    let table = read_array(path, "array", BufReader::new(file))?.into_matrix(path, "array")?;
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
    let mut archive = ZipArchive::new(BufReader::new(file))
        .map_err(|e| format_error(path, format!("not a valid .npz archive: {e}")))?;
    let names = &options.arrays;
    let states = member(path, &mut archive, &names.states)?
        .ok_or_else(|| missing(path, &archive, &names.states))?
        .into_matrix(path, &names.states)?;
    let actions = member(path, &mut archive, &names.actions)?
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
        let Some(array) = member(path, &mut archive, name)? else {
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
pub(super) fn member<R: Read + Seek>(
    path: &Path,
    archive: &mut ZipArchive<R>,
    name: &str,
) -> Result<Option<Array>, DataError> {
    let entry = format!("{name}.npy");
    match archive.by_name(&entry) {
        Ok(file) => read_array(path, name, file).map(Some),
        Err(zip::result::ZipError::FileNotFound) => Ok(None),
        Err(e) => Err(format_error(path, format!("'{entry}': {e}"))),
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

pub(super) fn write_f32(out: impl Write, shape: &[u64], values: &[f64]) -> std::io::Result<()> {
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
