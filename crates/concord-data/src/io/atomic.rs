//! Atomic writes and the overwrite guard.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::DataError;

/// Writes through `fill` into a temporary file next to `path`, then renames it over `path`.
/// A reader never sees a half-written file, and a failed write leaves the old file intact.
pub fn write_with(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<&File>) -> std::io::Result<()>,
) -> Result<(), DataError> {
    replace_with(path, |temporary| create_with(temporary, fill))
}

/// Creates the new file `path` (it must not exist) and writes it through `fill`, flushed and
/// fsynced. Not atomic on its own: for a path that is itself a temporary (of
/// [`replace_with`], or of a caller's staging such as the CLI's output sets).
pub fn create_with(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<&File>) -> std::io::Result<()>,
) -> Result<(), DataError> {
    let fail = |source| DataError::Write {
        path: path.to_path_buf(),
        source,
    };
    let file = File::create_new(path).map_err(fail)?;
    let mut out = BufWriter::new(&file);
    fill(&mut out).map_err(fail)?;
    out.flush().map_err(fail)?;
    drop(out);
    file.sync_all().map_err(fail)
}

/// Builds `path` — a file or a directory — through `create`, which makes it at a temporary
/// path beside `path` (in a fresh staging directory), then renames it over `path`; an
/// existing directory there is replaced only once the new one is complete. A failed build
/// leaves `path` as it was and removes the partial copy.
pub fn replace_with(
    path: &Path,
    create: impl FnOnce(&Path) -> Result<(), DataError>,
) -> Result<(), DataError> {
    let fail = |source| DataError::Write {
        path: path.to_path_buf(),
        source,
    };
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let staging = tempfile::Builder::new()
        .prefix(".concord-")
        .suffix(".tmp")
        .tempdir_in(parent)
        .map_err(fail)?;
    let built = staging.path().join("new");
    create(&built)?;
    if built.is_file()
        && let Some(permissions) = final_permissions(path)
    {
        std::fs::set_permissions(&built, permissions).map_err(fail)?;
    }
    if path.is_dir() && !built.is_dir() {
        return Err(fail(std::io::Error::other("a directory is in the way")));
    }
    if path.is_dir() {
        // Move the old directory aside first, so that the rename below cannot fail on a
        // non-empty target; it goes with `staging` once the new one is in place.
        let aside = staging.path().join("previous");
        std::fs::rename(path, &aside).map_err(fail)?;
        if let Err(e) = std::fs::rename(&built, path) {
            let _ = std::fs::rename(&aside, path);
            return Err(fail(e));
        }
    } else {
        std::fs::rename(&built, path).map_err(fail)?;
    }
    Ok(())
}

/// A replaced file keeps its permissions; on Unix a new one gets the usual `rw-r--r--`
/// rather than the owner-only mode temporary files are created with.
fn final_permissions(path: &Path) -> Option<std::fs::Permissions> {
    if let Ok(meta) = std::fs::metadata(path) {
        return Some(meta.permissions());
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        Some(std::fs::Permissions::from_mode(0o644))
    }
    #[cfg(not(unix))]
    {
        None
    }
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

#[cfg(all(test, unix))]
mod tests {
    use std::os::unix::fs::PermissionsExt;

    use super::*;

    #[test]
    fn new_files_are_world_readable_and_replaced_files_keep_their_mode() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.txt");
        write_with(&path, |out| out.write_all(b"one")).unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&path), 0o644);
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
        write_with(&path, |out| out.write_all(b"two")).unwrap();
        assert_eq!(mode(&path), 0o600);
        assert_eq!(std::fs::read(&path).unwrap(), b"two");
    }
}
