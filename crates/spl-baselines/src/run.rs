//! One matching run, as the `spl-match` binary performs it: validate
//! everything, load the inputs, match, write `scores.npy`, `matches.csv` and
//! `run.json` into an output folder.
//!
//! The binary only parses arguments into a [`RunConfig`]; everything else is
//! here, where tests reach it. The outputs are one unit
//! ([`spl_core::staging::RunOutput`]): the run claims the output folder
//! before any work (a second run on the same folder fails at once, naming
//! the first one's pid), writes its three files into a staging folder beside
//! it and swaps that in whole when all three are written, so the folder
//! always holds one complete run. Existing outputs are never replaced unless
//! `force` is set. `run.json` records the run's id and the SHA-256 of
//! `scores.npy` and `matches.csv` (`"run_id"`, `"run_files"`), by which
//! `spl-eval` refuses a folder that mixes two runs. The claim and the check
//! for existing outputs, like every parameter check, happen before any work.
//!
//! Frames and rows: matching runs over descriptor *rows*. When `spl-extract
//! --skip-bad` left unreadable images out, row `r` is not frame `r` of the
//! traversal; the descriptor file's sidecar then lists each row's original
//! frame ([`spl_core::read_row_frames`]) and `run.json` carries both sides'
//! lists under `"frames"` ([`spl_core::RunFrames`]), so that `spl-eval` judges
//! row `r` as the frame it shows. The methods themselves still see the rows
//! one after another (a sequence method steps over a skipped frame as if it
//! were not there). An image folder goes through the pixel front-end, which
//! stops at the first unreadable image, so its rows are always its frames; a
//! precomputed matrix says nothing of frames, and its `run.json` records
//! `null` on both sides (rows are taken as frames).

use crate::difference::{Precomputed, Progress};
use crate::error::{Error, Result};
use crate::pixel::PixelParams;
use crate::{
    Able, AbleParams, DeltaDescriptors, DeltaParams, Hmm, HmmParams, Opr, OprParams, Pairwise,
    PairwiseParams, SeqSlam, SeqSlamParams,
};
use crate::{Fusion, FusionParams};
use crate::{Ism, IsmParams};
use crate::{Mcn, McnParams};
use crate::{Vpr, VprParams};
use ndarray::Array2;
use serde::{Deserialize, Serialize};
use serde_json::json;
use sha2::{Digest, Sha256};
use spl_core::{MatchOutput, Matcher, RunFrames};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The output files of a run, inside the output folder.
pub const OUTPUTS: [&str; 3] = ["scores.npy", "matches.csv", "run.json"];

/// A method with its (not yet validated) parameters.
#[derive(Debug, Clone)]
pub enum MethodSpec {
    Pairwise(PairwiseParams),
    SeqSlam(SeqSlamParams),
    Delta(DeltaParams),
    Hmm(HmmParams),
    Able(AbleParams),
    Opr(OprParams),
    Ism(IsmParams),
    Mcn(McnParams),
    Vpr(VprParams),
    /// The fusion filter, with the positions files of both traversals
    /// (one row per frame) when it is to read positions.
    Fusion {
        params: FusionParams,
        positions: Option<(PathBuf, PathBuf)>,
    },
}

/// What a precomputed matrix holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum MatrixKind {
    /// Smaller = more alike (distances, OpenSeqSLAM's `D`).
    Difference,
    /// Higher = more alike (cosine similarities, scores).
    Similarity,
}

/// Where the frames come from.
#[derive(Debug, Clone)]
pub enum MatchInputs {
    /// Two traversals, each a descriptor `.npy` `[frames × dim]` or a folder of
    /// images (pixel front-end).
    Traversals { reference: PathBuf, query: PathBuf },
    /// A precomputed `[reference × query]` matrix `.npy`.
    Matrix { path: PathBuf, kind: MatrixKind },
}

/// Everything one run needs.
#[derive(Debug, Clone)]
pub struct RunConfig {
    pub method: MethodSpec,
    pub inputs: MatchInputs,
    pub pixel: PixelParams,
    pub out: PathBuf,
    pub force: bool,
    /// The command line, recorded in `run.json`.
    pub command: Vec<String>,
    /// The run record (`spl_core::record`) to write into `run.json` as
    /// `"record"`, completed with the worker threads and the validated
    /// parameters; `None` writes none.
    pub record: Option<spl_core::record::RunRecord>,
    pub progress: Option<Progress>,
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct RunSummary {
    pub method: String,
    pub n_reference: usize,
    pub n_query: usize,
    pub matched: usize,
    pub match_seconds: f64,
    pub out: PathBuf,
    /// The original frames of the rows, as written into `run.json`.
    pub frames: RunFrames,
    /// The run's id (`run.json`'s `"run_id"`).
    pub run_id: String,
}

enum Validated {
    Pairwise(Pairwise),
    SeqSlam(SeqSlam),
    Delta(DeltaDescriptors),
    Hmm(Hmm),
    Able(Able),
    Opr(Opr),
    Ism(Ism),
    Mcn(Mcn),
    Vpr(Vpr),
    Fusion(Box<Fusion>),
}

impl Validated {
    fn matcher(&self) -> &dyn Matcher {
        match self {
            Validated::Pairwise(m) => m,
            Validated::SeqSlam(m) => m,
            Validated::Delta(m) => m,
            Validated::Hmm(m) => m,
            Validated::Able(m) => m,
            Validated::Opr(m) => m,
            Validated::Ism(m) => m,
            Validated::Mcn(m) => m,
            Validated::Vpr(m) => m,
            Validated::Fusion(m) => m.as_ref(),
        }
    }
}

impl MethodSpec {
    fn check(&self, progress: Option<Progress>) -> spl_core::Result<Validated> {
        macro_rules! with_progress {
            ($m:expr) => {
                match progress {
                    Some(p) => $m.with_progress(p),
                    None => $m,
                }
            };
        }
        Ok(match self {
            MethodSpec::Pairwise(p) => Validated::Pairwise(with_progress!(p.check()?)),
            MethodSpec::SeqSlam(p) => Validated::SeqSlam(with_progress!(p.check()?)),
            MethodSpec::Delta(p) => Validated::Delta(with_progress!(p.check()?)),
            MethodSpec::Hmm(p) => Validated::Hmm(with_progress!(p.check()?)),
            MethodSpec::Able(p) => Validated::Able(with_progress!(p.check()?)),
            // The lazy search is sequential and quick; it reports no progress.
            MethodSpec::Opr(p) => Validated::Opr(p.check()?),
            // One dynamic programme over the matrix (about 1 s at 3,576 × 3,576); no progress.
            MethodSpec::Ism(p) => Validated::Ism(p.check()?),
            MethodSpec::Mcn(p) => Validated::Mcn(with_progress!(p.check()?)),
            // A lazy search like OPR's (hashing when lost); no progress.
            MethodSpec::Vpr(p) => Validated::Vpr(p.check()?),
            // A filter over the frames; about 1 ms a frame, no progress.
            MethodSpec::Fusion { params, .. } => Validated::Fusion(Box::new(params.check()?)),
        })
    }
}

/// A loaded traversal and what `run.json` records about it.
struct Loaded {
    data: Array2<f32>,
    record: serde_json::Value,
    /// Original frame of each row; `None` when every row is its own frame.
    frames: Option<Vec<usize>>,
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Loads a traversal: a folder goes through the pixel front-end, a file is a
/// descriptor `.npy`.
fn load_traversal(path: &Path, pixel: &crate::PixelFrontEnd) -> Result<Loaded> {
    if path.is_dir() {
        let t = pixel.load_folder(path)?;
        // The folder's digest: sha256 of `sha256sum`-style lines, in frame order.
        let mut manifest = String::new();
        for f in &t.files {
            let name = f
                .file_name()
                .map(|n| n.to_string_lossy())
                .unwrap_or_default();
            manifest.push_str(&format!("{}  {}\n", spl_core::sha256_file(f)?, name));
        }
        let first = t
            .files
            .first()
            .and_then(|f| f.file_name())
            .map(|n| n.to_string_lossy().into_owned());
        let last = t
            .files
            .last()
            .and_then(|f| f.file_name())
            .map(|n| n.to_string_lossy().into_owned());
        Ok(Loaded {
            record: json!({
                "path": path,
                "kind": "images",
                "frames": t.files.len(),
                "first": first,
                "last": last,
                "image_size": [t.size.0, t.size.1],
                "sha256_of_file_list": sha256_hex(manifest.as_bytes()),
            }),
            data: t.pixels,
            // `load_folder` fails on an unreadable image: nothing is left out.
            frames: None,
        })
    } else {
        let data = spl_core::npy::read_f32_2d(path)?;
        let frames = spl_core::read_row_frames(path, data.nrows())?;
        let mut record = json!({
            "path": path,
            "kind": "descriptors",
            "shape": data.shape(),
            "sha256": spl_core::sha256_file(path)?,
        });
        let sidecar = spl_core::frames::sidecar_path(path);
        if sidecar.is_file() {
            record["sidecar"] = json!({
                "path": sidecar,
                "sha256": spl_core::sha256_file(&sidecar)?,
            });
        }
        if let Some(f) = &frames {
            let gaps = f.last().map_or(0, |&l| l + 1 - f.len());
            record["frames_skipped_before_last_row"] = json!(gaps);
        }
        Ok(Loaded {
            record,
            data,
            frames,
        })
    }
}

/// Both traversals' positions rows for the fusion filter, when it reads them
/// from files: one positions row per frame, taken for each descriptor row's
/// frame.
fn read_positions(
    m: &MethodSpec,
    r: &Loaded,
    q: &Loaded,
) -> spl_core::Result<Option<(Array2<f64>, Array2<f64>)>> {
    let MethodSpec::Fusion {
        positions: Some((rp, qp)),
        ..
    } = m
    else {
        return Ok(None);
    };
    let rows = |path: &Path, side: &Loaded| -> spl_core::Result<Array2<f64>> {
        let all = spl_core::positions::read(path)?;
        let frames: Vec<usize> = match &side.frames {
            Some(f) => f.clone(),
            None => (0..side.data.nrows()).collect(),
        };
        let need = frames.last().map_or(0, |&l| l + 1);
        if side.frames.is_none() && all.nrows() != side.data.nrows() || all.nrows() < need {
            return Err(spl_core::Error::Shape {
                what: path.display().to_string(),
                expected: format!(
                    "one position per frame ({} frames)",
                    need.max(side.data.nrows())
                ),
                got: format!("{} rows", all.nrows()),
            });
        }
        Ok(all.select(ndarray::Axis(0), &frames))
    };
    Ok(Some((rows(rp, r)?, rows(qp, q)?)))
}

/// What one match on arrays gives: the output and what `run.json` records
/// of the method.
#[derive(Debug, Clone)]
pub struct Matched {
    pub output: MatchOutput,
    /// The method's name ([`Matcher::name`]), e.g. `seqslam`, `fusion-positions-only`.
    pub method: String,
    /// The validated parameters ([`Matcher::params`]).
    pub params: serde_json::Value,
    /// The fusion filter's vision calibration, as `run.json` records it.
    pub calibration: Option<serde_json::Value>,
    /// What the caller should be told about the inputs (the fusion filter's).
    pub warnings: Vec<String>,
    /// What `matches.csv`'s confidence means for this method.
    pub confidence: &'static str,
    /// Seconds spent matching.
    pub seconds: f64,
}

impl Matched {
    fn of(m: &Validated, output: MatchOutput, seconds: f64) -> Self {
        let (calibration, warnings) = match m {
            Validated::Fusion(f) => (f.calibration(), f.warnings()),
            _ => (None, Vec::new()),
        };
        Matched {
            output,
            method: m.matcher().name(),
            params: m.matcher().params(),
            calibration: calibration.map(|c| {
                json!({"calibrated_on_reference": c.calibrated, "used": c.used, "warning": c.warning()})
            }),
            warnings,
            confidence: confidence_meaning(m),
            seconds,
        }
    }
}

/// Matches two traversals held in memory (`[frames × dim]` each, descriptors
/// or the pixel front-end's rows) with `method`, as `spl-match` does after
/// loading its inputs; `positions` are the fusion filter's (reference, query)
/// rows, one per traversal row (the `positions` paths of a
/// [`MethodSpec::Fusion`] are not read here). The Python package calls this.
pub fn match_traversals(
    method: &MethodSpec,
    reference: ndarray::ArrayView2<f32>,
    query: ndarray::ArrayView2<f32>,
    positions: Option<(Array2<f64>, Array2<f64>)>,
    progress: Option<Progress>,
) -> Result<Matched> {
    let mut m = method.check(progress)?;
    if let (Validated::Fusion(f), Some((rp, qp))) = (&m, positions) {
        m = Validated::Fusion(Box::new(f.as_ref().clone().with_positions(rp, qp)?));
    }
    let t = Instant::now();
    let out = m.matcher().match_traversals(reference, query)?;
    Ok(Matched::of(&m, out, t.elapsed().as_secs_f64()))
}

/// Matches on a precomputed `[reference × query]` matrix of `kind`, as
/// `spl-match --matrix` does after reading it (the methods that need
/// descriptors are refused, naming themselves).
pub fn match_matrix(
    method: &MethodSpec,
    matrix: &Array2<f32>,
    kind: MatrixKind,
) -> Result<Matched> {
    let m = method.check(None)?;
    let t = Instant::now();
    let out = run_on_matrix(&m, matrix, kind)?;
    Ok(Matched::of(&m, out, t.elapsed().as_secs_f64()))
}

/// Claims the output folder and opens its staging folder; existing outputs
/// are refused unless `force`.
fn begin_outputs(out: &Path, force: bool) -> Result<spl_core::staging::RunOutput> {
    spl_core::staging::RunOutput::begin(out, &OUTPUTS, force).map_err(|e| match e {
        spl_core::Error::Exists { path } => Error::OutputExists { path },
        e => e.into(),
    })
}

/// Whether `m` can run on a precomputed matrix of `kind` (checked before loading it).
fn check_matrix_input(m: &Validated, kind: MatrixKind) -> spl_core::Result<()> {
    match (m, kind) {
        (Validated::Delta(_), _) => Err(crate::validate::param(
            "method",
            "delta",
            "Delta Descriptors transform descriptor sequences; it cannot run on a precomputed matrix",
        )),
        (Validated::Mcn(_), _) => Err(crate::validate::param(
            "method",
            "mcn",
            "MCN encodes descriptors (sLSBH) and learns their sequence; it cannot run on a precomputed matrix",
        )),
        (Validated::Vpr(_), _) => Err(crate::validate::param(
            "method",
            "vpr",
            "VPR relocalises by hashing the binarised descriptors; it cannot run on a precomputed matrix",
        )),
        (Validated::Fusion(_), _) => Err(crate::validate::param(
            "method",
            "fusion",
            "the fusion filter calibrates its vision on the reference descriptors; it cannot run on a precomputed matrix",
        )),
        (Validated::Opr(_), MatrixKind::Difference) => Err(crate::validate::param(
            "matrix_kind",
            "difference",
            "OPR's node cost is 1/similarity; give a similarity matrix",
        )),
        _ => Ok(()),
    }
}

/// An infinity in a precomputed matrix means "impossible": −∞ in a
/// similarity matrix, +∞ in a difference matrix. The other sign is no
/// score (it would outrank every real one, and silently move matches), so
/// it is refused naming its cell.
fn check_infinities(d: &Array2<f32>, kind: MatrixKind) -> spl_core::Result<()> {
    let (bad, meaning) = match kind {
        MatrixKind::Similarity => (
            f32::INFINITY,
            "in a similarity matrix only -inf (an impossible pair) is allowed",
        ),
        MatrixKind::Difference => (
            f32::NEG_INFINITY,
            "in a difference matrix only +inf (an impossible pair) is allowed",
        ),
    };
    match d.indexed_iter().find(|(_, &v)| v == bad) {
        Some(((r, q), v)) => Err(crate::validate::param(
            "matrix",
            format!("{v} at row {r}, column {q}"),
            meaning,
        )),
        None => Ok(()),
    }
}

fn run_on_matrix(
    m: &Validated,
    d: &Array2<f32>,
    kind: MatrixKind,
) -> spl_core::Result<MatchOutput> {
    check_matrix_input(m, kind)?;
    crate::validate::no_nan("matrix", d.view())?;
    check_infinities(d, kind)?;
    let src: Box<dyn crate::DifferenceSource + '_> = match kind {
        MatrixKind::Difference => Box::new(Precomputed::difference(d.view())),
        MatrixKind::Similarity => Box::new(Precomputed::similarity(d.view())),
    };
    match m {
        Validated::Pairwise(p) => p.match_matrix(d.view(), kind == MatrixKind::Similarity),
        Validated::SeqSlam(s) => s.match_source(src.as_ref()),
        Validated::Hmm(h) => h.match_source(src.as_ref()),
        Validated::Able(a) => a.match_source(src.as_ref()),
        Validated::Opr(o) => o.match_similarity(d.view()),
        // A difference matrix is taken as ISM's costs, as the reference code takes its input.
        Validated::Ism(i) => match kind {
            MatrixKind::Similarity => i.match_similarity(d.view()),
            MatrixKind::Difference => i.match_cost(d.view()),
        },
        Validated::Delta(_) | Validated::Mcn(_) | Validated::Vpr(_) | Validated::Fusion(_) => {
            unreachable!("rejected by check_matrix_input")
        }
    }
}

/// Validates, loads, matches and writes. See the module docs.
pub fn run(cfg: &RunConfig) -> Result<RunSummary> {
    let t0 = Instant::now();
    // Every parameter is checked before anything is read or claimed.
    let method = cfg.method.check(None)?;
    let pixel = cfg.pixel.check()?;
    if let MatchInputs::Matrix { kind, .. } = &cfg.inputs {
        check_matrix_input(&method, *kind)?;
    }
    let mut outputs = begin_outputs(&cfg.out, cfg.force)?;

    let (matched, inputs_record, frames, load_s) = match &cfg.inputs {
        MatchInputs::Traversals { reference, query } => {
            let r = load_traversal(reference, &pixel)?;
            let q = load_traversal(query, &pixel)?;
            let positions = read_positions(&cfg.method, &r, &q)?;
            let load_s = t0.elapsed().as_secs_f64();
            let matched = match_traversals(
                &cfg.method,
                r.data.view(),
                q.data.view(),
                positions,
                cfg.progress.clone(),
            )?;
            (
                matched,
                json!({"reference": r.record, "query": q.record}),
                RunFrames {
                    reference: r.frames,
                    query: q.frames,
                },
                load_s,
            )
        }
        MatchInputs::Matrix { path, kind } => {
            let d = spl_core::npy::read_f32_2d(path)?;
            let load_s = t0.elapsed().as_secs_f64();
            let matched = match_matrix(&cfg.method, &d, *kind)?;
            (
                matched,
                json!({"matrix": {"path": path, "kind": kind, "shape": d.shape(),
                                  "sha256": spl_core::sha256_file(path)?}}),
                RunFrames::default(),
                load_s,
            )
        }
    };
    for w in &matched.warnings {
        eprintln!("spl-match: warning: {w}");
    }
    let output = &matched.output;

    let t = Instant::now();
    write_scores(&outputs.path("scores.npy"), &output.scores.scores)?;
    outputs.add("scores.npy")?;
    output.matches.write_csv(&outputs.path("matches.csv"))?;
    outputs.add("matches.csv")?;
    let write_s = t.elapsed().as_secs_f64();

    let (n_ref, n_q) = output.scores.scores.dim();
    let matched_queries = output.matches.best.iter().filter(|m| m.is_some()).count();
    let uses_pixels = matches!(&cfg.inputs, MatchInputs::Traversals { reference, query }
        if reference.is_dir() || query.is_dir());
    let mut sidecar = json!({
        "method": matched.method,
        "params": matched.params,
        "pixel_front_end": if uses_pixels { serde_json::to_value(pixel.params()).ok() } else { None },
        "inputs": inputs_record,
        // Original frame of each reference row / query column (null: rows are frames).
        "frames": frames,
        "outputs": {
            "scores.npy": {"shape": [n_ref, n_q], "meaning": "[reference × query], higher = better, NaN = query not scored"},
            "matches.csv": {"queries": n_q, "matched": matched_queries, "score": matched.confidence},
        },
        "timings_s": {"load": load_s, "match": matched.seconds, "write": write_s},
        "vision_calibration": matched.calibration,
        "warnings": matched.warnings,
        "threads": rayon::current_num_threads(),
        "command": cfg.command,
        "spl_baselines_version": env!("CARGO_PKG_VERSION"),
    });
    if let Some(r) = &cfg.record {
        let mut r = r.clone();
        r.resolve("method", &matched.method);
        r.resolve("params", &matched.params);
        r.resolve("threads", rayon::current_num_threads());
        r.insert_into(&mut sidecar);
    }
    outputs.write_run_json("run.json", &sidecar)?;
    let run_id = outputs.run_id().to_string();
    // The three files, complete, replace the folder's old run in one step.
    outputs.commit()?;
    Ok(RunSummary {
        method: matched.method,
        n_reference: n_ref,
        n_query: n_q,
        matched: matched_queries,
        match_seconds: matched.seconds,
        out: cfg.out.clone(),
        frames,
        run_id,
    })
}

/// Writes a `float32` score matrix as `.npy`, atomically. A column-major
/// matrix (how the sequence methods build theirs) is written as it lies in
/// memory with `fortran_order: True`, which numpy and `spl_core::npy` read as
/// the same `[reference × query]` array; this needs no second copy of a matrix
/// that can be gigabytes. Anything else goes through `spl_core`'s C-order writer.
pub fn write_scores(path: &Path, s: &Array2<f32>) -> spl_core::Result<()> {
    let t = s.t();
    let data = match t.as_slice() {
        Some(d) if !s.is_standard_layout() => d,
        _ => return spl_core::npy::write_f32(path, s),
    };
    let (r, c) = s.dim();
    let mut dict = format!("{{'descr': '<f4', 'fortran_order': True, 'shape': ({r}, {c}), }}");
    let total = 6 + 2 + 2 + dict.len() + 1;
    dict.push_str(&" ".repeat((64 - total % 64) % 64));
    dict.push('\n');
    let len = u16::try_from(dict.len()).expect("short header");
    spl_core::write_atomic(path, |w| {
        w.write_all(b"\x93NUMPY\x01\x00")?;
        w.write_all(&len.to_le_bytes())?;
        w.write_all(dict.as_bytes())?;
        let mut buf = Vec::with_capacity(1 << 20);
        for chunk in data.chunks(1 << 18) {
            buf.clear();
            for x in chunk {
                buf.extend_from_slice(&x.to_le_bytes());
            }
            w.write_all(&buf)?;
        }
        Ok(())
    })
}

fn confidence_meaning(m: &Validated) -> &'static str {
    match m {
        Validated::SeqSlam(_) | Validated::Hmm(_) => {
            "1 − OpenSeqSLAM's ratio (best / best outside ±r_window/2); higher = more confident"
        }
        Validated::Opr(_) | Validated::Vpr(_) => {
            "−cost (−1/similarity) of the matched node; below −non_match_cost it is 'hidden'"
        }
        Validated::Ism(_) => {
            "non_matching_cost − cost of the shortest path's node; ≤ 0: 'hidden' (non-matching)"
        }
        Validated::Mcn(_) => {
            "Jaccard index of the winner cells of the query and its best reference (0…1)"
        }
        Validated::Fusion(_) => {
            "posterior probability within ±confidence_radius places of the best match (0…1)"
        }
        _ => "the best score of the query's column",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A +inf similarity (or −inf difference) moved SeqSLAM's matches
    /// silently (issue 29's second battery); the impossible sign stays allowed.
    #[test]
    fn an_infinity_of_the_wrong_sign_is_refused_naming_its_cell() {
        let mut d = Array2::<f32>::from_elem((4, 5), 0.5);
        assert!(check_infinities(&d, MatrixKind::Similarity).is_ok());
        d[[3, 2]] = f32::NEG_INFINITY;
        assert!(check_infinities(&d, MatrixKind::Similarity).is_ok());
        let e = check_infinities(&d, MatrixKind::Difference)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("-inf at row 3, column 2") && e.contains("difference matrix"),
            "{e}"
        );
        d[[3, 2]] = f32::INFINITY;
        assert!(check_infinities(&d, MatrixKind::Difference).is_ok());
        let e = check_infinities(&d, MatrixKind::Similarity)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("inf at row 3, column 2") && e.contains("similarity matrix"),
            "{e}"
        );
    }
}
