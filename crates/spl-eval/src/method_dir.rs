//! A method's output folder, read as one run.
//!
//! A folder that `spl-match`, `spl-localize` or SPL's stages write holds
//! `scores.npy` and/or `matches.csv` and `run.json`, swapped in together
//! ([`spl_core::staging`]). Its `run.json` names the run (`"run_id"`) and
//! the SHA-256 of each of its other files (`"run_files"`). [`read`] reads
//! each file once, checks those bytes against `run.json` and parses the same
//! bytes, so a folder replaced while it is read cannot slip a file of the
//! other run between the check and the parse: a file that does not match is
//! refused, named, and a folder replaced mid-read is read again (up to three
//! times). A `run.json` without the digests (a run written before runs
//! recorded them) is read as before, with a note that its files could not be
//! checked.

use crate::error::Result;
use crate::report::InputFile;
use spl_core::staging::RunManifest;
use spl_core::{Matches, RunFrames, ScoreMatrix};
use std::path::{Path, PathBuf};

/// The files of a method folder that are read.
const SCORES: &str = "scores.npy";
const MATCHES: &str = "matches.csv";
const RUN: &str = "run.json";

/// What [`read`] found in a method folder.
#[derive(Debug)]
pub struct MethodFolder {
    pub scores: Option<ScoreMatrix>,
    pub matches: Option<Matches>,
    /// The original frames of the rows (`run.json`'s `"frames"`; rows are
    /// frames without it).
    pub frames: RunFrames,
    /// The files read, with the digests of the bytes that were parsed.
    pub inputs: Vec<InputFile>,
    /// The run's id, when `run.json` records one.
    pub run_id: Option<String>,
    /// Why the folder's files could not be checked to be one run's, if so.
    pub note: Option<String>,
}

/// A file's bytes, or `None` when it is absent.
fn read_opt(path: &Path) -> Result<Option<Vec<u8>>> {
    match std::fs::read(path) {
        Ok(b) => Ok(Some(b)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(spl_core::Error::io(path, e).into()),
    }
}

/// The bytes of the three files, and `run.json` parsed.
struct Snapshot {
    run: Option<(Vec<u8>, serde_json::Value)>,
    scores: Option<Vec<u8>>,
    matches: Option<Vec<u8>>,
}

fn snapshot(dir: &Path) -> Result<Snapshot> {
    let run_path = dir.join(RUN);
    let run = match read_opt(&run_path)? {
        Some(b) => {
            let v: serde_json::Value =
                serde_json::from_slice(&b).map_err(|e| crate::error::Error::Parse {
                    path: run_path.clone(),
                    line: e.line(),
                    reason: format!("not JSON: {e}"),
                })?;
            Some((b, v))
        }
        None => None,
    };
    Ok(Snapshot {
        run,
        scores: read_opt(&dir.join(SCORES))?,
        matches: read_opt(&dir.join(MATCHES))?,
    })
}

/// Checks every file of `s` against its `run.json`'s manifest; `Ok(None)`
/// when there is no manifest to check against.
fn check(dir: &Path, s: &Snapshot) -> Result<Option<RunManifest>> {
    let Some((_, json)) = &s.run else {
        return Ok(None);
    };
    let Some(m) = RunManifest::from_run_json(&dir.join(RUN), json)? else {
        return Ok(None);
    };
    for (name, bytes) in [(SCORES, &s.scores), (MATCHES, &s.matches)] {
        match bytes {
            Some(b) => m.check(dir, name, b)?,
            None if m.files.contains_key(name) => {
                return Err(spl_core::Error::MixedRun {
                    path: dir.join(name),
                    reason: format!(
                        "run.json (run {}) lists this file, but the folder lacks it: the \
                         run is incomplete or was replaced",
                        m.run_id
                    ),
                }
                .into())
            }
            None => {}
        }
    }
    Ok(Some(m))
}

/// Reads the method folder `dir` as one run. See the module docs.
pub fn read(label: &str, dir: &Path) -> Result<MethodFolder> {
    let mut attempt = 0;
    let (snap, manifest) = loop {
        let snap = snapshot(dir)?;
        match check(dir, &snap) {
            Ok(m) => break (snap, m),
            Err(e) => {
                // Read again when `run.json` changed meanwhile: the folder
                // was replaced by a new run while it was read.
                attempt += 1;
                let now = read_opt(&dir.join(RUN))?;
                let replaced = now.as_deref() != snap.run.as_ref().map(|r| r.0.as_slice());
                if !replaced || attempt >= 3 {
                    return Err(e);
                }
            }
        }
    };
    if snap.scores.is_none() && snap.matches.is_none() {
        return Err(crate::error::Error::Empty(format!(
            "--method {label}={}: holds neither scores.npy nor matches.csv",
            dir.display()
        )));
    }
    let mut inputs = Vec::new();
    let mut frames = RunFrames::default();
    let mut note = None;
    let run_path = dir.join(RUN);
    match &snap.run {
        Some((bytes, json)) => {
            inputs.push(InputFile::of_bytes(label, "run", &run_path, bytes));
            frames = RunFrames::from_run_json(json)?;
            if manifest.is_none() {
                note = Some(format!(
                    "{label}: {} records no run id or file digests (a run written before \
                     spl recorded them), so its files could not be checked to be one run's",
                    run_path.display()
                ));
            }
        }
        None => {
            note = Some(format!(
                "{label}: {} has no run.json, so its files could not be checked to be one run's",
                dir.display()
            ));
        }
    }
    let path = |name: &str| -> PathBuf { dir.join(name) };
    let scores = match &snap.scores {
        Some(b) => {
            inputs.push(InputFile::of_bytes(label, "scores", &path(SCORES), b));
            Some(ScoreMatrix::parse_npy(&path(SCORES), b)?)
        }
        None => None,
    };
    let matches = match &snap.matches {
        Some(b) => {
            inputs.push(InputFile::of_bytes(label, "matches", &path(MATCHES), b));
            let text = std::str::from_utf8(b).map_err(|e| spl_core::Error::Csv {
                path: path(MATCHES),
                line: 1 + b[..e.valid_up_to()].iter().filter(|&&c| c == b'\n').count(),
                reason: "not UTF-8 text".into(),
            })?;
            Some(Matches::parse_csv(&path(MATCHES), text)?)
        }
        None => None,
    };
    Ok(MethodFolder {
        scores,
        matches,
        frames,
        inputs,
        run_id: manifest.map(|m| m.run_id),
        note,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use spl_core::staging::RunOutput;
    use spl_core::Match;

    /// A run folder as the tools write it: `scores` (one row of 3 queries)
    /// and its matches, with the manifest.
    fn write_run(out: &Path, scores: [f32; 3]) -> String {
        let mut run = RunOutput::begin(out, &[SCORES, MATCHES, RUN], true).unwrap();
        let s = ScoreMatrix::new(ndarray::Array2::from_shape_vec((1, 3), scores.to_vec()).unwrap());
        s.write_npy(&run.path(SCORES)).unwrap();
        run.add(SCORES).unwrap();
        s.best_matches().write_csv(&run.path(MATCHES)).unwrap();
        run.add(MATCHES).unwrap();
        run.write_run_json(RUN, &serde_json::json!({"method": "t"}))
            .unwrap();
        let id = run.run_id().to_string();
        run.commit().unwrap();
        id
    }

    #[test]
    fn a_folder_of_one_run_is_read_with_its_id() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("m");
        let id = write_run(&out, [0.5, 0.25, 1.0]);
        let f = read("M", &out).unwrap();
        assert_eq!(f.run_id.as_deref(), Some(id.as_str()));
        assert!(f.note.is_none());
        assert_eq!(f.scores.unwrap().scores[[0, 2]], 1.0);
        assert_eq!(
            f.matches.unwrap().best[1],
            Some(Match {
                reference: 0,
                score: 0.25
            })
        );
        assert_eq!(f.inputs.len(), 3);
    }

    #[test]
    fn a_folder_mixing_two_runs_is_refused_naming_the_file() {
        let tmp = tempfile::tempdir().unwrap();
        let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
        write_run(&a, [0.5, 0.25, 1.0]);
        let id_b = write_run(&b, [0.1, 0.2, 0.3]);
        // One run's scores with the other's matches and run.json.
        std::fs::copy(a.join(SCORES), b.join(SCORES)).unwrap();
        let err = read("B", &b).unwrap_err().to_string();
        assert!(
            err.contains(&b.join(SCORES).display().to_string())
                && err.contains(&id_b)
                && err.contains("two runs"),
            "{err}"
        );
        // A listed file that is missing is named too.
        std::fs::remove_file(b.join(SCORES)).unwrap();
        let err = read("B", &b).unwrap_err().to_string();
        assert!(err.contains("scores.npy") && err.contains("lacks"), "{err}");
    }

    #[test]
    fn an_older_folder_without_digests_is_read_with_a_note() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("old");
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join(MATCHES), "query,reference,score\n0,0,0.5\n").unwrap();
        std::fs::write(out.join(RUN), "{\"method\": \"pairwise\"}\n").unwrap();
        let f = read("Old", &out).unwrap();
        assert!(f.scores.is_none() && f.matches.unwrap().len() == 1);
        assert!(f.note.unwrap().contains("could not be checked"));
        std::fs::remove_file(out.join(RUN)).unwrap();
        assert!(read("Old", &out)
            .unwrap()
            .note
            .unwrap()
            .contains("no run.json"));
    }
}
