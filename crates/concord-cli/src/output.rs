//! Everything the `concord` binary writes goes through here.
//!
//! Single files (`concord demo`) are written atomically
//! (`concord_data::io::write_with`): a reader never sees half a file, and a failed write
//! leaves the earlier file in place.
//!
//! Files that belong together — `concord clean -o OUT` writes the data `OUT`, its change
//! log `<stem>.changes.csv` and its report `<stem>.report.json`; `concord audit --report DIR`
//! its plots, `points.csv` and `index.html`, sealed by `audit.json` — are an [`OutputSet`],
//! written as one:
//!
//! 1. [`OutputSet::prepare`] runs **before any computation**. Every member's directory must
//!    exist, no member may exist unless `--force` (nor be an input), and the set's lock
//!    (`.<seal name>.concord.lock` beside the seal, an OS file lock, so a killed run never
//!    leaves it held) is taken; a second writer of the same set fails at once, naming the
//!    process that holds it. Temporaries a killed run left behind are removed.
//! 2. [`Pending::stage_file`] and [`Pending::stage_path`] write each member to a temporary
//!    beside its target (`.<name>.concord-tmp`, a file or a directory), fsync it, and record
//!    its SHA-256.
//! 3. [`Pending::commit`] writes the **seal** (the report) as a temporary too, with a
//!    [`Manifest`] of every other member's size and hash, removes an old seal, renames the
//!    members into place in the order they were staged and the seal last, and fsyncs the
//!    directories.
//!
//! So at every instant the set is either the old one, or new members without a seal, or
//! the complete new set; a seal whose hashes match its members proves the set is whole
//! (`concord verify OUT`, [`verify`]). Dropping a [`Pending`] without committing (an error
//! in between) removes its temporaries and leaves the old set untouched.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let set = OutputSet::new(false)
//!     .file("out.csv")
//!     .file("out.changes.csv")
//!     .seal("out.report.json");
//! let mut pending = set.prepare(&[Path::new("in.csv")])?; // fails fast, takes the lock
//! // ... the long computation ...
//! pending.stage_file(Path::new("out.csv"), |w| w.write_all(b"x\n1\n"))?;
//! pending.stage_file(Path::new("out.changes.csv"), |w| w.write_all(b"row\n"))?;
//! pending.commit(|manifest| serde_json::json!({ "output_set": manifest }).to_string())?;
//! # Ok(()) }
//! ```
//!
//! A directory member (e.g. a LeRobot dataset) is staged with [`Pending::stage_path`]: its
//! contents are written into a sibling temporary directory, which replaces the target by
//! rename; its hash covers every file inside (see [`Manifest`]).

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::CliError;

/// Writes `text` to `path`.
pub(crate) fn write_text(path: &Path, text: &str) -> Result<(), CliError> {
    concord_data::io::write_with(path, |out| out.write_all(text.as_bytes()))?;
    Ok(())
}

/// Writes `value` to `path` as pretty JSON ending in a newline.
pub(crate) fn write_json(path: &Path, value: &impl Serialize) -> Result<(), CliError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| CliError::Output(e.to_string()))?;
    write_text(path, &(text + "\n"))
}

/// Renders `figure` to SVG and writes it to `path`.
pub(crate) fn write_svg(path: &Path, figure: &concord_plot::Figure) -> Result<(), CliError> {
    let svg = concord_plot::render_svg(figure).map_err(|e| CliError::Output(e.to_string()))?;
    write_text(path, &svg)
}

/// The seal's text: `report` (a JSON object) with the set's manifest as `output_set`,
/// pretty-printed and ending in a newline.
pub(crate) fn sealed(mut report: serde_json::Value, manifest: &Manifest) -> String {
    if let Some(object) = report.as_object_mut() {
        // A Manifest is plain strings and integers: it always serialises.
        let manifest = serde_json::to_value(manifest).expect("manifest serialises");
        object.insert("output_set".into(), manifest);
    }
    serde_json::to_string_pretty(&report).expect("a JSON value serialises") + "\n"
}

/// Checks, before any work, that writing the files `names` into the directory `dir` (named
/// by the flag `flag`) replaces none of them unless `force`, and that none is an input.
pub(crate) fn check_directory_outputs(
    dir: &Path,
    names: impl IntoIterator<Item = String>,
    flag: &str,
    inputs: &[&Path],
    force: bool,
) -> Result<(), CliError> {
    if dir.exists() && !dir.is_dir() {
        return Err(CliError::Usage(format!(
            "{flag} {}: exists and is not a directory",
            dir.display()
        )));
    }
    for name in names {
        let path = dir.join(&name);
        if let Some(input) = inputs
            .iter()
            .find(|i| concord_data::io::ensure_not_input(&path, &[i], false).is_err())
        {
            return Err(CliError::Usage(format!(
                "{flag} {}: {name} there would replace the input {}",
                dir.display(),
                input.display()
            )));
        }
        if !force && path.symlink_metadata().is_ok() {
            return Err(CliError::Usage(format!(
                "{flag} {}: {name} already exists there; pass --force to replace it",
                dir.display()
            )));
        }
    }
    Ok(())
}

/// `dir/stem.<suffix>` for `dir/stem.ext` (or the directory `dir/stem`): the names of an
/// output set's change log and report.
pub(crate) fn sibling(output: &Path, suffix: &str) -> PathBuf {
    let stem = output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    output.with_file_name(format!("{stem}.{suffix}"))
}

/// The files (or directories) one command writes together, the seal last. See the module
/// documentation for the protocol.
#[derive(Debug)]
pub(crate) struct OutputSet {
    members: Vec<PathBuf>,
    seal: Option<PathBuf>,
    force: bool,
}

/// The size and SHA-256 of every member of a set but the seal, in commit order; the seal
/// carries it as `output_set` so that a stale or partly replaced set is detectable.
///
/// A file's `sha256` is that of its bytes. A directory's is the SHA-256 of the lines
/// `<sha256 of file>  <relative path>\n` of every file inside, sorted by path (what
/// `find . -type f | sort | xargs sha256sum` prints, without the `./`); its `bytes` is the
/// sum of its files' sizes.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) struct Manifest {
    /// The manifest's schema version (1).
    pub version: u32,
    /// Every member but the seal.
    pub files: Vec<Entry>,
}

/// One member of a [`Manifest`].
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) struct Entry {
    /// The member's file name, relative to the seal's directory.
    pub path: String,
    /// `file` or `directory`.
    pub kind: String,
    /// Size in bytes.
    pub bytes: u64,
    /// Lower-case hex SHA-256.
    pub sha256: String,
}

const MANIFEST_VERSION: u32 = 1;

/// The seal of a `concord audit` report directory.
pub(crate) const AUDIT_SEAL: &str = "audit.json";

impl OutputSet {
    /// An empty set; `force` allows replacing existing members (and the input).
    pub fn new(force: bool) -> Self {
        Self {
            members: Vec::new(),
            seal: None,
            force,
        }
    }

    /// Adds a member, committed in the order members are added.
    pub fn file(mut self, path: impl Into<PathBuf>) -> Self {
        self.members.push(path.into());
        self
    }

    /// The member written last, carrying the others' [`Manifest`] (the report).
    pub fn seal(mut self, path: impl Into<PathBuf>) -> Self {
        self.seal = Some(path.into());
        self
    }

    fn all(&self) -> impl Iterator<Item = &PathBuf> {
        self.members.iter().chain(&self.seal)
    }

    /// Checks every path and takes the set's lock; call it before any computation.
    ///
    /// Fails (exit code 2) when a member's directory does not exist, a member exists and
    /// `force` is off, a member is one of `inputs`, or another process holds the lock.
    pub fn prepare(self, inputs: &[&Path]) -> Result<Pending, CliError> {
        let seal = self
            .seal
            .clone()
            .ok_or_else(|| CliError::Output("an output set needs a seal".into()))?;
        for path in self.all() {
            check_target(path, inputs, self.force)?;
        }
        let lock = Lock::take(&seal)?;
        for path in self.all() {
            remove_stale(path)?;
        }
        Ok(Pending {
            set: self,
            seal,
            staged: Vec::new(),
            absent: Vec::new(),
            _lock: lock,
        })
    }
}

/// Refuses a directory where a file member goes (`--force` replaces files, never a
/// directory the user keeps there).
fn not_a_directory(path: &Path) -> Result<(), CliError> {
    if path.is_dir() {
        return Err(usage(
            path,
            "is a directory; this output set writes a file there (move it away)",
        ));
    }
    Ok(())
}

/// The directory a path is in (`.` for a bare name).
fn parent(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

fn usage(path: &Path, message: &str) -> CliError {
    CliError::Usage(format!("{}: {message}", path.display()))
}

fn write_error(path: &Path) -> impl Fn(std::io::Error) -> CliError + '_ {
    move |e| CliError::Output(format!("{}: cannot write: {e}", path.display()))
}

fn check_target(path: &Path, inputs: &[&Path], force: bool) -> Result<(), CliError> {
    if path.file_name().is_none() {
        return Err(usage(path, "an output needs a file name"));
    }
    let dir = parent(path);
    if !dir.is_dir() {
        return Err(usage(
            path,
            &format!(
                "the output directory '{}' does not exist (create it first)",
                dir.display()
            ),
        ));
    }
    concord_data::io::ensure_not_input(path, inputs, force)?;
    if !force && path.symlink_metadata().is_ok() {
        return Err(usage(
            path,
            "already exists and belongs to this output set; pass --force to replace it",
        ));
    }
    Ok(())
}

/// The temporary a member is staged in.
fn temporary(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
    parent(path).join(format!(".{}.concord-tmp", name.unwrap_or_default()))
}

/// Where a replaced directory member waits for removal.
fn retired(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
    parent(path).join(format!(".{}.concord-old", name.unwrap_or_default()))
}

/// Removes a temporary (file or directory) if it exists.
fn remove_any(path: &Path) -> std::io::Result<()> {
    match path.symlink_metadata() {
        Ok(meta) if meta.is_dir() => std::fs::remove_dir_all(path),
        Ok(_) => std::fs::remove_file(path),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
    }
}

/// Removes what a killed writer of `path` left: its staged temporary, a retired directory,
/// and single-file temporaries of `write_with` (`.<name>.concord-*.tmp`). Only called under
/// the set's lock, so no live writer owns them.
fn remove_stale(path: &Path) -> Result<(), CliError> {
    let fail = write_error(path);
    remove_any(&temporary(path)).map_err(&fail)?;
    remove_any(&retired(path)).map_err(&fail)?;
    let Some(name) = path.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return Ok(());
    };
    let prefix = format!(".{name}.concord-");
    for entry in std::fs::read_dir(parent(path)).map_err(&fail)? {
        let entry = entry.map_err(&fail)?;
        let file = entry.file_name().to_string_lossy().into_owned();
        if file.starts_with(&prefix) && file.ends_with(".tmp") {
            remove_any(&entry.path()).map_err(&fail)?;
        }
    }
    Ok(())
}

/// The set's lock: an exclusive OS lock on `.<seal name>.concord.lock`, released when the
/// process ends however it ends. The file stays (removing a lock file races with the next
/// writer opening it).
#[derive(Debug)]
struct Lock {
    _file: File,
}

impl Lock {
    fn path(seal: &Path) -> PathBuf {
        let name = seal.file_name().map(|n| n.to_string_lossy().into_owned());
        parent(seal).join(format!(".{}.concord.lock", name.unwrap_or_default()))
    }

    fn take(seal: &Path) -> Result<Self, CliError> {
        let path = Self::path(seal);
        let fail = write_error(&path);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(&fail)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim();
                let who = if holder.is_empty() {
                    "another process".to_owned()
                } else {
                    format!("process {holder}")
                };
                return Err(usage(
                    seal,
                    &format!(
                        "{who} is writing this output set (lock {}); wait for it to finish or choose another output",
                        path.display()
                    ),
                ));
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(fail(e)),
        }
        file.set_len(0).map_err(&fail)?;
        write!(file, "{}", std::process::id()).map_err(&fail)?;
        Ok(Self { _file: file })
    }
}

/// A prepared output set holding its lock: members are staged, then committed together.
#[derive(Debug)]
pub(crate) struct Pending {
    set: OutputSet,
    seal: PathBuf,
    /// Staged members, in commit order.
    staged: Vec<Staged>,
    /// Members this version of the set does not have (see [`Pending::leave_out`]).
    absent: Vec<PathBuf>,
    _lock: Lock,
}

#[derive(Debug)]
struct Staged {
    target: PathBuf,
    temporary: PathBuf,
    entry: Entry,
}

impl Pending {
    fn check_member(&self, path: &Path) -> Result<(), CliError> {
        if !self.set.members.iter().any(|m| m == path) {
            return Err(CliError::Output(format!(
                "{}: not a member of this output set",
                path.display()
            )));
        }
        if self.staged.iter().any(|s| s.target == path) || self.absent.iter().any(|a| a == path) {
            return Err(CliError::Output(format!(
                "{}: staged twice",
                path.display()
            )));
        }
        Ok(())
    }

    /// Marks the member `path` as absent from this version of the set (a plot with nothing
    /// to draw): a file an earlier version left there is removed on commit, after the old
    /// seal and before the new members land, so no seal ever lists it wrongly.
    pub fn leave_out(&mut self, path: &Path) -> Result<(), CliError> {
        self.check_member(path)?;
        not_a_directory(path)?;
        self.absent.push(path.to_path_buf());
        Ok(())
    }

    /// Whether committing writes `path`: a staged member or the seal.
    pub fn writes(&self, path: &Path) -> bool {
        path == self.seal || self.staged.iter().any(|s| s.target == path)
    }

    /// Writes the file member `path` through `fill` into its temporary, fsyncs and hashes it.
    pub fn stage_file(
        &mut self,
        path: &Path,
        fill: impl FnOnce(&mut BufWriter<&File>) -> std::io::Result<()>,
    ) -> Result<(), CliError> {
        self.check_member(path)?;
        // Found at commit, the old seal would already be gone: refuse it now.
        not_a_directory(path)?;
        let temporary = temporary(path);
        let entry = write_temporary(&temporary, fill).map_err(|e| {
            let _ = remove_any(&temporary);
            write_error(path)(e)
        })?;
        self.push(path, temporary, entry);
        Ok(())
    }

    /// Stages the member `path` that `create` makes at the temporary path it is given — a
    /// file, or a directory (a LeRobot dataset) — then fsyncs and hashes what it made.
    pub fn stage_path(
        &mut self,
        path: &Path,
        create: impl FnOnce(&Path) -> Result<(), CliError>,
    ) -> Result<(), CliError> {
        self.check_member(path)?;
        let temporary = temporary(path);
        let staged = create(&temporary).and_then(|()| {
            let (kind, hashed) = if temporary.is_dir() {
                ("directory", hash_dir(&temporary, true))
            } else {
                let synced = File::open(&temporary).and_then(|f| f.sync_all());
                ("file", synced.and_then(|()| hash_file(&temporary)))
            };
            let (bytes, sha256) = hashed.map_err(write_error(path))?;
            Ok(Entry {
                path: String::new(),
                kind: kind.into(),
                bytes,
                sha256,
            })
        });
        match staged {
            Ok(entry) => {
                self.push(path, temporary, entry);
                Ok(())
            }
            Err(e) => {
                let _ = remove_any(&temporary);
                Err(e)
            }
        }
    }

    fn push(&mut self, target: &Path, temporary: PathBuf, mut entry: Entry) {
        entry.path = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        self.staged.push(Staged {
            target: target.to_path_buf(),
            temporary,
            entry,
        });
    }

    /// The manifest of the staged members.
    fn manifest(&self) -> Manifest {
        Manifest {
            version: MANIFEST_VERSION,
            files: self.staged.iter().map(|s| s.entry.clone()).collect(),
        }
    }

    /// Writes the seal from `seal(manifest)` and renames every member into place, the seal
    /// last. Every member must have been staged or left out.
    pub fn commit(self, seal: impl FnOnce(&Manifest) -> String) -> Result<Manifest, CliError> {
        self.commit_until(seal, usize::MAX)
    }

    /// [`Pending::commit`], stopping dead after `renames` renames as a kill would (tests).
    fn commit_until(
        mut self,
        seal: impl FnOnce(&Manifest) -> String,
        renames: usize,
    ) -> Result<Manifest, CliError> {
        if let Some(missing) = self
            .set
            .members
            .iter()
            .find(|m| !self.staged.iter().any(|s| &s.target == *m) && !self.absent.contains(m))
        {
            return Err(CliError::Output(format!(
                "{}: never staged",
                missing.display()
            )));
        }
        let manifest = self.manifest();
        let text = seal(&manifest);
        let seal_temp = temporary(&self.seal);
        write_temporary(&seal_temp, |w| w.write_all(text.as_bytes()))
            .map_err(write_error(&self.seal))?;
        let seal_path = self.seal.clone();
        self.push(&seal_path, seal_temp, Entry::placeholder());
        // An old seal goes first: from here until the new seal lands, the set visibly has
        // no report rather than one that describes other data.
        remove_any(&self.seal).map_err(write_error(&self.seal))?;
        for absent in &self.absent {
            remove_any(absent).map_err(write_error(absent))?;
        }
        let mut done = 0;
        while !self.staged.is_empty() {
            if done == renames {
                // As if killed: the temporaries stay, only the lock goes with the process.
                self.staged.clear();
                return Ok(manifest);
            }
            let staged = self.staged.remove(0);
            install(&staged).map_err(write_error(&staged.target))?;
            done += 1;
        }
        let mut dirs: Vec<&Path> = self.set.all().map(|p| parent(p)).collect();
        dirs.dedup();
        for dir in dirs {
            sync_dir(dir).map_err(write_error(dir))?;
        }
        Ok(manifest)
    }
}

impl Entry {
    /// The seal's own entry, which no manifest lists.
    fn placeholder() -> Self {
        Entry {
            path: String::new(),
            kind: "file".into(),
            bytes: 0,
            sha256: String::new(),
        }
    }
}

impl Drop for Pending {
    /// An uncommitted set removes its temporaries; the old set stays as it was.
    fn drop(&mut self) {
        for staged in &self.staged {
            let _ = remove_any(&staged.temporary);
        }
    }
}

/// Moves a staged member into place; a replaced directory is renamed aside first (a
/// directory cannot be renamed over a non-empty one) and removed after.
fn install(staged: &Staged) -> std::io::Result<()> {
    let target = &staged.target;
    let is_dir = staged.temporary.is_dir();
    if is_dir && target.is_dir() {
        let old = retired(target);
        std::fs::rename(target, &old)?;
        std::fs::rename(&staged.temporary, target)?;
        return std::fs::remove_dir_all(&old);
    }
    if !is_dir && target.is_dir() {
        return Err(std::io::Error::other("a directory is in the way"));
    }
    std::fs::rename(&staged.temporary, target)
}

/// Writes a file through `fill`, fsyncs it, and returns its size and hash.
fn write_temporary(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<&File>) -> std::io::Result<()>,
) -> std::io::Result<Entry> {
    let file = File::create(path)?;
    {
        let mut out = BufWriter::new(&file);
        fill(&mut out)?;
        out.flush()?;
    }
    file.sync_all()?;
    let (bytes, sha256) = hash_file(path)?;
    Ok(Entry {
        path: String::new(),
        kind: "file".into(),
        bytes,
        sha256,
    })
}

fn hex(digest: &[u8]) -> String {
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// Size and hex SHA-256 of a file's bytes.
fn hash_file(path: &Path) -> std::io::Result<(u64, String)> {
    let mut file = File::open(path)?;
    let mut hasher = Sha256::new();
    let mut buffer = vec![0u8; 1 << 16];
    let mut bytes = 0u64;
    loop {
        let n = file.read(&mut buffer)?;
        if n == 0 {
            break;
        }
        hasher.update(&buffer[..n]);
        bytes += n as u64;
    }
    Ok((bytes, hex(&hasher.finalize())))
}

/// Size and hash of a directory (see [`Manifest`]); with `sync`, fsyncs every file and
/// directory inside on the way.
fn hash_dir(root: &Path, sync: bool) -> std::io::Result<(u64, String)> {
    let mut files = Vec::new();
    let mut pending = vec![root.to_path_buf()];
    while let Some(dir) = pending.pop() {
        for entry in std::fs::read_dir(&dir)? {
            let entry = entry?;
            let kind = entry.file_type()?;
            if kind.is_dir() {
                pending.push(entry.path());
            } else {
                files.push(entry.path());
            }
        }
        if sync {
            sync_dir(&dir)?;
        }
    }
    let mut lines = Vec::with_capacity(files.len());
    let mut total = 0u64;
    for file in &files {
        if sync {
            File::open(file)?.sync_all()?;
        }
        let (bytes, sha) = hash_file(file)?;
        total += bytes;
        let relative = file.strip_prefix(root).unwrap_or(file);
        lines.push(format!("{sha}  {}\n", relative.to_string_lossy()));
    }
    lines.sort();
    let mut hasher = Sha256::new();
    for line in &lines {
        hasher.update(line.as_bytes());
    }
    Ok((total, hex(&hasher.finalize())))
}

/// Makes renames inside `dir` durable (a no-op where directories cannot be opened).
fn sync_dir(dir: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        File::open(dir)?.sync_all()
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(())
    }
}

/// Arguments of `concord verify`.
#[derive(clap::Args, Debug)]
pub struct VerifyArgs {
    /// The output `concord clean -o OUT` wrote (its report is `<OUT stem>.report.json`), or
    /// the directory `concord audit --report DIR` wrote (sealed by `DIR/audit.json`).
    output: PathBuf,
    /// Print the checked members as JSON (`seal`, and `files`: `path`, `kind`, `bytes`,
    /// `sha256`).
    #[arg(long)]
    json: bool,
}

/// Runs `concord verify`.
pub(crate) fn run_verify(args: &VerifyArgs) -> Result<(), CliError> {
    let (seal, member) = seal_of(&args.output);
    let verified = verify(&seal)?;
    if let Some(name) = member
        && !verified.files.iter().any(|f| f.path == name)
    {
        return Err(usage(
            &args.output,
            &format!("is not listed in {}", seal.display()),
        ));
    }
    crate::print_report(args.json, &verified, |v| {
        let members: Vec<String> = v
            .files
            .iter()
            .map(|f| format!("{} ({} bytes)", f.path, f.bytes))
            .collect();
        println!(
            "{}: the output set is whole: {} match {}",
            args.output.display(),
            members.join(", "),
            v.seal
        );
    })
}

/// The seal of the set `output` belongs to, and the member name to look for in it (`None`:
/// `output` is an audit's directory or its `audit.json`). `clean`'s report beside `output`
/// comes first, so a cleaned dataset keeps its meaning whatever it is named or holds; else
/// a directory is an audit's (its seal may be missing after an interrupted audit, which
/// [`verify`] then says) and a file named `audit.json` is an audit's seal.
fn seal_of(output: &Path) -> (PathBuf, Option<String>) {
    let report = sibling(output, "report.json");
    let name = output
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    if report.is_file() {
        (report, Some(name))
    } else if output.is_dir() {
        (output.join(AUDIT_SEAL), None)
    } else if name == AUDIT_SEAL {
        (output.to_path_buf(), None)
    } else {
        (report, Some(name))
    }
}

/// What [`verify`] found in a whole set.
#[derive(Debug, Serialize)]
pub(crate) struct Verified {
    /// The seal that was checked.
    pub seal: String,
    /// The members it lists, all matching.
    pub files: Vec<Entry>,
}

/// Checks the set sealed by `seal`: every member its manifest lists exists with that size
/// and hash. Any difference — a missing seal, a missing or changed member, a set left
/// half-renamed by a killed run — is an error naming the file.
pub(crate) fn verify(seal: &Path) -> Result<Verified, CliError> {
    let text = std::fs::read_to_string(seal).map_err(|e| {
        usage(
            seal,
            &format!("cannot read the report: {e}; the output set is incomplete"),
        )
    })?;
    let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
        usage(
            seal,
            &format!("line {}, column {}: not JSON: {e}", e.line(), e.column()),
        )
    })?;
    let manifest: Manifest = value
        .get("output_set")
        .cloned()
        .ok_or_else(|| {
            usage(
                seal,
                "the report has no 'output_set' (written by an older Concord?)",
            )
        })
        .and_then(|v| {
            serde_json::from_value(v)
                .map_err(|e| usage(seal, &format!("'output_set' is malformed: {e}")))
        })?;
    if manifest.version != MANIFEST_VERSION {
        return Err(usage(
            seal,
            &format!("'output_set' version {} is not supported", manifest.version),
        ));
    }
    let dir = parent(seal);
    for entry in &manifest.files {
        let path = dir.join(&entry.path);
        let name = || path.display().to_string();
        let (bytes, sha256) = match entry.kind.as_str() {
            "directory" => hash_dir(&path, false),
            _ => hash_file(&path),
        }
        .map_err(|e| {
            CliError::Usage(format!(
                "{}: cannot read: {e}; the output set is incomplete",
                name()
            ))
        })?;
        if bytes != entry.bytes || sha256 != entry.sha256 {
            return Err(CliError::Usage(format!(
                "{}: differs from its report {} ({bytes} bytes, sha256 {}..., the report says {} bytes, {}...); the set is stale or was changed",
                name(),
                seal.display(),
                &sha256[..12],
                entry.bytes,
                entry.sha256.get(..12).unwrap_or(&entry.sha256),
            )));
        }
    }
    Ok(Verified {
        seal: seal.display().to_string(),
        files: manifest.files,
    })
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

    struct Paths {
        data: PathBuf,
        log: PathBuf,
        report: PathBuf,
    }

    fn paths(dir: &Path) -> Paths {
        Paths {
            data: dir.join("out.csv"),
            log: dir.join("out.changes.csv"),
            report: dir.join("out.report.json"),
        }
    }

    fn set(p: &Paths, force: bool) -> OutputSet {
        OutputSet::new(force)
            .file(&p.data)
            .file(&p.log)
            .seal(&p.report)
    }

    fn seal_text(m: &Manifest) -> String {
        serde_json::json!({ "output_set": m }).to_string()
    }

    /// Stages `data` and `log` contents and commits after `renames` renames.
    fn write(p: &Paths, force: bool, data: &str, log: &str, renames: usize) {
        let mut pending = set(p, force).prepare(&[]).unwrap();
        pending
            .stage_file(&p.data, |w| w.write_all(data.as_bytes()))
            .unwrap();
        pending
            .stage_file(&p.log, |w| w.write_all(log.as_bytes()))
            .unwrap();
        pending.commit_until(seal_text, renames).unwrap();
    }

    fn hidden(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with('.') && !n.ends_with(".lock"))
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_committed_set_verifies_and_a_changed_member_does_not() {
        let dir = tempfile::tempdir().unwrap();
        let p = paths(dir.path());
        write(&p, false, "a\n1\n", "row\n", usize::MAX);
        let verified = verify(&p.report).unwrap();
        assert_eq!(verified.files.len(), 2);
        assert_eq!(verified.files[0].path, "out.csv");
        assert_eq!(verified.files[0].bytes, 4);
        assert!(hidden(dir.path()).is_empty(), "{:?}", hidden(dir.path()));
        std::fs::write(&p.log, "row\n7\n").unwrap();
        let err = verify(&p.report).unwrap_err().to_string();
        assert!(
            err.contains("out.changes.csv: differs from its report"),
            "{err}"
        );
        assert_eq!(err.lines().count(), 1);
    }

    #[test]
    fn a_member_left_out_is_removed_on_commit_and_not_listed() {
        let dir = tempfile::tempdir().unwrap();
        let p = paths(dir.path());
        write(&p, false, "a\n", "row\n", usize::MAX);
        let mut pending = set(&p, true).prepare(&[]).unwrap();
        pending
            .stage_file(&p.data, |w| w.write_all(b"b\n"))
            .unwrap();
        pending.leave_out(&p.log).unwrap();
        assert!(pending.leave_out(&p.log).is_err(), "left out twice");
        pending.commit(seal_text).unwrap();
        assert!(!p.log.exists());
        let verified = verify(&p.report).unwrap();
        let listed: Vec<&str> = verified.files.iter().map(|f| f.path.as_str()).collect();
        assert_eq!(listed, ["out.csv"]);
    }

    #[test]
    fn a_directory_where_a_file_member_goes_is_refused_before_commit() {
        let dir = tempfile::tempdir().unwrap();
        let p = paths(dir.path());
        std::fs::create_dir(&p.log).unwrap();
        std::fs::write(p.log.join("keep.txt"), "mine").unwrap();
        let mut pending = set(&p, true).prepare(&[]).unwrap();
        for err in [
            pending.leave_out(&p.log).unwrap_err(),
            pending
                .stage_file(&p.log, |w| w.write_all(b"x"))
                .unwrap_err(),
        ] {
            assert!(err.to_string().contains("is a directory"), "{err}");
        }
        drop(pending);
        assert!(p.log.join("keep.txt").is_file());
    }

    #[test]
    fn verify_finds_the_seal_of_a_cleaned_file_or_an_audit() {
        let dir = tempfile::tempdir().unwrap();
        let p = paths(dir.path());
        // No report beside `out.csv` yet: its report is still where the error points.
        assert_eq!(seal_of(&p.data), (p.report.clone(), Some("out.csv".into())));
        std::fs::write(&p.report, "{}").unwrap();
        assert_eq!(seal_of(&p.data), (p.report.clone(), Some("out.csv".into())));
        // A directory without a report beside it is an audit's, sealed or not (yet).
        let audit = dir.path().join("audit");
        std::fs::create_dir(&audit).unwrap();
        assert_eq!(seal_of(&audit), (audit.join(AUDIT_SEAL), None));
        std::fs::write(audit.join(AUDIT_SEAL), "{}").unwrap();
        assert_eq!(
            seal_of(&audit.join(AUDIT_SEAL)),
            (audit.join(AUDIT_SEAL), None)
        );
        // A cleaned LeRobot directory keeps its own report first.
        let lerobot = dir.path().join("clean");
        std::fs::create_dir(&lerobot).unwrap();
        std::fs::write(dir.path().join("clean.report.json"), "{}").unwrap();
        assert_eq!(
            seal_of(&lerobot),
            (dir.path().join("clean.report.json"), Some("clean".into()))
        );
    }

    #[test]
    fn an_existing_member_is_refused_without_force_before_any_work() {
        let dir = tempfile::tempdir().unwrap();
        let p = paths(dir.path());
        std::fs::write(&p.report, "{}").unwrap();
        let err = set(&p, false).prepare(&[]).unwrap_err();
        assert_eq!(err.exit_code(), 2);
        assert!(
            err.to_string().contains("out.report.json: already exists"),
            "{err}"
        );
        assert!(set(&p, true).prepare(&[]).is_ok());
    }

    #[test]
    fn a_missing_directory_fails_in_prepare() {
        let dir = tempfile::tempdir().unwrap();
        let p = paths(&dir.path().join("nope"));
        let err = set(&p, false).prepare(&[]).unwrap_err().to_string();
        assert!(err.contains("does not exist"), "{err}");
    }

    #[test]
    fn a_kill_between_renames_is_detected_and_cleaned_up_by_the_next_run() {
        for renames in 0..3 {
            let dir = tempfile::tempdir().unwrap();
            let p = paths(dir.path());
            write(&p, false, "old\n", "old log\n", usize::MAX);
            write(&p, true, "new\n", "new log\n", renames);
            // No seal, or not the new one: the half-written set never verifies.
            assert!(verify(&p.report).is_err(), "killed after {renames} renames");
            assert!(!hidden(dir.path()).is_empty());
            // The next run removes the stale temporaries and writes a whole set.
            write(&p, true, "third\n", "third log\n", usize::MAX);
            assert!(hidden(dir.path()).is_empty(), "{:?}", hidden(dir.path()));
            verify(&p.report).unwrap();
            assert_eq!(std::fs::read_to_string(&p.data).unwrap(), "third\n");
        }
    }

    #[test]
    fn an_error_before_commit_leaves_the_old_set_and_no_temporaries() {
        let dir = tempfile::tempdir().unwrap();
        let p = paths(dir.path());
        write(&p, false, "old\n", "old log\n", usize::MAX);
        {
            let mut pending = set(&p, true).prepare(&[]).unwrap();
            pending
                .stage_file(&p.data, |w| w.write_all(b"new"))
                .unwrap();
            let failed = pending.stage_file(&p.log, |_| Err(std::io::Error::other("disk full")));
            assert!(failed.unwrap_err().to_string().contains("disk full"));
        }
        assert!(hidden(dir.path()).is_empty());
        verify(&p.report).unwrap();
        assert_eq!(std::fs::read_to_string(&p.data).unwrap(), "old\n");
    }

    #[test]
    fn a_second_writer_fails_clearly_while_the_first_holds_the_set() {
        let dir = tempfile::tempdir().unwrap();
        let p = paths(dir.path());
        let first = set(&p, true).prepare(&[]).unwrap();
        let err = set(&p, true).prepare(&[]).unwrap_err();
        assert_eq!(err.exit_code(), 2);
        let text = err.to_string();
        assert!(
            text.contains(&format!(
                "process {} is writing this output set",
                std::process::id()
            )),
            "{text}"
        );
        drop(first);
        assert!(set(&p, true).prepare(&[]).is_ok());
    }

    #[test]
    fn directory_members_replace_whole_directories() {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("out");
        let report = dir.path().join("out.report.json");
        let stage = |force: bool, files: &[(&str, &str)]| {
            let mut pending = OutputSet::new(force)
                .file(&data)
                .seal(&report)
                .prepare(&[])
                .unwrap();
            pending
                .stage_path(&data, |d| {
                    let fill = || {
                        std::fs::create_dir_all(d.join("meta"))?;
                        for (name, text) in files {
                            std::fs::write(d.join(name), text)?;
                        }
                        Ok(())
                    };
                    fill().map_err(|e: std::io::Error| CliError::Output(e.to_string()))
                })
                .unwrap();
            pending.commit(seal_text).unwrap()
        };
        stage(false, &[("meta/info.json", "{}"), ("a.txt", "one")]);
        verify(&report).unwrap();
        let manifest = stage(true, &[("b.txt", "two")]);
        assert_eq!(manifest.files[0].kind, "directory");
        assert_eq!(manifest.files[0].bytes, 3);
        assert!(!data.join("a.txt").exists() && data.join("b.txt").exists());
        verify(&report).unwrap();
        std::fs::write(data.join("b.txt"), "changed").unwrap();
        assert!(verify(&report).is_err());
    }
}
