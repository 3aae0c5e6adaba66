//! Reports: provenance, JSON and CSV of an [`Evaluation`] (its Markdown,
//! `report.md`, is rendered in `markdown.rs`), and writing a set of output
//! files atomically without overwriting.

use crate::error::{Error, Result};
use crate::evaluate::Evaluation;
use crate::ground_truth::Tolerance;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One input file, named by path and content hash.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputFile {
    /// The method it belongs to (empty for ground-truth files).
    pub method: String,
    /// `scores`, `matches`, `reference-positions`, `query-map`, …
    pub role: String,
    pub path: String,
    pub sha256: String,
    pub bytes: u64,
}

impl InputFile {
    /// Hashes `path` (SHA-256) for the report.
    pub fn hash(method: &str, role: &str, path: &Path) -> Result<Self> {
        let bytes = std::fs::metadata(path)
            .map_err(|e| spl_core::Error::io(path, e))?
            .len();
        Ok(InputFile {
            method: method.into(),
            role: role.into(),
            path: path.display().to_string(),
            sha256: spl_core::sha256_file(path)?,
            bytes,
        })
    }

    /// Names `path` by `bytes`, its content as read (no second read).
    pub fn of_bytes(method: &str, role: &str, path: &Path, bytes: &[u8]) -> Self {
        InputFile {
            method: method.into(),
            role: role.into(),
            path: path.display().to_string(),
            sha256: spl_core::staging::sha256_hex(bytes),
            bytes: bytes.len() as u64,
        }
    }
}

/// What experiment the inputs come from (free text given by the caller).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Experiment {
    /// Dataset key, e.g. `gardens_point`, `nordland`, `oxford_robotcar`, `st_lucia`.
    pub dataset: Option<String>,
    /// Reference traversal, e.g. `day_left`, `summer`.
    pub reference: Option<String>,
    /// Query traversal, e.g. `night_right`, `winter`.
    pub query: Option<String>,
    /// Temporal window of the sequence methods.
    pub tw: Option<usize>,
    /// Which front-end weights produced the descriptors.
    pub weights: Option<String>,
    pub notes: Vec<String>,
}

/// Who made a report, from what, how.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Provenance {
    pub tool: String,
    pub version: String,
    pub git_commit: String,
    pub rustc: String,
    /// The command line, one argument per entry.
    pub command: Vec<String>,
    /// Seconds since the Unix epoch when the report was made.
    pub created_unix: u64,
    pub inputs: Vec<InputFile>,
    pub experiment: Experiment,
}

impl Provenance {
    /// Provenance of this build of `spl-eval` for `command` and `inputs`.
    pub fn new(command: Vec<String>, inputs: Vec<InputFile>, experiment: Experiment) -> Self {
        Provenance {
            tool: "spl-eval".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            git_commit: env!("SPL_EVAL_GIT").into(),
            rustc: env!("SPL_EVAL_RUSTC").into(),
            command,
            created_unix: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
            inputs,
            experiment,
        }
    }

    /// `spl-eval 0.1.0 (git …, rustc …)`.
    pub fn tool_line(&self) -> String {
        format!(
            "{} {} (git {}, {})",
            self.tool, self.version, self.git_commit, self.rustc
        )
    }
}

/// An evaluation with its provenance: the content of `metrics.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub provenance: Provenance,
    pub evaluation: Evaluation,
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

impl Report {
    /// Reads a `metrics.json` written by [`Report::to_json`].
    pub fn read_json(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| spl_core::Error::io(path, e))?;
        serde_json::from_str(&text).map_err(|e| Error::Parse {
            path: path.into(),
            line: e.line(),
            reason: e.to_string(),
        })
    }

    /// Pretty JSON of the whole report.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a report always serialises") + "\n"
    }

    /// `# key: value` lines naming convention, inputs and settings, for CSV heads.
    pub fn comment_header(&self) -> String {
        let ev = &self.evaluation;
        let p = &self.provenance;
        let mut s = String::new();
        let _ = writeln!(s, "# {}", p.tool_line());
        let _ = writeln!(s, "# convention: {}", ev.convention);
        let _ = writeln!(s, "# ground truth: {}", self.ground_truth_line());
        let _ = writeln!(s, "# queries: {}", ev.queries.describe());
        let _ = writeln!(s, "# experiment: {}", self.experiment_line());
        for i in &p.inputs {
            let _ = writeln!(
                s,
                "# input: {} {} {} sha256:{}",
                i.method, i.role, i.path, i.sha256
            );
        }
        s
    }

    /// One line describing the ground truth.
    pub fn ground_truth_line(&self) -> String {
        let g = &self.evaluation.ground_truth;
        match &g.skipped_frames {
            None => format!(
                "{}, {}, tolerance {} ({} reference × {} query frames)",
                g.kind, g.detail, g.tolerance, g.n_reference, g.n_query
            ),
            Some(sk) => format!(
                "{}, {}, tolerance {} ({} reference × {} query rows; frames skipped at \
                 extraction: {}; ground truth by original frame)",
                g.kind,
                g.detail,
                g.tolerance,
                g.n_reference,
                g.n_query,
                sk.describe()
            ),
        }
    }

    /// One line describing the experiment: the parts given (dataset,
    /// traversals, TW, weights), or how to name them when none was.
    pub fn experiment_line(&self) -> String {
        let e = &self.provenance.experiment;
        let mut parts = Vec::new();
        if let Some(d) = &e.dataset {
            parts.push(format!("dataset {d}"));
        }
        match (&e.reference, &e.query) {
            (None, None) => {}
            (r, q) => parts.push(format!(
                "{} → {}",
                r.as_deref().unwrap_or("(reference not named)"),
                q.as_deref().unwrap_or("(query not named)")
            )),
        }
        if let Some(t) = e.tw {
            parts.push(format!("TW {t}"));
        }
        if let Some(w) = &e.weights {
            parts.push(format!("weights {w}"));
        }
        if parts.is_empty() {
            "not named (--dataset, --reference, --query, --tw and --weights label it)".into()
        } else {
            parts.join(", ")
        }
    }

    /// Every scalar metric, long format:
    /// `method,metric,tolerance,unit,k,value,convention`.
    pub fn metrics_csv(&self) -> String {
        let ev = &self.evaluation;
        let conv = csv_field(&ev.convention);
        let mut s = self.comment_header();
        s.push_str("method,metric,tolerance,unit,k,value,convention\n");
        let tol = ev.ground_truth.tolerance;
        for m in &ev.methods {
            let l = csv_field(&m.label);
            let mut row = |metric: &str, t: Tolerance, k: Option<usize>, v: f64| {
                let k = k.map(|k| k.to_string()).unwrap_or_default();
                let _ = writeln!(s, "{l},{metric},{},{},{k},{v},{conv}", t.value(), t.unit());
            };
            row("auc", tol, None, m.auc);
            row(
                "recall_at_100_precision",
                tol,
                None,
                m.recall_at_100_precision,
            );
            row("recall_at_1_best_match", tol, None, m.recall_at_1);
            for &(k, v) in m.recall_at_k.iter().flatten() {
                row("recall_at_k", tol, Some(k), v);
            }
            for p in &m.table {
                row("table_auc", p.tolerance, None, p.auc);
                row(
                    "table_recall_at_100_precision",
                    p.tolerance,
                    None,
                    p.recall_at_100_precision,
                );
            }
            for p in &m.sweep {
                row("sweep_auc", p.tolerance, None, p.auc);
                row(
                    "sweep_recall_at_100_precision",
                    p.tolerance,
                    None,
                    p.recall_at_100_precision,
                );
            }
            for &(t, v) in &m.delta {
                row("delta_recall_at_1", t, None, v);
            }
        }
        s
    }

    /// Every PR point: `method,threshold,tp,fp,recall,precision,convention`
    /// (the start point has an empty threshold).
    pub fn pr_csv(&self) -> String {
        let ev = &self.evaluation;
        let conv = csv_field(&ev.convention);
        let mut s = self.comment_header();
        s.push_str("method,threshold,tp,fp,recall,precision,convention\n");
        for m in &ev.methods {
            let l = csv_field(&m.label);
            for p in &m.pr.points {
                let t = p.threshold.map(|t| t.to_string()).unwrap_or_default();
                let _ = writeln!(
                    s,
                    "{l},{t},{},{},{},{},{conv}",
                    p.tp, p.fp, p.recall, p.precision
                );
            }
        }
        s
    }
}

/// A set of output files, checked before any is written.
#[derive(Debug, Default)]
pub struct Outputs {
    files: Vec<(PathBuf, Vec<u8>)>,
}

impl Outputs {
    /// Adds a file's full content.
    pub fn add(&mut self, path: PathBuf, bytes: impl Into<Vec<u8>>) {
        self.files.push((path, bytes.into()));
    }

    /// The paths to be written.
    pub fn paths(&self) -> impl Iterator<Item = &Path> {
        self.files.iter().map(|f| f.0.as_path())
    }

    /// Writes every file atomically. Without `force`, refuses (before writing
    /// anything) when any target exists.
    pub fn write(&self, force: bool) -> Result<()> {
        if !force {
            let existing: Vec<String> = self
                .files
                .iter()
                .filter(|f| f.0.exists())
                .map(|f| f.0.display().to_string())
                .collect();
            if !existing.is_empty() {
                return Err(Error::param(
                    "output",
                    existing.join(", "),
                    "already exists; pass --force to overwrite",
                ));
            }
        }
        for (path, bytes) in &self.files {
            spl_core::write_atomic(path, |w| w.write_all(bytes))?;
        }
        Ok(())
    }

    /// Writes every file as one run of the folder `out`
    /// ([`spl_core::staging::RunOutput`]): the folder is claimed (a second
    /// run on it fails at once, naming this one's pid), the files are
    /// written beside it and swapped in together, and none of `run_files`
    /// (every name the tool may write there) of an older run is kept beside
    /// them. `manifest_in`, one of the files and a JSON object, gets the
    /// run's id and the other files' digests. Without `force`, refuses
    /// (before writing anything) when any of the files exists. Every file
    /// must lie directly in `out`.
    pub fn write_run(
        &self,
        out: &Path,
        run_files: &[&str],
        manifest_in: &str,
        force: bool,
    ) -> Result<()> {
        let mut names: Vec<&str> = run_files.to_vec();
        for (path, _) in &self.files {
            let name = path
                .strip_prefix(out)
                .ok()
                .and_then(|p| p.to_str())
                .filter(|n| !n.is_empty() && !n.contains(std::path::MAIN_SEPARATOR))
                .ok_or_else(|| {
                    Error::param(
                        "output",
                        path.display(),
                        format!("not a file of {}", out.display()),
                    )
                })?;
            if !names.contains(&name) {
                names.push(name);
            }
        }
        let mut run = match spl_core::staging::RunOutput::begin(out, &names, force) {
            Err(spl_core::Error::Exists { .. }) => {
                let existing: Vec<String> = names
                    .iter()
                    .map(|n| out.join(n))
                    .filter(|p| p.exists())
                    .map(|p| p.display().to_string())
                    .collect();
                return Err(Error::param(
                    "output",
                    existing.join(", "),
                    "already exists; pass --force to overwrite",
                ));
            }
            r => r?,
        };
        let mut manifest = None;
        for (path, bytes) in &self.files {
            let name = path
                .file_name()
                .and_then(|n| n.to_str())
                .expect("checked above");
            if name == manifest_in {
                manifest = Some(bytes);
                continue;
            }
            run.write(name, bytes)?;
        }
        if let Some(bytes) = manifest {
            let text = std::str::from_utf8(bytes)
                .ok()
                .and_then(|t| run.append_manifest(t))
                .ok_or_else(|| Error::param("output", manifest_in, "not a JSON object"))?;
            run.write(manifest_in, text.as_bytes())?;
        }
        run.commit()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_to_overwrite_without_force() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.txt");
        let b = dir.path().join("b.txt");
        std::fs::write(&b, "old").unwrap();
        let mut o = Outputs::default();
        o.add(a.clone(), "new a");
        o.add(b.clone(), "new b");
        let err = o.write(false).unwrap_err().to_string();
        assert!(err.contains("b.txt") && err.contains("--force"), "{err}");
        assert!(!a.exists(), "nothing is written when one target exists");
        o.write(true).unwrap();
        assert_eq!(std::fs::read_to_string(&b).unwrap(), "new b");
    }

    #[test]
    fn csv_fields_with_commas_are_quoted() {
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("x\"y"), "\"x\"\"y\"");
        assert_eq!(
            csv_field("nonstandard(thresholds=a, recall=b)"),
            "\"nonstandard(thresholds=a, recall=b)\""
        );
    }
}
