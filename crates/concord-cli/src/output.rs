//! The files `concord demo` and `concord audit` write, each atomically
//! (`concord_data::io::write_with`): a reader never sees half a file, and a failed write
//! leaves the earlier file in place.

use std::path::Path;

use crate::CliError;

/// Writes `text` to `path`.
pub(crate) fn write_text(path: &Path, text: &str) -> Result<(), CliError> {
    concord_data::io::write_with(path, |out| std::io::Write::write_all(out, text.as_bytes()))?;
    Ok(())
}

/// Writes `value` to `path` as pretty JSON ending in a newline.
pub(crate) fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), CliError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| CliError::Output(e.to_string()))?;
    write_text(path, &(text + "\n"))
}

/// Renders `figure` to SVG and writes it to `path`.
pub(crate) fn write_svg(path: &Path, figure: &concord_plot::Figure) -> Result<(), CliError> {
    let svg = concord_plot::render_svg(figure).map_err(|e| CliError::Output(e.to_string()))?;
    write_text(path, &svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_ends_in_a_newline_and_a_failed_write_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("v.json");
        write_json(&path, &serde_json::json!({"a": 1})).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "{\n  \"a\": 1\n}\n"
        );
        let missing = dir.path().join("no/such/dir/v.txt");
        let err = write_text(&missing, "x").unwrap_err();
        assert_eq!(err.exit_code(), 1);
        assert!(err.to_string().contains("v.txt"), "{err}");
    }
}
