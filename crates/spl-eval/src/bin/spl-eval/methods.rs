//! The methods of `spl-eval evaluate`: labels and files from `--method`,
//! `--scores` and `--matches`, each file read once, hashed and parsed from
//! the same bytes.

use crate::args::EvaluateArgs;
use anyhow::{bail, Context, Result};
use spl_core::{Matches, RunFrames, ScoreMatrix};
use spl_eval::{InputFile, MethodInput};
use std::path::{Path, PathBuf};

fn split_label(s: &str, flag: &str) -> Result<(String, PathBuf)> {
    match s.split_once('=') {
        Some((l, p)) if !l.trim().is_empty() && !p.is_empty() => Ok((l.trim().into(), p.into())),
        _ => bail!("{flag} {s:?}: expected LABEL=PATH"),
    }
}

/// A method's label and files: a folder (`--method`, read as one run by
/// [`spl_eval::method_dir::read`]) or files given one by one.
#[derive(Default)]
struct MethodFiles {
    label: String,
    dir: Option<PathBuf>,
    scores: Option<PathBuf>,
    matches: Option<PathBuf>,
}

/// Per label, in order of first appearance.
///
/// A label names one method: `--scores L=…` and `--matches L=…` may give its
/// two files, but a label given twice for the same thing (two `--method L=…`,
/// or `--method L=…` and then `--scores L=…`) is an error naming both paths,
/// never one silently replacing the other.
fn method_files(a: &EvaluateArgs) -> Result<Vec<MethodFiles>> {
    let mut out: Vec<MethodFiles> = Vec::new();
    // Where each label came from, for the error: (label, flag, path).
    let mut given: Vec<(String, &'static str, PathBuf)> = Vec::new();
    let mut claim = |label: &str, flag: &'static str, path: &Path| -> Result<()> {
        // `--method` claims both files; `--scores` and `--matches` one each.
        let clashes = |f: &str| f == "--method" || flag == "--method" || f == flag;
        if let Some((_, f, p)) = given.iter().find(|(l, f, _)| l == label && clashes(f)) {
            bail!(
                "method label {label:?} given twice: {f} {label}={} and {flag} {label}={}; \
                 each method needs its own label",
                p.display(),
                path.display()
            );
        }
        given.push((label.into(), flag, path.into()));
        Ok(())
    };
    fn slot<'a>(out: &'a mut Vec<MethodFiles>, label: &str) -> &'a mut MethodFiles {
        if let Some(i) = out.iter().position(|m| m.label == label) {
            &mut out[i]
        } else {
            out.push(MethodFiles {
                label: label.into(),
                ..Default::default()
            });
            out.last_mut().unwrap()
        }
    }
    for s in &a.methods {
        let (label, dir) = split_label(s, "--method")?;
        claim(&label, "--method", &dir)?;
        if !dir.is_dir() {
            bail!("--method {label}={}: not a folder", dir.display());
        }
        slot(&mut out, &label).dir = Some(dir);
    }
    for s in &a.scores {
        let (label, p) = split_label(s, "--scores")?;
        claim(&label, "--scores", &p)?;
        slot(&mut out, &label).scores = Some(p);
    }
    for s in &a.matches {
        let (label, p) = split_label(s, "--matches")?;
        claim(&label, "--matches", &p)?;
        slot(&mut out, &label).matches = Some(p);
    }
    if out.is_empty() {
        bail!(
            "no method given: use --method LABEL=DIR, --scores LABEL=FILE or --matches LABEL=FILE"
        );
    }
    Ok(out)
}

/// The methods' inputs, read once each: the methods, every input file's
/// digest, and the notes on method folders whose files could not be checked
/// to be one run's.
pub(crate) struct Loaded {
    pub(crate) methods: Vec<MethodInput>,
    pub(crate) inputs: Vec<InputFile>,
    pub(crate) folder_notes: Vec<String>,
}

/// Reads every method `--method`, `--scores` and `--matches` name.
pub(crate) fn load(a: &EvaluateArgs) -> Result<Loaded> {
    let mut inputs = Vec::new();
    let mut methods = Vec::new();
    // Notes on method folders whose files could not be checked to be one run's.
    let mut folder_notes = Vec::new();
    for f in method_files(a)? {
        let (label, sp, mp) = (&f.label, &f.scores, &f.matches);
        if let Some(dir) = &f.dir {
            // Each file read once, checked against run.json's digests and
            // parsed from the same bytes; a folder mixing two runs is refused.
            let folder = spl_eval::method_dir::read(label, dir)
                .with_context(|| format!("--method {label}={}", dir.display()))?;
            inputs.extend(folder.inputs);
            // Printed with the summary and kept in the report's notes.
            folder_notes.extend(folder.note);
            methods.push(
                MethodInput::new(label, folder.scores, folder.matches)?.with_frames(folder.frames),
            );
            continue;
        }
        // Files given one by one: read once, hashed and parsed from the same bytes.
        let mut read = |p: &Path, role: &str| -> Result<Vec<u8>> {
            let b = std::fs::read(p)
                .with_context(|| format!("{label}: reading {role} {}", p.display()))?;
            inputs.push(InputFile::of_bytes(label, role, p, &b));
            Ok(b)
        };
        let scores = match &sp {
            Some(p) => {
                let b = read(p, "scores")?;
                Some(
                    ScoreMatrix::parse_npy(p, &b)
                        .with_context(|| format!("{label}: reading scores {}", p.display()))?,
                )
            }
            None => None,
        };
        let matches = match &mp {
            Some(p) => {
                let b = read(p, "matches")?;
                let text = String::from_utf8(b)
                    .with_context(|| format!("{label}: {} is not UTF-8 text", p.display()))?;
                Some(
                    Matches::parse_csv(p, &text)
                        .with_context(|| format!("{label}: reading matches {}", p.display()))?,
                )
            }
            None => None,
        };
        // Without a run.json, rows are frames.
        methods.push(MethodInput::new(label, scores, matches)?.with_frames(RunFrames::default()));
    }
    Ok(Loaded {
        methods,
        inputs,
        folder_notes,
    })
}
