//! Drop-in outputs: a cleaned dataset written in the layout of the file it was read from.
//!
//! Every column (CSV, `.npy`) or array (`.npz`) of the input is kept, in the input's order,
//! with the input's names and types; only action cells change, and only where the cleaned
//! value differs (an unchanged cell keeps its original text, `1.0` stays `1.0`). Columns
//! that are neither state nor action, numeric or not, are carried through untouched, so the
//! output goes straight back into the pipeline that produced the input.

use std::collections::HashMap;
use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use ::csv::{ByteRecord, ReaderBuilder};
use zip::ZipArchive;

use super::npy::{self, Array};
use super::{Format, ReadOptions, create_with, format_error, read_error, replace_with};
use crate::{DataError, Dataset, Matrix};

/// Writes `data`, read from `input` with `options`, to `output` in the input's own layout,
/// atomically (see [`create_like_input`] for what is kept; an existing `output` is replaced).
pub fn write_like_input(
    input: &Path,
    options: &ReadOptions,
    output: &Path,
    data: &Dataset,
) -> Result<(), DataError> {
    replace_with(output, |target| {
        create_like_input(input, options, target, data)
    })
}

/// Creates `target` (which must not exist) holding `data`, read from `input` with
/// `options`, in the input's own layout: a file, or for a LeRobot dataset a directory. Not
/// atomic: for callers that stage their outputs themselves (the CLI's output sets); a
/// failure may leave a partial `target` for the caller to remove.
///
/// CSV keeps every row that `data` still holds (rows it dropped are left out); a LeRobot
/// v3.0 dataset without videos the whole episodes it still holds (the others deleted and the
/// dataset renumbered as LeRobot's `delete_episodes` does); `.npy`, `.npz`, HDF5 and
/// LeRobot v2.1 need every input row. JSON is Concord's own schema and keeps everything
/// already.
pub fn create_like_input(
    input: &Path,
    options: &ReadOptions,
    target: &Path,
    data: &Dataset,
) -> Result<(), DataError> {
    match Format::of(input)? {
        Format::Csv => csv_like(input, target, data),
        Format::Npy => npy_like(input, options, target, data),
        Format::Npz => npz_like(input, options, target, data),
        Format::Json => create_with(target, |out| super::json::write(out, data)),
        Format::LeRobot => super::lerobot::write_back(input, options, target, data),
        Format::Hdf5 => super::hdf5::write_back(input, options, target, data),
    }
}

/// Dataset row of each source row.
fn rows_by_source(data: &Dataset) -> HashMap<usize, usize> {
    data.original_row()
        .iter()
        .enumerate()
        .map(|(i, &r)| (r, i))
        .collect()
}

/// The actions in source-row order, for formats that keep every row.
pub(super) fn actions_in_source_order(
    input: &Path,
    data: &Dataset,
    source_rows: usize,
) -> Result<Matrix, DataError> {
    let by_source = rows_by_source(data);
    if by_source.len() != source_rows || data.len() != source_rows {
        return Err(format_error(
            input,
            format!(
                "a drop-in output needs all {source_rows} rows of the input, the dataset has {}",
                data.len()
            ),
        ));
    }
    let k = data.action_dim();
    let mut values = Vec::with_capacity(source_rows * k);
    for r in 0..source_rows {
        let i = by_source.get(&r).copied().ok_or_else(|| {
            format_error(input, format!("row {r} of the input is not in the dataset"))
        })?;
        values.extend_from_slice(data.actions().row(i));
    }
    Matrix::new(source_rows, k, values)
}

/// Positions of the dataset's action columns in a header.
fn action_columns(
    input: &Path,
    header: &[String],
    data: &Dataset,
) -> Result<Vec<usize>, DataError> {
    data.action_names()
        .iter()
        .map(|name| {
            header
                .iter()
                .position(|h| h == name)
                .ok_or_else(|| super::unknown_column(input, name, header))
        })
        .collect()
}

fn csv_like(input: &Path, output: &Path, data: &Dataset) -> Result<(), DataError> {
    let file = File::open(input).map_err(read_error(input))?;
    let mut reader = ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .from_reader(BufReader::with_capacity(1 << 16, file));
    let header_record = reader
        .byte_headers()
        .map_err(|e| format_error(input, e.to_string()))?
        .clone();
    let header: Vec<String> = header_record
        .iter()
        .map(|h| String::from_utf8_lossy(h).trim().to_owned())
        .collect();
    let columns = action_columns(input, &header, data)?;
    let by_source = rows_by_source(data);
    let mut failure = None;
    create_with(output, |out| {
        let mut writer = ::csv::Writer::from_writer(out);
        writer.write_byte_record(&header_record)?;
        let mut record = ByteRecord::new();
        let mut changed = ByteRecord::new();
        let mut row = 0usize;
        loop {
            match reader.read_byte_record(&mut record) {
                Ok(true) => {}
                Ok(false) => break,
                Err(e) => {
                    failure = Some(format_error(input, e.to_string()));
                    return Err(std::io::Error::other("the input could not be re-read"));
                }
            }
            if let Some(&i) = by_source.get(&row) {
                changed.clear();
                for (j, cell) in record.iter().enumerate() {
                    match columns.iter().position(|&c| c == j) {
                        Some(k) => {
                            let new = data.actions().get(i, k);
                            let old = std::str::from_utf8(cell)
                                .ok()
                                .and_then(|t| t.trim().parse::<f64>().ok());
                            if old.is_some_and(|v| v.to_bits() == new.to_bits()) {
                                changed.push_field(cell);
                            } else {
                                changed.push_field(new.to_string().as_bytes());
                            }
                        }
                        None => changed.push_field(cell),
                    }
                }
                writer.write_byte_record(&changed)?;
            }
            row += 1;
        }
        writer.flush()
    })
    .map_err(|e| failure.unwrap_or(e))
}

fn npy_like(
    input: &Path,
    options: &ReadOptions,
    output: &Path,
    data: &Dataset,
) -> Result<(), DataError> {
    let file = File::open(input).map_err(read_error(input))?;
    let len = file.metadata().map_err(read_error(input))?.len();
    let Array {
        shape,
        mut values,
        single,
    } = npy::read_array(input, "array", BufReader::new(file), len, &options.limits)?;
    let (rows, cols) = match shape[..] {
        [rows, cols] => (rows, cols),
        [rows] => (rows, 1),
        _ => return Err(format_error(input, "expected a 1-D or 2-D array")),
    };
    let header: Vec<String> = (0..cols).map(|j| format!("col_{j}")).collect();
    let columns = action_columns(input, &header, data)?;
    let actions = actions_in_source_order(input, data, rows)?;
    for r in 0..rows {
        for (k, &j) in columns.iter().enumerate() {
            values[r * cols + j] = actions.get(r, k);
        }
    }
    let dims: Vec<u64> = shape.iter().map(|&d| d as u64).collect();
    create_with(output, |out| npy::write_floats(out, &dims, &values, single))
}

fn npz_like(
    input: &Path,
    options: &ReadOptions,
    output: &Path,
    data: &Dataset,
) -> Result<(), DataError> {
    let file = File::open(input).map_err(read_error(input))?;
    let mut archive = ZipArchive::new(BufReader::new(file))
        .map_err(|e| format_error(input, format!("not a valid .npz archive: {e}")))?;
    let name = &options.arrays.actions;
    let original = npy::member(input, &mut archive, name, &options.limits)?
        .ok_or_else(|| format_error(input, format!("no array '{name}'")))?;
    let rows = original.shape.first().copied().unwrap_or(0);
    if data.action_names().len() != original.values.len() / rows.max(1) {
        return Err(format_error(
            input,
            format!(
                "the dataset's actions are not the array '{name}' (re-selected with \
                 --actions?); write a .json or .csv output instead"
            ),
        ));
    }
    let actions = actions_in_source_order(input, data, rows)?;
    let entry = format!("{name}.npy");
    let dims: Vec<u64> = original.shape.iter().map(|&d| d as u64).collect();
    let zip_error = |e: zip::result::ZipError| std::io::Error::other(e.to_string());
    create_with(output, |out| {
        let mut zip = zip::ZipWriter::new(out);
        for index in 0..archive.len() {
            let member = archive.by_index_raw(index).map_err(zip_error)?;
            if member.name() == entry {
                let options = zip::write::SimpleFileOptions::default()
                    .compression_method(member.compression());
                drop(member);
                zip.start_file(entry.as_str(), options).map_err(zip_error)?;
                npy::write_floats(&mut zip, &dims, actions.as_slice(), original.single)?;
            } else {
                zip.raw_copy_file(member).map_err(zip_error)?;
            }
        }
        zip.finish().map_err(zip_error)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io;

    #[test]
    fn csv_keeps_every_column_and_unchanged_text() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("in.csv");
        std::fs::write(
            &input,
            "index,episode_index,note,x,action.0\n0,0,hello,0.10,1.0\n1,0,\"a, b\",0.20,-1.0\n2,1,c,0.3,1.0\n",
        )
        .unwrap();
        let options = ReadOptions::default();
        let data = io::read(&input, &options).unwrap();
        let mut actions = data.actions().clone();
        actions.row_mut(1)[0] = 1.0;
        let cleaned = data.with_actions(actions).unwrap();
        let output = dir.path().join("out.csv");
        write_like_input(&input, &options, &output, &cleaned).unwrap();
        assert_eq!(
            std::fs::read_to_string(&output).unwrap(),
            "index,episode_index,note,x,action.0\n0,0,hello,0.10,1.0\n1,0,\"a, b\",0.20,1\n2,1,c,0.3,1.0\n"
        );
    }
}
