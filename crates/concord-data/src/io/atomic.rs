//! Atomic writes and the overwrite guard.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::DataError;

/// Writes through `fill` into a temporary file next to `path`, then renames it over `path`.
/// A reader never sees a half-written file, and a failed write leaves the old file intact.
pub(super) fn write_with(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<&File>) -> std::io::Result<()>,
) -> Result<(), DataError> {
    let fail = |source| DataError::Write {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let temp = tempfile::Builder::new()
        .prefix(".concord-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(fail)?;
    {
        let mut out = BufWriter::new(temp.as_file());
        fill(&mut out).map_err(fail)?;
        out.flush().map_err(fail)?;
    }
    temp.as_file().sync_all().map_err(fail)?;
    temp.persist(path).map_err(|e| fail(e.error))?;
    Ok(())
}

/// Refuses to write `output` when it is one of `inputs` (the same file, however the paths
/// are spelled), unless `force` is set.
pub fn ensure_not_input(output: &Path, inputs: &[&Path], force: bool) -> Result<(), DataError> {
    if force {
        return Ok(());
    }
    let Ok(out) = output.canonicalize() else {
        return Ok(()); // The output does not exist yet, so it cannot be an input.
    };
    for input in inputs {
        if input.canonicalize().is_ok_and(|i| i == out) {
            return Err(DataError::WouldOverwriteInput {
                path: output.to_path_buf(),
            });
        }
    }
    Ok(())
}
