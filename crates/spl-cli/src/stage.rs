//! Cached stages: each stage's folder is named by a hash of everything that
//! determines its outputs (tool binary, arguments, input file contents,
//! upstream stage keys), and holds a `.done.json` marker once it finished.
//! A second run reuses finished stages; an interrupted one re-runs only the
//! unfinished ones (and tools that resume, such as `spl-extract` and
//! `spl-train --resume`, pick up where they stopped inside the folder).

use anyhow::{bail, Context, Result};
use serde_json::{json, Value};
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::Instant;

/// The folder of a finished stage holds this marker.
pub const DONE: &str = ".done.json";

/// Hex SHA-256 of some bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let mut h = Sha256::new();
    h.update(bytes);
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// Sibling binaries of `spl` and the stage cache.
pub struct StageCache {
    /// Folder holding `spl-extract`, `spl-train`, … (next to `spl` by default).
    pub bin_dir: PathBuf,
    /// The cache folder (`results/cache`).
    pub root: PathBuf,
    /// Memoised file hashes (path → sha256).
    hashes: Mutex<HashMap<PathBuf, String>>,
    /// Start of the run, for progress lines.
    pub start: Instant,
    /// Stage log (name, status, seconds), for the report.
    pub log: Mutex<Vec<StageRecord>>,
    /// The command its progress lines name (`spl reproduce`, `spl run`).
    pub command: &'static str,
}

/// One line of the stage log.
#[derive(Clone, Debug)]
pub struct StageRecord {
    /// Stage name.
    pub name: String,
    /// `ran` or `cached`.
    pub status: &'static str,
    /// Seconds this run spent on it (0 when cached).
    pub seconds: f64,
    /// Seconds the stage took when it ran (from its marker).
    pub original_seconds: f64,
}

/// A file and what identifies its contents: the key of the stage that
/// wrote it, or the sha256 of a file from outside the cache. Stage keys
/// name their inputs by `key`, never by path.
#[derive(Clone, Debug, PartialEq)]
pub struct Output {
    pub file: PathBuf,
    pub key: String,
}

impl Output {
    /// A file from outside the cache, with its sha256.
    pub fn outside(file: PathBuf, sha: &str) -> Self {
        Output {
            file,
            key: sha.to_string(),
        }
    }

    /// `name` inside `stage`'s folder, named in keys `<stage key>/<name>`
    /// (two files of one stage are two inputs).
    pub fn of(stage: &Stage, name: &str) -> Self {
        Output {
            file: stage.path(name),
            key: format!("{}/{name}", stage.key),
        }
    }
}

/// A stage's folder and key.
#[derive(Clone, Debug)]
pub struct Stage {
    /// Stage name (also the folder prefix).
    pub name: String,
    /// 16 hex digits of the fingerprint's hash.
    pub key: String,
    /// `cache/<name>-<key>`.
    pub dir: PathBuf,
    /// What the key was computed from.
    pub fingerprint: Value,
}

impl Stage {
    /// Whether the stage finished before.
    pub fn is_done(&self) -> bool {
        self.dir.join(DONE).is_file()
    }

    /// A path inside the stage folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Seconds recorded in the marker.
    pub fn recorded_seconds(&self) -> f64 {
        std::fs::read(self.dir.join(DONE))
            .ok()
            .and_then(|b| serde_json::from_slice::<Value>(&b).ok())
            .and_then(|v| v["seconds"].as_f64())
            .unwrap_or(0.0)
    }
}

impl StageCache {
    /// Binaries in `bin_dir`, stage folders under `root`.
    pub fn new(bin_dir: PathBuf, root: PathBuf) -> Self {
        StageCache {
            bin_dir,
            root,
            hashes: Mutex::new(HashMap::new()),
            start: Instant::now(),
            log: Mutex::new(Vec::new()),
            command: "spl reproduce",
        }
    }

    /// The same cache, its progress lines naming `command`.
    pub fn for_command(mut self, command: &'static str) -> Self {
        self.command = command;
        self
    }

    /// The folder `spl` runs from (where `make build` puts every binary).
    pub fn default_bin_dir() -> Result<PathBuf> {
        let exe = std::env::current_exe().context("cannot find the running executable")?;
        Ok(exe
            .parent()
            .context("the executable has no parent folder")?
            .to_path_buf())
    }

    /// Path of a sibling tool; an error saying how to build it when missing.
    pub fn tool(&self, name: &str) -> Result<PathBuf> {
        let p = self.bin_dir.join(name);
        if p.is_file() {
            return Ok(p);
        }
        let krate = match name {
            "spl-extract" | "spl-weights" => "spl-encoder",
            "spl-train" | "spl-localize" => "spl-model",
            "spl-match" => "spl-baselines",
            "spl-eval" => "spl-eval",
            "spl-data" => "spl-data",
            _ => "?",
        };
        bail!(
            "tool `{name}` not found in {} (build it with `cargo build --release -p {krate}`, \
             or point --bin-dir at the folder that holds it)",
            self.bin_dir.display()
        )
    }

    /// SHA-256 of a file's content, memoised for the run.
    pub fn file_sha(&self, path: &Path) -> Result<String> {
        if let Some(h) = self.hashes.lock().unwrap().get(path) {
            return Ok(h.clone());
        }
        let h =
            spl_core::sha256_file(path).with_context(|| format!("hashing {}", path.display()))?;
        self.hashes
            .lock()
            .unwrap()
            .insert(path.to_path_buf(), h.clone());
        Ok(h)
    }

    /// One hash over many files' contents (in order) and their names
    /// ([`spl_core::images::digest`]).
    pub fn files_sha(&self, paths: &[PathBuf]) -> Result<String> {
        spl_core::images::digest(paths, |p| self.file_sha(p))
    }

    /// The stage named `name` whose outputs depend on `fingerprint`.
    pub fn stage(&self, name: &str, fingerprint: Value) -> Stage {
        let canon = serde_json::to_string(&fingerprint).unwrap_or_default();
        let key = sha256_hex(format!("{name}\n{canon}").as_bytes())[..16].to_string();
        Stage {
            name: name.to_string(),
            dir: self.root.join(format!("{name}-{key}")),
            key,
            fingerprint,
        }
    }

    /// Elapsed time of the run as `mm:ss`.
    pub fn clock(&self) -> String {
        let s = self.start.elapsed().as_secs();
        format!("{:02}:{:02}", s / 60, s % 60)
    }

    /// A progress line on stderr.
    pub fn say(&self, msg: &str) {
        eprintln!("[{} {}] {msg}", self.command, self.clock());
    }

    /// Runs `body` in the stage's folder unless the stage finished before;
    /// marks it done afterwards.
    pub fn run_stage(&self, stage: &Stage, body: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
        if stage.is_done() {
            let secs = stage.recorded_seconds();
            self.say(&format!(
                "{} cached ({}, took {secs:.1} s when it ran)",
                stage.name, stage.key
            ));
            self.log.lock().unwrap().push(StageRecord {
                name: stage.name.clone(),
                status: "cached",
                seconds: 0.0,
                original_seconds: secs,
            });
            return Ok(());
        }
        std::fs::create_dir_all(&stage.dir)
            .with_context(|| format!("creating {}", stage.dir.display()))?;
        self.say(&format!("{} started ({})", stage.name, stage.key));
        let t = Instant::now();
        body(&stage.dir).with_context(|| {
            format!(
                "stage {} failed (its folder {} is kept; the next run retries it)",
                stage.name,
                stage.dir.display()
            )
        })?;
        let secs = t.elapsed().as_secs_f64();
        let marker = json!({
            "stage": stage.name,
            "key": stage.key,
            "fingerprint": stage.fingerprint,
            "seconds": secs,
            "finished_unix": std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
        });
        let bytes = serde_json::to_vec_pretty(&marker)?;
        spl_core::write_atomic(&stage.dir.join(DONE), |w| w.write_all(&bytes))?;
        self.say(&format!("{} done in {secs:.1} s", stage.name));
        self.log.lock().unwrap().push(StageRecord {
            name: stage.name.clone(),
            status: "ran",
            seconds: secs,
            original_seconds: secs,
        });
        Ok(())
    }
}

/// Runs a command with stdout and stderr going to `log`; on failure the
/// error carries the command and the log's last lines.
pub fn run_logged(cmd: &mut Command, log: &Path) -> Result<()> {
    let file = std::fs::File::create(log).with_context(|| format!("creating {}", log.display()))?;
    let err = file.try_clone()?;
    let shown = format!("{cmd:?}");
    {
        let mut f = &file;
        writeln!(f, "$ {shown}")?;
    }
    let status = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::from(file))
        .stderr(Stdio::from(err))
        .status()
        .with_context(|| format!("cannot start {shown}"))?;
    if !status.success() {
        let text = std::fs::read_to_string(log).unwrap_or_default();
        let tail: Vec<&str> = text.lines().rev().take(15).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        bail!(
            "{shown} failed ({status}); log {}:\n{}",
            log.display(),
            tail.join("\n")
        );
    }
    Ok(())
}

/// Runs independent jobs on `n` worker threads; every job runs even when
/// another fails, and all failures are reported together.
pub fn run_pool<'a>(
    jobs: Vec<Box<dyn FnOnce() -> Result<()> + Send + 'a>>,
    n: usize,
) -> Result<()> {
    let queue = Mutex::new(jobs.into_iter().collect::<std::collections::VecDeque<_>>());
    let errors = Mutex::new(Vec::<anyhow::Error>::new());
    std::thread::scope(|s| {
        for _ in 0..n.max(1) {
            s.spawn(|| loop {
                let job = queue.lock().unwrap().pop_front();
                let Some(job) = job else { break };
                if let Err(e) = job() {
                    eprintln!("error: {e:#}");
                    errors.lock().unwrap().push(e);
                }
            });
        }
    });
    let errors = errors.into_inner().unwrap();
    if let Some(first) = errors.into_iter().next() {
        return Err(first.context("a stage failed (see the errors above)"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stage_key_changes_with_fingerprint_and_not_otherwise() {
        let ws = StageCache::new(PathBuf::from("/nonexistent"), PathBuf::from("/tmp/c"));
        let a = ws.stage("train", json!({"epochs": 200}));
        let b = ws.stage("train", json!({"epochs": 200}));
        let c = ws.stage("train", json!({"epochs": 100}));
        assert_eq!(a.key, b.key);
        assert_ne!(a.key, c.key);
        assert!(a.dir.ends_with(format!("train-{}", a.key)));
    }

    #[test]
    fn finished_stage_is_not_run_again() {
        let tmp = tempfile::tempdir().unwrap();
        let ws = StageCache::new(PathBuf::from("/nonexistent"), tmp.path().to_path_buf());
        let st = ws.stage("x", json!({"a": 1}));
        let mut runs = 0;
        ws.run_stage(&st, |_| {
            runs += 1;
            Ok(())
        })
        .unwrap();
        ws.run_stage(&st, |_| {
            runs += 1;
            Ok(())
        })
        .unwrap();
        assert_eq!(runs, 1);
        assert!(st.is_done());
    }

    #[test]
    fn failed_stage_is_not_marked_done() {
        let tmp = tempfile::tempdir().unwrap();
        let ws = StageCache::new(PathBuf::from("/nonexistent"), tmp.path().to_path_buf());
        let st = ws.stage("x", json!({}));
        assert!(ws.run_stage(&st, |_| bail!("boom")).is_err());
        assert!(!st.is_done());
    }

    #[test]
    fn missing_tool_error_says_how_to_build_it() {
        let ws = StageCache::new(PathBuf::from("/nonexistent"), PathBuf::from("/tmp/c"));
        let e = ws.tool("spl-train").unwrap_err().to_string();
        assert!(e.contains("cargo build --release -p spl-model"), "{e}");
    }
}
