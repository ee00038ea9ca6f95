//! CSV: streamed in, one record at a time, straight into the dataset's storage.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, Write};
use std::path::Path;

use ::csv::{ByteRecord, ReaderBuilder, Trim};

use super::select::{self, Layout, Parts, as_index};
use super::{Loaded, ReadOptions, read_error};
use crate::{CellProblem, CellRef, DataError, Dataset, Matrix};

pub(super) fn read(path: &Path, options: &ReadOptions) -> Result<Loaded, DataError> {
    let file = File::open(path).map_err(read_error(path))?;
    let file_len = file.metadata().map_err(read_error(path))?.len();
    if file_len == 0 {
        return Err(DataError::Empty {
            path: path.to_path_buf(),
        });
    }
    let mut reader = ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(Trim::All)
        .from_reader(BufReader::with_capacity(1 << 16, file));
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| csv_error(path, e))?
        .iter()
        .map(str::to_owned)
        .collect();
    if header.len() == 1 && header[0].is_empty() {
        return Err(DataError::Empty {
            path: path.to_path_buf(),
        });
    }
    if let Some(j) = header.iter().position(String::is_empty) {
        return Err(super::format_error(
            path,
            format!(
                "line 1, column {}: the column has no name (every column needs one; a \
                 pandas index? write the file with index=False)",
                j + 1
            ),
        ));
    }
    let mut record = ByteRecord::new();
    if !reader
        .read_byte_record(&mut record)
        .map_err(|e| csv_error(path, e))?
    {
        return Err(DataError::HeaderOnly {
            path: path.to_path_buf(),
        });
    }
    check_width(path, &record, header.len(), 2)?;
    // The first data row decides which columns hold numbers; text columns (notes, task
    // strings) have no role by default and are carried through to a drop-in output.
    let numeric: Vec<bool> = (0..header.len())
        .map(|j| {
            record.get(j).is_some_and(|cell| {
                std::str::from_utf8(cell).is_ok_and(|t| t.parse::<f64>().is_ok())
            })
        })
        .collect();
    let layout = select::resolve(path, &header, &numeric, options)?;
    let action_names: Vec<String> = layout.actions.iter().map(|&j| header[j].clone()).collect();
    let levels = select::overrides(path, options, &action_names)?;
    let mut groups = GroupLabels::default();

    // Every selected cell is stored as 8 bytes (trajectory, step and group as 4).
    let bytes_per_row = 8 * (layout.states.len() + layout.actions.len()) as u64
        + 4 * u64::from(layout.trajectory.is_some())
        + 4 * u64::from(layout.step.is_some())
        + 4 * u64::from(layout.group.is_some());

    let mut rows = Rows::default();
    rows.reserve(&layout, file_len, record.as_slice().len() + record.len());
    loop {
        let line = record
            .position()
            .map_or(rows.count as u64 + 2, |p| p.line());
        check_width(path, &record, header.len(), line)?;
        options
            .limits
            .check(path, (rows.count as u64 + 1).saturating_mul(bytes_per_row))?;
        let cell = |j: usize| CellRef::File {
            path: path.to_path_buf(),
            line,
            column: j + 1,
            name: header[j].clone(),
        };
        let number = |j: usize| -> Result<f64, DataError> {
            let text = String::from_utf8_lossy(&record[j]);
            let value: f64 = text.parse().map_err(|_| DataError::Cell {
                at: cell(j),
                problem: CellProblem::NotNumeric(text.clone().into_owned()),
            })?;
            if !value.is_finite() {
                return Err(DataError::Cell {
                    at: cell(j),
                    problem: CellProblem::NotFinite(value),
                });
            }
            Ok(value)
        };
        let index = |j: usize| -> Result<u32, DataError> {
            let text = String::from_utf8_lossy(&record[j]);
            text.parse::<u32>()
                .ok()
                .or_else(|| text.parse::<f64>().ok().and_then(as_index))
                .ok_or_else(|| DataError::Cell {
                    at: cell(j),
                    problem: CellProblem::NotAnIndex(text.into_owned()),
                })
        };
        for &j in &layout.states {
            rows.states.push(number(j)?);
        }
        for (k, &j) in layout.actions.iter().enumerate() {
            let value = number(j)?;
            if let Some(dim @ crate::ActionDim::Discrete { levels }) = &levels[k]
                && !dim.admits(value)
            {
                return Err(DataError::Cell {
                    at: cell(j),
                    problem: CellProblem::NotALevel {
                        value,
                        levels: levels.clone(),
                    },
                });
            }
            rows.actions.push(value);
        }
        if let Some(j) = layout.trajectory {
            rows.trajectory.push(index(j)?);
        }
        if let Some(j) = layout.step {
            rows.step.push(index(j)?);
        }
        if let Some(j) = layout.group {
            let id = if numeric[j] {
                index(j)?
            } else {
                groups.id(&record[j]).ok_or_else(|| DataError::Cell {
                    at: cell(j),
                    problem: CellProblem::NotAnIndex("more than 2^32 distinct groups".into()),
                })?
            };
            rows.group.push(id);
        }
        rows.count += 1;
        if !reader
            .read_byte_record(&mut record)
            .map_err(|e| csv_error(path, e))?
        {
            break;
        }
    }
    let parts = rows.into_parts(&header, &layout)?;
    let data = select::assemble(path, parts, options)?;
    Ok(select::loaded(data, layout))
}

/// Refuses a record whose field count is not the header's.
fn check_width(
    path: &Path,
    record: &ByteRecord,
    expected: usize,
    fallback_line: u64,
) -> Result<(), DataError> {
    if record.len() == expected {
        return Ok(());
    }
    Err(DataError::Ragged {
        path: path.to_path_buf(),
        line: record.position().map_or(fallback_line, |p| p.line()),
        expected,
        found: record.len(),
    })
}

/// Ids of a text group column (task names), by first appearance.
#[derive(Default)]
struct GroupLabels(HashMap<Vec<u8>, u32>);

impl GroupLabels {
    fn id(&mut self, label: &[u8]) -> Option<u32> {
        if let Some(&id) = self.0.get(label) {
            return Some(id);
        }
        let id = u32::try_from(self.0.len()).ok()?;
        self.0.insert(label.to_vec(), id);
        Some(id)
    }
}

/// Column buffers filled while streaming.
#[derive(Default)]
struct Rows {
    count: usize,
    states: Vec<f64>,
    actions: Vec<f64>,
    trajectory: Vec<u32>,
    step: Vec<u32>,
    group: Vec<u32>,
}

impl Rows {
    /// Reserves for the row count the file size suggests, so that a large file is read
    /// without the buffers doubling past the data's size. Never more than the file can
    /// hold: every cell takes at least two bytes (a digit and a separator).
    fn reserve(&mut self, layout: &Layout, file_len: u64, first_record_bytes: usize) {
        let estimate = file_len / first_record_bytes.max(1) as u64;
        let rows = estimate.saturating_add(estimate / 16 + 16);
        let most_cells = usize::try_from(file_len / 2 + 16).unwrap_or(usize::MAX);
        let cells = |cols: usize| {
            usize::try_from(rows.saturating_mul(cols as u64))
                .unwrap_or(usize::MAX)
                .min(most_cells)
        };
        let rows = usize::try_from(rows).unwrap_or(usize::MAX).min(most_cells);
        self.states.reserve(cells(layout.states.len()));
        self.actions.reserve(cells(layout.actions.len()));
        if layout.trajectory.is_some() {
            self.trajectory.reserve(rows);
        }
        if layout.step.is_some() {
            self.step.reserve(rows);
        }
        if layout.group.is_some() {
            self.group.reserve(rows);
        }
    }

    fn into_parts(mut self, header: &[String], layout: &Layout) -> Result<Parts, DataError> {
        self.states.shrink_to_fit();
        self.actions.shrink_to_fit();
        let names = |cols: &[usize]| cols.iter().map(|&j| header[j].clone()).collect();
        Ok(Parts {
            states: Matrix::new(self.count, layout.states.len(), self.states)?,
            actions: Matrix::new(self.count, layout.actions.len(), self.actions)?,
            state_names: names(&layout.states),
            action_names: names(&layout.actions),
            trajectory: layout.trajectory.map(|_| self.trajectory),
            step: layout.step.map(|_| self.step),
            group: layout.group.map(|_| self.group),
            original_row: None,
            declared: None,
        })
    }
}

fn csv_error(path: &Path, e: ::csv::Error) -> DataError {
    let line = e.position().map(|p| p.line());
    let message = match line {
        Some(line) => format!("line {line}: {}", super::one_line(&e.to_string())),
        None => super::one_line(&e.to_string()),
    };
    match e.into_kind() {
        ::csv::ErrorKind::Io(source) => DataError::Read {
            path: path.to_path_buf(),
            source,
        },
        _ => super::format_error(path, message),
    }
}

/// Writes `trajectory,step,<states>,<actions>` with shortest round-trip floats, and a
/// `group` column after `step` when the rows belong to more than one group (task).
pub(super) fn write(out: &mut impl Write, data: &Dataset) -> std::io::Result<()> {
    let mut writer = ::csv::Writer::from_writer(out);
    let grouped = data.group().iter().any(|&g| g != data.group()[0]);
    let ids: &[&str] = if grouped {
        &["trajectory", "step", "group"]
    } else {
        &["trajectory", "step"]
    };
    let header = ids
        .iter()
        .map(|&s| s.to_owned())
        .chain(data.state_names().iter().cloned())
        .chain(data.action_names().iter().cloned());
    writer.write_record(header)?;
    let mut fields: Vec<String> = Vec::with_capacity(3 + data.state_dim() + data.action_dim());
    for i in 0..data.len() {
        fields.clear();
        fields.push(data.trajectory()[i].to_string());
        fields.push(data.step()[i].to_string());
        if grouped {
            fields.push(data.group()[i].to_string());
        }
        fields.extend(data.states().row(i).iter().map(f64::to_string));
        fields.extend(data.actions().row(i).iter().map(f64::to_string));
        writer.write_record(&fields)?;
    }
    writer.flush()
}
