//! A run's output folder as one unit: claimed by one process, written beside
//! the old run, swapped in whole, and checkable by its readers.
//!
//! Each tool that writes a folder of outputs (`spl-match`, `spl-localize`,
//! `spl-train`, `spl-perturb`, `spl-eval evaluate`) goes through three steps:
//!
//! 1. **Claim** ([`Claim::take`]). `<parent>/.<name>.lock` is opened and
//!    locked (`flock`, exclusive, non-blocking) and this process's pid is
//!    written into it. A second run on the same `--out` fails at once with
//!    [`Error::Busy`], naming the folder and the other process. The kernel
//!    drops the lock when its holder exits, however it exits, so the lock
//!    file of a killed run is a stale claim that the next run simply takes;
//!    no pid has to be judged alive for that. The lock file is removed when
//!    the claim ends (while still locked; a run that opened the file just
//!    before and locks it after sees that it is no longer the file at that
//!    path and tries again).
//! 2. **Stage** ([`Staging::begin`]). The run is written into a hidden
//!    sibling, `<parent>/.<name>.new-<pid>`. `<out>` keeps the old run,
//!    complete, the whole time.
//! 3. **Swap** ([`Staging::commit`]). The complete new run and `<out>` are
//!    exchanged in one step (`renameat2(RENAME_EXCHANGE)` on Linux), or the
//!    new run is renamed to `<out>` when there was none. Whatever the moment
//!    a kill lands, `<out>` holds the old complete run or the new one. Files
//!    of the old folder that are not run files (a log another program writes
//!    there, a user's notes) are then moved into the new one, and the old
//!    folder is removed.
//!
//! A killed run leaves its sibling behind; [`recover`], run under the claim
//! at every start, finishes or discards the siblings of processes that are
//! gone. Where the exchange is not available (another OS, a file system
//! without it) the swap takes two renames, through
//! `<parent>/.<name>.old-<pid>`; a kill between them leaves `<out>` missing,
//! and [`recover`] puts the old run back.
//!
//! [`RunOutput`] bundles the three steps for a tool and gives the run an id.
//! Its `run.json` records `"run_id"` and, under `"run_files"`, the SHA-256
//! and size of every other file of the run ([`RunManifest`]). A `.npy` header
//! cannot carry extra keys (numpy refuses them) and `matches.csv` keeps the
//! format every reader knows, so it is `run.json` that names, by content,
//! which files are its run's; a reader checks each file it reads against it
//! ([`RunManifest::check`]) and refuses a folder that mixes two runs.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::ffi::OsString;
use std::fs::File;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The folder holding `out` and `out`'s name, `out` resolved through
/// symbolic links when it exists; `None` when it has no name (`/`).
fn split(out: &Path) -> Option<(PathBuf, OsString)> {
    let abs = std::fs::canonicalize(out).ok().or_else(|| {
        let name = out.file_name()?;
        let parent = match out.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        Some(std::fs::canonicalize(parent).ok()?.join(name))
    })?;
    Some((abs.parent()?.to_path_buf(), abs.file_name()?.to_os_string()))
}

/// Like [`split`], creating `out`'s parent folders first; an error names
/// `--out` when `out` has no name.
fn split_creating(out: &Path) -> Result<(PathBuf, OsString)> {
    if let Some(p) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(p).map_err(|e| Error::io(p, e))?;
    }
    split(out).ok_or_else(|| Error::Param {
        name: "--out".into(),
        value: out.display().to_string(),
        reason: "a run folder needs a name (not / or ..)".into(),
    })
}

/// `<parent>/.<name>.<tag>-<pid>`.
fn sibling(parent: &Path, name: &OsString, tag: &str, pid: u32) -> PathBuf {
    let mut s = OsString::from(".");
    s.push(name);
    s.push(format!(".{tag}-{pid}"));
    parent.join(s)
}

/// `<parent>/.<name>.lock`.
fn lock_path(parent: &Path, name: &OsString) -> PathBuf {
    let mut s = OsString::from(".");
    s.push(name);
    s.push(".lock");
    parent.join(s)
}

/// Whether process `pid` may still be running (always true where `/proc`
/// cannot tell).
pub fn alive(pid: u32) -> bool {
    pid == std::process::id()
        || !Path::new("/proc/self").exists()
        || Path::new("/proc").join(pid.to_string()).exists()
}

/// An exclusive claim on a run folder, held until dropped. See the module
/// docs.
#[derive(Debug)]
pub struct Claim {
    out: PathBuf,
    lock: PathBuf,
    // Holds the lock; closed (and so unlocked) after the file is removed.
    _file: File,
}

impl Claim {
    /// Claims `out` for this process, or fails at once with [`Error::Busy`]
    /// when a live process holds it. `out`'s parent folders are created.
    pub fn take(out: &Path) -> Result<Claim> {
        let (parent, name) = split_creating(out)?;
        let target = parent.join(&name);
        let lock = lock_path(&parent, &name);
        // Another run may remove the file between our open and our lock
        // (its claim ended): then the lock we got is on a file no longer at
        // that path, and we try again on the new one.
        for _ in 0..100 {
            let file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&lock)
                .map_err(|e| Error::io(&lock, e))?;
            if !try_lock(&file).map_err(|e| Error::io(&lock, e))? {
                return Err(Error::Busy {
                    path: target,
                    pid: holder(&lock),
                    lock,
                });
            }
            if !same_file(&file, &lock) {
                continue;
            }
            file.set_len(0).map_err(|e| Error::io(&lock, e))?;
            (&file)
                .write_all(format!("{}\n", std::process::id()).as_bytes())
                .map_err(|e| Error::io(&lock, e))?;
            return Ok(Claim {
                out: target,
                lock,
                _file: file,
            });
        }
        Err(Error::Busy {
            path: target,
            pid: holder(&lock),
            lock,
        })
    }

    /// The claimed folder, resolved (absolute, through symbolic links).
    pub fn out(&self) -> &Path {
        &self.out
    }
}

impl Drop for Claim {
    fn drop(&mut self) {
        // Removed while still locked; the file closes after this.
        let _ = std::fs::remove_file(&self.lock);
    }
}

/// Whether the open `file` is still the file at `path`.
#[cfg(unix)]
fn same_file(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_: &File, path: &Path) -> bool {
    path.exists()
}

/// The pid written into a lock file by its holder. The holder writes it
/// just after locking, so an empty or stale content is read again for a
/// moment.
fn holder(lock: &Path) -> Option<u32> {
    let mut last = None;
    for _ in 0..50 {
        let pid = std::fs::read_to_string(lock)
            .ok()
            .and_then(|s| s.trim().parse::<u32>().ok());
        if let Some(p) = pid {
            if alive(p) {
                return Some(p);
            }
            last = Some(p);
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    last
}

/// Takes an exclusive `flock` on `file` without waiting; `false` when
/// another open file holds it.
#[cfg(unix)]
#[allow(unsafe_code)]
fn try_lock(file: &File) -> std::io::Result<bool> {
    use std::ffi::c_int;
    use std::os::unix::io::AsRawFd;
    extern "C" {
        fn flock(fd: c_int, operation: c_int) -> c_int;
    }
    const LOCK_EX: c_int = 2;
    const LOCK_NB: c_int = 4;
    // SAFETY: flock only reads its two integer arguments; the descriptor
    // belongs to `file`, which outlives the call.
    let r = unsafe { flock(file.as_raw_fd(), LOCK_EX | LOCK_NB) };
    if r == 0 {
        return Ok(true);
    }
    let e = std::io::Error::last_os_error();
    if e.kind() == std::io::ErrorKind::WouldBlock {
        Ok(false)
    } else {
        Err(e)
    }
}

/// No `flock` here: every claim succeeds (runs are not kept apart).
#[cfg(not(unix))]
fn try_lock(_: &File) -> std::io::Result<bool> {
    Ok(true)
}

/// The siblings of `out` (`tag` "new" or "old") whose process is gone.
fn dead_siblings(parent: &Path, name: &OsString) -> Vec<(PathBuf, &'static str)> {
    let mut prefix = OsString::from(".");
    prefix.push(name);
    prefix.push(".");
    let prefix = prefix.to_string_lossy().into_owned();
    let Ok(rd) = std::fs::read_dir(parent) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for ent in rd.flatten() {
        let file = ent.file_name().to_string_lossy().into_owned();
        let Some(rest) = file.strip_prefix(&prefix) else {
            continue;
        };
        for tag in ["new", "old"] {
            let pid = rest
                .strip_prefix(tag)
                .and_then(|r| r.strip_prefix('-'))
                .and_then(|p| p.parse::<u32>().ok());
            if let Some(pid) = pid {
                if !alive(pid) && ent.path().is_dir() {
                    out.push((ent.path(), tag));
                }
            }
        }
    }
    // "old" first: it may have to become `out` again.
    out.sort_by_key(|(p, tag)| (*tag != "old", p.clone()));
    out
}

/// Moves the entries of `from` that are not `run_files` into `to`, where
/// `to` has no entry of that name.
fn move_extras(from: &Path, to: &Path, run_files: &[&str]) {
    let Ok(rd) = std::fs::read_dir(from) else {
        return;
    };
    for ent in rd.flatten() {
        let name = ent.file_name();
        if run_files.iter().any(|f| name == *f) {
            continue;
        }
        let dest = to.join(&name);
        if std::fs::symlink_metadata(&dest).is_err() {
            let _ = std::fs::rename(ent.path(), dest);
        }
    }
}

/// Finishes or discards what killed runs left beside `out`: an old run whose
/// swap stopped between its two renames goes back to `out`; every other
/// sibling of a process that is gone hands its non-run files to `out` (they
/// belong to a replaced run) and is removed.
pub fn recover(out: &Path, run_files: &[&str]) -> Result<()> {
    let Some((parent, name)) = split(out) else {
        return Ok(());
    };
    let target = parent.join(&name);
    for (path, tag) in dead_siblings(&parent, &name) {
        if tag == "old" && std::fs::symlink_metadata(&target).is_err() {
            std::fs::rename(&path, &target).map_err(|e| Error::io(&path, e))?;
            continue;
        }
        if target.is_dir() {
            move_extras(&path, &target, run_files);
        }
        std::fs::remove_dir_all(&path).map_err(|e| Error::io(&path, e))?;
    }
    Ok(())
}

/// A run being written beside `out`, swapped in by [`Staging::commit`] and
/// removed when dropped uncommitted (an error, a diverged training).
#[derive(Debug)]
pub struct Staging {
    out: PathBuf,
    dir: PathBuf,
    done: bool,
}

impl Staging {
    /// Creates the sibling folder of `out` (which need not exist yet). The
    /// caller holds the [`Claim`] on `out`.
    pub fn begin(out: &Path) -> Result<Self> {
        let (parent, name) = split_creating(out)?;
        let out = parent.join(&name);
        if let Ok(cwd) = std::env::current_dir() {
            if cwd.starts_with(&out) {
                return Err(Error::Param {
                    name: "--out".into(),
                    value: out.display().to_string(),
                    reason: "a run replaces the whole folder, and this one holds the current \
                             folder; run from elsewhere"
                        .into(),
                });
            }
        }
        let dir = sibling(&parent, &name, "new", std::process::id());
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        }
        std::fs::create_dir(&dir).map_err(|e| Error::io(&dir, e))?;
        Ok(Staging {
            out,
            dir,
            done: false,
        })
    }

    /// Where the new run is written.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The folder the run goes to, resolved.
    pub fn out(&self) -> &Path {
        &self.out
    }

    /// Puts the complete new run at `out` in one step, then moves the old
    /// folder's non-run files into it and removes the old run.
    pub fn commit(mut self, run_files: &[&str]) -> Result<()> {
        sync_dir(&self.dir);
        if std::fs::symlink_metadata(&self.out).is_err() {
            // Nothing to replace: one rename. An empty folder that someone
            // makes meanwhile is replaced; anything else fails the rename.
            std::fs::rename(&self.dir, &self.out).map_err(|e| Error::io(&self.out, e))?;
            self.done = true;
            if let Some(p) = self.out.parent() {
                sync_dir(p);
            }
            return Ok(());
        }
        let old = match exchange(&self.dir, &self.out) {
            Ok(()) => self.dir.clone(),
            Err(_) => {
                // Two renames; `recover` repairs a kill between them.
                let parent = self.out.parent().expect("split gave a parent");
                let name = self.out.file_name().expect("split gave a name");
                let old = sibling(parent, &name.to_os_string(), "old", std::process::id());
                std::fs::rename(&self.out, &old).map_err(|e| Error::io(&self.out, e))?;
                if let Err(e) = std::fs::rename(&self.dir, &self.out) {
                    let _ = std::fs::rename(&old, &self.out);
                    return Err(Error::io(&self.out, e));
                }
                old
            }
        };
        self.done = true;
        if let Some(p) = self.out.parent() {
            sync_dir(p);
        }
        // The new run is in place; what is left is tidying, which
        // `recover` redoes at the next start if it is cut short here.
        move_extras(&old, &self.out, run_files);
        let _ = std::fs::remove_dir_all(&old);
        Ok(())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// Flushes a folder's entries to disk where that can be done (best effort).
fn sync_dir(dir: &Path) {
    if let Ok(f) = File::open(dir) {
        let _ = f.sync_all();
    }
}

/// Swaps two paths atomically (`renameat2` with `RENAME_EXCHANGE`).
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    use std::ffi::{c_char, c_int, c_uint, CString};
    use std::os::unix::ffi::OsStrExt;
    extern "C" {
        fn renameat2(
            olddirfd: c_int,
            oldpath: *const c_char,
            newdirfd: c_int,
            newpath: *const c_char,
            flags: c_uint,
        ) -> c_int;
    }
    const AT_FDCWD: c_int = -100;
    const RENAME_EXCHANGE: c_uint = 2;
    let a = CString::new(a.as_os_str().as_bytes())?;
    let b = CString::new(b.as_os_str().as_bytes())?;
    // SAFETY: both pointers are NUL-terminated strings that outlive the
    // call, and renameat2 only reads them.
    let r = unsafe { renameat2(AT_FDCWD, a.as_ptr(), AT_FDCWD, b.as_ptr(), RENAME_EXCHANGE) };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// No atomic exchange here: [`Staging::commit`] falls back to two renames.
#[cfg(not(target_os = "linux"))]
fn exchange(_: &Path, _: &Path) -> std::io::Result<()> {
    Err(std::io::ErrorKind::Unsupported.into())
}

/// Hex SHA-256 of some bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// One file of a run, by content.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileDigest {
    pub sha256: String,
    pub bytes: u64,
}

/// The key of `run.json` that holds the run's id.
pub const RUN_ID: &str = "run_id";
/// The key of `run.json` that holds the digests of the run's other files.
pub const RUN_FILES: &str = "run_files";

/// What a `run.json` says about the files of its run: its id and each
/// file's digest.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunManifest {
    pub run_id: String,
    pub files: BTreeMap<String, FileDigest>,
}

impl RunManifest {
    /// The manifest in `run` (a parsed `run.json`), or `None` when it has
    /// none (a run written before runs recorded their files). `path` names
    /// `run.json` in errors.
    pub fn from_run_json(path: &Path, run: &Value) -> Result<Option<Self>> {
        let (id, files) = (run.get(RUN_ID), run.get(RUN_FILES));
        if id.is_none() && files.is_none() {
            return Ok(None);
        }
        let bad = |reason: String| Error::Param {
            name: format!("{} {RUN_ID}/{RUN_FILES}", path.display()),
            value: format!(
                "{}/{}",
                id.map_or("missing".into(), Value::to_string),
                if files.is_some() { "…" } else { "missing" }
            ),
            reason,
        };
        let run_id = id
            .and_then(Value::as_str)
            .ok_or_else(|| bad("expected a string run id".into()))?
            .to_string();
        let files: BTreeMap<String, FileDigest> = files
            .cloned()
            .map(serde_json::from_value)
            .transpose()
            .map_err(|e| bad(format!("expected {{NAME: {{sha256, bytes}}}}: {e}")))?
            .ok_or_else(|| bad("no file digests".into()))?;
        Ok(Some(RunManifest { run_id, files }))
    }

    /// Checks that `bytes`, read from `dir/name`, are the file this run
    /// wrote; an error names the file, the run and what differs.
    pub fn check(&self, dir: &Path, name: &str, bytes: &[u8]) -> Result<()> {
        let path = dir.join(name);
        let Some(want) = self.files.get(name) else {
            return Err(Error::MixedRun {
                path,
                reason: format!(
                    "run.json (run {}) does not list this file among its outputs ({}); it \
                     comes from another run",
                    self.run_id,
                    self.files.keys().cloned().collect::<Vec<_>>().join(", ")
                ),
            });
        };
        let got = sha256_hex(bytes);
        if got != want.sha256 || bytes.len() as u64 != want.bytes {
            return Err(Error::MixedRun {
                path,
                reason: format!(
                    "is not the file run {} wrote (sha256 {}, {} bytes; run.json records {}, \
                     {} bytes): the folder mixes the outputs of two runs",
                    self.run_id,
                    &got[..12],
                    bytes.len(),
                    &want.sha256[..want.sha256.len().min(12)],
                    want.bytes
                ),
            });
        }
        Ok(())
    }

    /// Names of the listed files that `dir` lacks.
    pub fn missing(&self, dir: &Path) -> Vec<String> {
        self.files
            .keys()
            .filter(|f| !dir.join(f).exists())
            .cloned()
            .collect()
    }
}

/// A new run id: UTC start time, pid and 32 random bits
/// (`20250131T120000Z-4242-9f3a0c1d`).
pub fn new_run_id() -> String {
    let t = crate::record::utc_iso8601(std::time::SystemTime::now()).replace([':', '-'], "");
    format!("{t}-{}-{:08x}", std::process::id(), rand::random::<u32>())
}

/// One run of a tool into an output folder: claimed, written into a staging
/// sibling, swapped in whole by [`RunOutput::commit`]. See the module docs.
#[derive(Debug)]
pub struct RunOutput {
    // Field order: the staging folder goes before the claim is released.
    staging: Staging,
    _claim: Claim,
    run_files: Vec<String>,
    run_id: String,
    files: BTreeMap<String, FileDigest>,
}

impl RunOutput {
    /// Claims `out` ([`Claim::take`]), repairs what killed runs left
    /// ([`recover`]), refuses existing run files unless `force`
    /// ([`Error::Exists`]), and opens the staging folder. `run_files` are
    /// every file or folder name the tool may write (all of them are
    /// replaced: none of the old run's is kept beside the new one).
    pub fn begin(out: &Path, run_files: &[&str], force: bool) -> Result<Self> {
        let claim = Claim::take(out)?;
        recover(claim.out(), run_files)?;
        if !force {
            if let Some(p) = run_files
                .iter()
                .map(|f| claim.out().join(f))
                .find(|p| std::fs::symlink_metadata(p).is_ok())
            {
                return Err(Error::Exists { path: p });
            }
        }
        let staging = Staging::begin(claim.out())?;
        Ok(RunOutput {
            staging,
            _claim: claim,
            run_files: run_files.iter().map(|f| f.to_string()).collect(),
            run_id: new_run_id(),
            files: BTreeMap::new(),
        })
    }

    /// The staging folder: where the run's files are written.
    pub fn dir(&self) -> &Path {
        self.staging.dir()
    }

    /// The output folder, resolved.
    pub fn out(&self) -> &Path {
        self.staging.out()
    }

    /// This run's id.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// `name`'s path in the staging folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir().join(name)
    }

    /// Records the digest of `name`, a file already written into the
    /// staging folder.
    pub fn add(&mut self, name: &str) -> Result<()> {
        let p = self.path(name);
        let bytes = std::fs::metadata(&p).map_err(|e| Error::io(&p, e))?.len();
        let sha256 = crate::atomic::sha256_file(&p)?;
        self.files
            .insert(name.to_string(), FileDigest { sha256, bytes });
        Ok(())
    }

    /// Writes `name` into the staging folder with `bytes` and records its
    /// digest.
    pub fn write(&mut self, name: &str, bytes: &[u8]) -> Result<()> {
        let p = self.path(name);
        crate::atomic::write_atomic(&p, |w| w.write_all(bytes))?;
        self.files.insert(
            name.to_string(),
            FileDigest {
                sha256: sha256_hex(bytes),
                bytes: bytes.len() as u64,
            },
        );
        Ok(())
    }

    /// Puts `"run_id"` and `"run_files"` (the digests recorded so far) into
    /// a JSON object, the run's `run.json`.
    pub fn insert_manifest(&self, json: &mut Value) {
        if let Some(o) = json.as_object_mut() {
            o.insert(RUN_ID.into(), Value::String(self.run_id.clone()));
            o.insert(
                RUN_FILES.into(),
                serde_json::to_value(&self.files).expect("digests serialise"),
            );
        }
    }

    /// The manifest (`"run_id"`, `"run_files"`) appended to the pretty
    /// JSON object `text`, keeping the object's own text as it is; `None`
    /// when `text` is not a JSON object.
    pub fn append_manifest(&self, text: &str) -> Option<String> {
        let body = text.trim_end();
        let inner = body.strip_prefix('{')?.strip_suffix('}')?.trim_end();
        let files = serde_json::to_string_pretty(&self.files)
            .expect("digests serialise")
            .replace('\n', "\n  ");
        let sep = if inner.trim().is_empty() { "" } else { "," };
        Some(format!(
            "{{{inner}{sep}\n  \"{RUN_ID}\": {},\n  \"{RUN_FILES}\": {files}\n}}\n",
            Value::String(self.run_id.clone())
        ))
    }

    /// Writes `json` with the manifest as `name` (the run's `run.json`),
    /// pretty-printed with a final newline.
    pub fn write_run_json(&mut self, name: &str, json: &Value) -> Result<()> {
        let mut json = json.clone();
        self.insert_manifest(&mut json);
        let text = serde_json::to_string_pretty(&json).expect("json serialises") + "\n";
        let p = self.path(name);
        crate::atomic::write_atomic(&p, |w| w.write_all(text.as_bytes()))
    }

    /// Swaps the complete run in and releases the claim; returns the output
    /// folder.
    pub fn commit(self) -> Result<PathBuf> {
        let out = self.out().to_path_buf();
        let RunOutput {
            staging,
            _claim,
            run_files,
            ..
        } = self;
        let names: Vec<&str> = run_files.iter().map(String::as_str).collect();
        staging.commit(&names)?;
        drop(_claim);
        Ok(out)
    }
}

#[cfg(test)]
mod tests;
