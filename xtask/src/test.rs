//! `cargo xtask test`: every test, Rust and Python, in one command.
//!
//! 1. `cargo test --workspace` (which also builds the `concord` binary the Python tests
//!    compare with, for concord-cli's integration tests);
//! 2. `cargo xtask reproduce --quick --sensitivity`: every reproduction's checks, measured
//!    again on data drawn with shifted seeds, must depend on the data;
//! 3. a Python virtual environment with the pinned `python/requirements-*.txt` (the
//!    `-nodeps` one installed without dependencies), cached
//!    under `${XDG_CACHE_HOME:-$HOME/.cache}/concord/venv-<hash of those files>` so a
//!    repeated run reuses it (created from the package index on a fresh machine; the
//!    interpreter is `$CONCORD_PYTHON`, else `python3`);
//! 4. the package built by maturin from `python/` and installed into it;
//! 5. pytest over `python/tests/`, which fails when it collects no test (pytest's exit 5).
//!
//! Every step's failure stops the run with a non-zero exit.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The requirement files the environment is built from, in this order.
const REQUIREMENTS: &[&str] = &["requirements-test.txt", "requirements-formats.txt"];

/// Installed after [`REQUIREMENTS`] with `--no-deps`: lerobot, whose full dependency tree
/// (wandb, rerun, diffusers, opencv, ...) loading a local dataset does not need.
const NO_DEPS: &str = "requirements-formats-nodeps.txt";

/// Marks a finished environment: one whose install was interrupted is rebuilt.
const COMPLETE: &str = ".concord-complete";

/// Runs every test.
pub fn run() -> Result<(), String> {
    let root = workspace_root()?;
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    step("cargo test --workspace");
    run_checked(
        Command::new(&cargo)
            .args(["test", "--workspace"])
            .current_dir(&root),
    )?;
    // `cargo test` built the binary for concord-cli's integration tests; a separate
    // `cargo build -p concord-cli` would resolve features per package and rebuild every
    // crate below it (minutes on a fresh machine) for the same program.
    let concord = root.join("target").join("debug").join("concord");
    if !concord.is_file() {
        return Err(format!(
            "{}: cargo test did not build it",
            concord.display()
        ));
    }

    // Every reproduction's checks against data drawn with other seeds: a check whose
    // measured value no data moves is true by construction (`--quick`: about a minute).
    step("cargo xtask reproduce --quick --sensitivity");
    crate::reproduce::sensitivity::run(
        &[],
        &root.join("target").join("concord-sensitivity"),
        true,
    )?;

    let python_dir = root.join("python");
    let requirements = requirement_files(&python_dir)?;
    let venv = venv_dir(&requirements)?;
    let python = venv.join("bin").join("python");
    if venv.join(COMPLETE).is_file() {
        step(&format!("reusing {}", venv.display()));
    } else {
        create_venv(&venv, &requirements)?;
    }

    step("maturin build (python/)");
    let wheels = root.join("target").join("concord-wheel");
    if wheels.exists() {
        std::fs::remove_dir_all(&wheels).map_err(|e| format!("{}: {e}", wheels.display()))?;
    }
    run_checked(
        Command::new(venv.join("bin").join("maturin"))
            .args(["build", "--profile", "dev", "--interpreter"])
            .arg(&python)
            .arg("--out")
            .arg(&wheels)
            .current_dir(&python_dir),
    )?;
    let wheel = only_wheel(&wheels)?;
    run_checked(
        pip_install(&python)
            .args(["--force-reinstall", "--no-deps"])
            .arg(&wheel),
    )?;

    step("pytest python/tests");
    let status = Command::new(&python)
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .arg(python_dir.join("tests"))
        .env("CONCORD_BIN", &concord)
        // The format tests load local datasets only; never ask the hub.
        .env("HF_HUB_OFFLINE", "1")
        .current_dir(&root)
        .status()
        .map_err(|e| format!("{}: {e}", python.display()))?;
    match status.code() {
        Some(0) => Ok(()),
        Some(5) => Err("pytest collected no tests".into()),
        _ => Err(format!("pytest failed ({status})")),
    }
}

fn step(what: &str) {
    println!("\n=== xtask test: {what} ===");
}

fn run_checked(command: &mut Command) -> Result<(), String> {
    let shown = format!("{command:?}");
    let status = command
        .status()
        .map_err(|e| format!("{shown}: cannot start: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{shown} failed ({status})"))
    }
}

/// The workspace root: xtask's manifest directory's parent.
fn workspace_root() -> Result<PathBuf, String> {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .ok_or_else(|| "xtask has no parent directory".into())
}

/// The requirement files present, with their contents.
fn requirement_files(python_dir: &Path) -> Result<Vec<(PathBuf, String)>, String> {
    let mut found = Vec::new();
    for name in REQUIREMENTS.iter().chain([&NO_DEPS]) {
        let path = python_dir.join(name);
        if path.is_file() {
            let text =
                std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            found.push((path, text));
        }
    }
    if found.is_empty() {
        return Err(format!("no requirement files in {}", python_dir.display()));
    }
    Ok(found)
}

/// `${XDG_CACHE_HOME:-$HOME/.cache}/concord/venv-<hash>`.
fn venv_dir(requirements: &[(PathBuf, String)]) -> Result<PathBuf, String> {
    let cache = match std::env::var_os("XDG_CACHE_HOME").filter(|v| !v.is_empty()) {
        Some(dir) => PathBuf::from(dir),
        None => std::env::var_os("HOME")
            .map(|home| PathBuf::from(home).join(".cache"))
            .ok_or("neither XDG_CACHE_HOME nor HOME is set")?,
    };
    let text: String = requirements.iter().map(|(_, t)| t.as_str()).collect();
    Ok(cache
        .join("concord")
        .join(format!("venv-{:016x}", fnv1a(text.as_bytes()))))
}

/// FNV-1a, 64 bits: a hash that is the same on every machine and toolchain.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

fn create_venv(venv: &Path, requirements: &[(PathBuf, String)]) -> Result<(), String> {
    step(&format!("creating {}", venv.display()));
    if venv.exists() {
        std::fs::remove_dir_all(venv).map_err(|e| format!("{}: {e}", venv.display()))?;
    }
    let interpreter = std::env::var("CONCORD_PYTHON").unwrap_or_else(|_| "python3".into());
    run_checked(Command::new(&interpreter).args(["-m", "venv"]).arg(venv))?;
    let python = venv.join("bin").join("python");
    let mut install = pip_install(&python);
    let (no_deps, with_deps): (Vec<_>, Vec<_>) = requirements
        .iter()
        .partition(|(path, _)| path.file_name().is_some_and(|n| n == NO_DEPS));
    for (path, _) in with_deps {
        install.arg("-r").arg(path);
    }
    run_checked(&mut install)?;
    for (path, _) in no_deps {
        run_checked(pip_install(&python).args(["--no-deps", "-r"]).arg(path))?;
    }
    std::fs::write(venv.join(COMPLETE), "")
        .map_err(|e| format!("{}: {e}", venv.join(COMPLETE).display()))
}

/// `python -m pip install --quiet --disable-pip-version-check`, to which a call adds what
/// to install.
fn pip_install(python: &Path) -> Command {
    let mut command = Command::new(python);
    command.args([
        "-m",
        "pip",
        "install",
        "--quiet",
        "--disable-pip-version-check",
    ]);
    command
}

fn only_wheel(dir: &Path) -> Result<PathBuf, String> {
    let entries = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let wheels: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "whl"))
        .collect();
    match wheels.as_slice() {
        [one] => Ok(one.clone()),
        _ => Err(format!(
            "expected one wheel in {}, found {}",
            dir.display(),
            wheels.len()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_environment_hash_is_fnv1a() {
        // Reference values of FNV-1a 64.
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
    }
}
