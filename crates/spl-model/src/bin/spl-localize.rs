//! `spl-localize`: runs a trained model on a query traversal.

use anyhow::{bail, Context, Result};
use clap::Parser;
use ndarray::Array2;
use spl_core::record::RunRecord;
use spl_core::staging::RunOutput;
use spl_core::{Match, Matches, ScoreMatrix};
use spl_model::localize::{self, StreamStats};
use spl_model::{ScoreKind, Streamer, Trained};
use std::io::BufRead;
use std::path::PathBuf;
use std::time::Instant;

/// Localise query frames with a trained SPL / DeepSeqSLAM model.
///
/// Batch mode writes scores.npy ([reference frames × query frames], higher =
/// better; rows and columns < TW−1 are NaN), matches.csv (query,reference,score)
/// and run.json into --out. With --stream, frames are fed one at a time to the
/// streaming localiser (from the .npy, or from stdin with --query -: one frame
/// per line, comma- or space-separated, descriptor values then x,y when the
/// model uses positions), printing `frame,reference,score,latency_ms` per
/// frame; matches.csv and run.json (with latency statistics) are written too.
///
/// A query needs at least TW frames. When spl-extract --skip-bad left images
/// out, each descriptor row's original frame (from the sidecar) picks its row
/// of --positions (one per original frame), and run.json records the frames
/// of both sides under "frames" for spl-eval; scores.npy and matches.csv stay
/// indexed by rows, and windows are TW consecutive rows.
///
/// The outputs are one unit: written beside --out and swapped in together when
/// complete (a kill leaves the previous run whole), and run.json records the
/// run's id and the SHA-256 of its other files, by which spl-eval refuses a
/// folder that mixes two runs. A second run on an --out being written fails at
/// once, naming the first one's pid.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Checkpoint: a run folder, its model.json or model.safetensors.
    #[arg(long)]
    model: PathBuf,
    /// Query descriptors, .npy [frames, dim]; `-` for stdin (with --stream).
    #[arg(long)]
    query: PathBuf,
    /// Query positions (CSV `x,y` or .npy [frames, 2]), when the model uses positions.
    #[arg(long)]
    positions: Option<PathBuf>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Score written per place.
    #[arg(long, value_enum, default_value_t = ScoreKind::Softmax)]
    score: ScoreKind,
    /// Windows per inference batch.
    #[arg(long, default_value_t = 1024)]
    chunk: usize,
    /// Feed frames one at a time to the streaming localiser.
    #[arg(long)]
    stream: bool,
    /// Device.
    #[arg(long, value_enum, default_value_t = spl_torch::DeviceChoice::Auto)]
    device: spl_torch::DeviceChoice,
    /// libtorch threads, at least 1 (default: libtorch's choice).
    #[arg(long, value_parser = spl_torch::parse_threads)]
    threads: Option<usize>,
    /// Overwrite existing outputs in --out.
    #[arg(long)]
    force: bool,
}

/// Every file a run writes (a streamed run writes no scores.npy, and an
/// older one is not kept beside it).
const OUTPUTS: [&str; 3] = ["scores.npy", "matches.csv", "run.json"];

fn main() {
    let (args, settings) = spl_core::record::parse_args::<Args>();
    let record =
        RunRecord::start("spl-localize", env!("CARGO_PKG_VERSION")).with_settings(settings);
    if let Err(e) = run(args, record) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(a: Args, mut run_record: RunRecord) -> Result<()> {
    let (device, rt) = spl_torch::init(a.device, a.threads).map_err(anyhow::Error::msg)?;
    spl_torch::fill_record(&mut run_record, &rt);
    run_record.resolve("threads", rt.threads);
    // The folder is claimed before any work (a second run on it fails at
    // once) and the run is written beside it, swapped in whole at the end:
    // the folder never holds one run's scores with another's matches, and a
    // streamed run leaves no older scores.npy behind.
    let mut outputs = RunOutput::begin(&a.out, &OUTPUTS, a.force)?;
    let trained = Trained::load(&a.model, device)
        .with_context(|| format!("loading {}", a.model.display()))?;
    let tw = trained.meta.tw;
    run_record.resolve("tw", tw);
    run_record.resolve("inputs", trained.meta.config.inputs);
    let uses_pos = trained.meta.config.inputs.positions();
    if uses_pos && a.positions.is_none() && !(a.stream && a.query.as_os_str() == "-") {
        bail!("this model uses positions: pass --positions for the query");
    }
    let from_stdin = a.stream && a.query.as_os_str() == "-";
    let (q, query_frames) = if from_stdin {
        (None, None)
    } else {
        let (q, frames) = read_query(&a, tw)?;
        (Some(q), frames)
    };
    let pos = match (&a.positions, uses_pos) {
        (Some(p), true) => {
            let all = spl_core::positions::read_f32(p)
                .with_context(|| format!("reading {}", p.display()))?;
            Some(spl_model::positions::positions_of_rows(
                all,
                query_frames.as_deref(),
                &p.display().to_string(),
                &a.query.display().to_string(),
            )?)
        }
        _ => None,
    };
    let frames_record = spl_core::RunFrames {
        reference: trained.meta.reference_row_frames.clone(),
        query: query_frames,
    };
    let t0 = Instant::now();
    let mut record = serde_json::json!({
        "tool": "spl-localize",
        "command": std::env::args().collect::<Vec<_>>(),
        "model": a.model,
        "query": a.query,
        "positions": a.positions,
        "score": a.score,
        "tw": tw,
        "layout": "scores.npy rows = reference frames (class k -> row k+TW-1; rows < TW-1 NaN), columns = query frames (< TW-1 NaN); where spl-extract --skip-bad left images out, these are descriptor rows and \"frames\" gives each row's original frame",
        "runtime": rt,
        "checkpoint": trained.meta,
        "frames": frames_record,
    });
    if !a.stream {
        let q = q.expect("read above outside --stream");
        score_all(&a, &trained, q, pos.as_ref(), &mut outputs, &mut record)?;
    } else {
        stream(&a, &trained, q, pos.as_ref(), &mut outputs, &mut record)?;
    }
    let seconds = t0.elapsed().as_secs_f64();
    record["seconds_total"] = serde_json::json!(seconds);
    run_record.insert_into(&mut record);
    outputs.write_run_json("run.json", &record)?;
    outputs.commit()?;
    eprintln!(
        "spl-localize: {} query frames {} (TW {tw}) in {seconds:.2} s; wrote {} in {}",
        record["query_frames"],
        if a.stream { "streamed" } else { "scored" },
        if a.stream {
            "matches.csv, run.json"
        } else {
            "scores.npy, matches.csv, run.json"
        },
        a.out.display()
    );
    Ok(())
}

/// The query descriptors from --query (at least TW frames) and, when
/// spl-extract --skip-bad left images out, each row's original frame.
fn read_query(a: &Args, tw: usize) -> Result<(Array2<f32>, Option<Vec<usize>>)> {
    let q = spl_core::npy::read_f32_2d(&a.query)
        .with_context(|| format!("reading {}", a.query.display()))?;
    localize::check_query_length(q.nrows(), tw).with_context(|| a.query.display().to_string())?;
    // Rows are not frames when spl-extract --skip-bad left images out: the
    // positions (one per original frame) are picked by each row's frame.
    let frames = spl_core::read_row_frames(&a.query, q.nrows())?;
    Ok((q, frames))
}

/// Batch mode: every query window scored at once, scores.npy and
/// matches.csv written.
fn score_all(
    a: &Args,
    trained: &Trained,
    q: Array2<f32>,
    pos: Option<&Array2<f32>>,
    outputs: &mut RunOutput,
    record: &mut serde_json::Value,
) -> Result<()> {
    let tw = trained.meta.tw;
    let what = a.query.display().to_string();
    let frames = trained.frames(q.view(), pos.map(|p| p.view()), &what)?;
    let t1 = Instant::now();
    let scores = localize::score_traversal(&trained.model, &frames, tw, a.score, a.chunk)?;
    let infer_s = t1.elapsed().as_secs_f64();
    let sm = ScoreMatrix::new(scores);
    sm.write_npy(&outputs.path("scores.npy"))?;
    outputs.add("scores.npy")?;
    sm.best_matches().write_csv(&outputs.path("matches.csv"))?;
    outputs.add("matches.csv")?;
    record["query_frames"] = serde_json::json!(q.nrows());
    record["inference_seconds"] = serde_json::json!(infer_s);
    Ok(())
}

/// --stream: frames fed one at a time to the streaming localiser, from the
/// query array or (`q` = `None`) from stdin, each match printed when read
/// from stdin; matches.csv written and the latencies recorded.
fn stream(
    a: &Args,
    trained: &Trained,
    q: Option<Array2<f32>>,
    pos: Option<&Array2<f32>>,
    outputs: &mut RunOutput,
    record: &mut serde_json::Value,
) -> Result<()> {
    let mut streamer = Streamer::new(&trained.model, trained.meta.tw, a.score)?;
    let mut stats = StreamStats::default();
    let mut best: Vec<Option<Match>> = Vec::new();
    let mut feed = |d: &[f32], p: Option<[f32; 2]>, idx: usize| -> Result<()> {
        let dv = ndarray::ArrayView2::from_shape((1, d.len()), d)?;
        let pa = p.map(|p| ndarray::arr2(&[p]));
        let f = trained.frames(dv, pa.as_ref().map(|x| x.view()), &format!("frame {idx}"))?;
        let m = streamer.push(&f)?;
        if let Some(m) = &m {
            stats.add(m.latency_s);
            if a.query.as_os_str() == "-" {
                println!(
                    "{},{},{},{:.3}",
                    m.frame,
                    m.reference,
                    m.score,
                    m.latency_s * 1e3
                );
            }
        }
        best.push(m.map(|m| Match {
            reference: m.reference,
            score: m.score,
        }));
        Ok(())
    };
    match q {
        None => feed_stdin(trained, &mut feed)?,
        Some(q) => {
            if let Some(p) = pos {
                if p.nrows() != q.nrows() {
                    bail!(
                        "{} rows of positions for {} query frames",
                        p.nrows(),
                        q.nrows()
                    );
                }
            }
            for (i, row) in q.rows().into_iter().enumerate() {
                let p = pos.map(|p| [p[[i, 0]], p[[i, 1]]]);
                feed(row.as_slice().expect("row-major"), p, i)?;
            }
        }
    }
    record["query_frames"] = serde_json::json!(best.len());
    Matches { best }.write_csv(&outputs.path("matches.csv"))?;
    outputs.add("matches.csv")?;
    record["streaming_latency"] = serde_json::to_value(stats.summary()).expect("serialisable");
    Ok(())
}

/// Frames from stdin, one a line (descriptor values, then x,y when the model
/// uses positions; comma- or space-separated), each passed to `feed`; at
/// least TW of them.
fn feed_stdin<F>(trained: &Trained, feed: &mut F) -> Result<()>
where
    F: FnMut(&[f32], Option<[f32; 2]>, usize) -> Result<()>,
{
    let dim = trained.meta.config.descriptor_dim;
    let uses_pos = trained.meta.config.inputs.positions();
    let mut fed = 0;
    for (i, line) in std::io::stdin().lock().lines().enumerate() {
        let line = line.context("reading stdin")?;
        if line.trim().is_empty() {
            continue;
        }
        let v: Vec<f32> = line
            .split([',', ' ', '\t'])
            .filter(|s| !s.is_empty())
            .map(|s| {
                s.parse::<f32>()
                    .with_context(|| format!("stdin line {}: not a number: {s:?}", i + 1))
            })
            .collect::<Result<_>>()?;
        let want = dim + if uses_pos { 2 } else { 0 };
        if v.len() != want {
            bail!(
                "stdin line {}: expected {want} values, got {}",
                i + 1,
                v.len()
            );
        }
        let p = uses_pos.then(|| [v[dim], v[dim + 1]]);
        feed(&v[..dim], p, i)?;
        fed += 1;
    }
    localize::check_query_length(fed, trained.meta.tw).context("stdin")?;
    Ok(())
}
