//! `spl-perturb`: give a query traversal honest positions and a different speed.
//!
//! ```text
//! spl-perturb --descriptors Q.npy --positions Q.csv --out DIR
//!             [--noise SIGMA] [--drift RATE] [--offset DX,DY] [--speed RATIO]
//!             [--speed-variation V] [--speed-period FRAMES] [--pieces N] [--unit native|steps]
//!             [--seed N] [--force]
//! ```
//!
//! Writes `DIR/descriptors.npy`, `DIR/positions.csv`, `DIR/query_map.csv` and
//! `DIR/perturbation.json`; the models are those of `spl_core::perturb`.

use anyhow::{bail, Context, Result};
use clap::{Parser, ValueEnum};
use ndarray::Array2;
use spl_core::perturb::{self, Perturbation, Unit};
use std::path::{Path, PathBuf};

const LONG_ABOUT: &str = "\
Applies position and speed models to a query traversal before localisation, so that a method
that uses positions (SPL, DeepSeqSLAM) is judged on the kind of positions a real query has, and
every method on a query driven at another speed than the reference.

The models, applied in this order:

  speed    The query is resampled at a varying rate: a cursor t starts at frame 0 and advances
           by RATIO·(1 + V·sin(2π·k/FRAMES + φ)) original frames per output frame k, with a seeded
           phase φ; output frame k is original frame round(t), until t passes the last frame.
           RATIO > 1 skips frames (a faster query), RATIO < 1 repeats them (a slower one).
           Descriptors and positions are resampled together, so they stay paired, and
           query_map.csv records the original frame of every output frame.
  drift    Odometry-like random walk: the error starts at 0 and each frame adds N(0, (RATE·step)²)
           per axis, step being the distance the frame moved (0 for a repeated frame). For equal
           steps s its standard deviation after a distance D is RATE·sqrt(s·D). RATE is a
           fraction of the step, so it has no unit.
  noise    GPS-like independent Gaussian error, N(0, SIGMA²) on each axis of every frame.
  offset   A constant shift (DX, DY) of every position.
  pieces   The query is cut into N pieces at seeded points and played in a seeded order that
           does not start with the first piece: it starts mid-route and jumps N − 1 times (a
           robot put down elsewhere, or carried). Descriptors and positions move together (the
           positions jump with their frames, as GPS would); query_map.csv names each output
           frame's original frame and perturbation.json lists the output frames where a piece
           starts.

Units (--unit) apply to SIGMA and the offset: `native` takes them in the positions' own units
(metres for positions in metres); `steps` in mean inter-frame steps of the input positions, for
synthetic positions whose units mean nothing (Gardens Point's lie in [0,1]). The resolved scale is
recorded. Speed, drift, noise and pieces draw from separate streams of --seed, so changing one model's value
leaves the others' draws unchanged; the same inputs and flags give byte-identical outputs.

Outputs in DIR, written beside it and swapped in together (a kill leaves the previous ones
whole; a second run on a DIR being written fails at once, naming the first one's pid):
  descriptors.npy     float32 [M × D], row i = input row query_map[i]
  positions.csv       perturbed positions, `x,y` rows without header, full precision
  query_map.csv       `query,reference`: output frame → original frame (for
                      `spl-eval evaluate --query-map`, when query frame j of the input matched
                      reference j)
  perturbation.json   the models, resolved scale, inputs with sha256, frame counts, tool version

Descriptors from `spl-extract --skip-bad` with frames left out: their sidecar (the .npy with .json)
names each row's original frame; row r then takes that frame's position (--positions has one row
per original frame), the models step over rows, and query_map.csv names original frames (so row
i of descriptors.npy is the input row of frame query_map[i]).";

const AFTER_LONG_HELP: &str = "\
Example (Gardens Point night_right as a query 1.5× as fast as the reference, give or take 30 %,
with GPS-like noise of half a step and 2 % drift):

  spl-perturb --descriptors runs/gp/night_right.npy \\
    --positions data/cache/gardens_point/positions_synthetic.csv \\
    --out runs/gp/night_right-perturbed --speed 1.5 --speed-variation 0.3 \\
    --noise 0.5 --drift 0.02 --unit steps --seed 1
  spl-localize --model runs/gp/spl --query runs/gp/night_right-perturbed/descriptors.npy \\
    --positions runs/gp/night_right-perturbed/positions.csv --out runs/gp/spl-nr-perturbed
  spl-eval evaluate --method SPL=runs/gp/spl-nr-perturbed \\
    --query-map runs/gp/night_right-perturbed/query_map.csv --tolerance 2 --out runs/gp/eval-perturbed";

/// Give a query traversal noisy, drifting or offset positions and a varying speed.
#[derive(Parser, Debug)]
#[command(
    name = "spl-perturb",
    version,
    long_about = LONG_ABOUT,
    after_long_help = AFTER_LONG_HELP,
    allow_negative_numbers = true
)]
struct Cli {
    /// Query descriptors, float32 (or float64) `.npy` [N × D].
    #[arg(long, value_name = "Q.npy")]
    descriptors: PathBuf,
    /// Query positions, N rows `x,y` without header (CSV), or `.npy` [N × 2].
    #[arg(long, value_name = "Q.csv")]
    positions: PathBuf,
    /// Output folder (created when missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// σ of the Gaussian noise on each axis, in --unit units (≥ 0; 0 = none).
    #[arg(long, value_name = "SIGMA", default_value_t = 0.0)]
    noise: f64,
    /// Drift rate: σ of each frame's random-walk step as a fraction of the distance moved
    /// (≥ 0, no unit; 0 = none). After distance D with equal steps s: σ = RATE·sqrt(s·D).
    #[arg(long, value_name = "RATE", default_value_t = 0.0)]
    drift: f64,
    /// Constant offset added to every position, in --unit units (e.g. `--offset 2,-1.5`).
    #[arg(long, value_name = "DX,DY", allow_hyphen_values = true)]
    offset: Option<String>,
    /// Mean speed: original frames per output frame (> 0; 2 = twice as fast, frames skipped;
    /// 0.5 = half as fast, frames repeated; 1 = unchanged).
    #[arg(long, value_name = "RATIO", default_value_t = 1.0)]
    speed: f64,
    /// Relative swing of the speed around RATIO, in [0, 1): the speed varies smoothly between
    /// RATIO·(1 − V) and RATIO·(1 + V).
    #[arg(long, value_name = "V", default_value_t = 0.0)]
    speed_variation: f64,
    /// Output frames per full swing of the speed (> 0).
    #[arg(long, value_name = "FRAMES", default_value_t = 100.0)]
    speed_period: f64,
    /// Cut the query into N pieces played out of order, last (1 = in order; at most the
    /// frames): it starts mid-route and jumps N − 1 times.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pieces: usize,
    /// Unit of SIGMA and the offset: the positions' own units, or mean inter-frame steps of the
    /// input positions.
    #[arg(long, value_enum, default_value = "native")]
    unit: UnitArg,
    /// Seed of every random draw.
    #[arg(long, value_name = "N", default_value_t = 0)]
    seed: u64,
    /// Overwrite outputs already in DIR.
    #[arg(long)]
    force: bool,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum UnitArg {
    /// The positions' own units (metres for metric positions).
    Native,
    /// Mean inter-frame steps of the input positions.
    Steps,
}

const OUT_DESCRIPTORS: &str = "descriptors.npy";
const OUT_POSITIONS: &str = "positions.csv";
const OUT_QUERY_MAP: &str = "query_map.csv";
const OUT_JSON: &str = "perturbation.json";

fn main() {
    let (cli, settings) = spl_core::record::parse_args::<Cli>();
    let record = spl_core::record::RunRecord::start("spl-perturb", env!("CARGO_PKG_VERSION"))
        .with_settings(settings);
    if let Err(e) = run(&cli, record) {
        eprintln!("spl-perturb: error: {}", describe(&e));
        std::process::exit(1);
    }
}

/// The error and its causes joined by `: `, leaving out a cause whose text the
/// message already ends with (spl-core's I/O errors print their source).
fn describe(e: &anyhow::Error) -> String {
    let mut msg = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if msg.ends_with(&c) {
            continue;
        }
        if !msg.is_empty() {
            msg.push_str(": ");
        }
        msg.push_str(&c);
    }
    msg
}

/// `--offset DX,DY` → `[dx, dy]`.
fn parse_offset(s: &str) -> Result<[f64; 2]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 2 {
        bail!("--offset {s:?}: expected two numbers DX,DY separated by a comma");
    }
    let mut v = [0.0; 2];
    for (k, p) in parts.iter().enumerate() {
        v[k] = p
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .with_context(|| format!("--offset {s:?}: `{p}` is not a finite number"))?;
    }
    Ok(v)
}

/// The flag that sets a [`Perturbation`] field.
fn flag_of(field: &str) -> String {
    format!("--{}", field.replace('_', "-"))
}

/// A `Param` error of [`Perturbation`] named by the flag that sets the field.
fn flag_error(e: spl_core::Error) -> anyhow::Error {
    match e {
        spl_core::Error::Param {
            name,
            value,
            reason,
        } => anyhow::anyhow!("{} {value}: {reason}", flag_of(&name)),
        e => e.into(),
    }
}

fn perturbation(cli: &Cli) -> Result<Perturbation> {
    let p = Perturbation {
        noise: cli.noise,
        drift: cli.drift,
        offset: match &cli.offset {
            Some(s) => parse_offset(s)?,
            None => [0.0, 0.0],
        },
        speed: cli.speed,
        speed_variation: cli.speed_variation,
        speed_period: cli.speed_period,
        pieces: cli.pieces,
        unit: match cli.unit {
            UnitArg::Native => Unit::Native,
            UnitArg::Steps => Unit::Steps,
        },
        seed: cli.seed,
    };
    p.validate().map_err(flag_error)?;
    Ok(p)
}

fn write_query_map(path: &Path, frames: &[usize]) -> Result<()> {
    spl_core::write_atomic(path, |w| {
        writeln!(w, "query,reference")?;
        for (q, f) in frames.iter().enumerate() {
            writeln!(w, "{q},{f}")?;
        }
        Ok(())
    })?;
    Ok(())
}

/// The query as read: descriptors, the original frame of each row when
/// `spl-extract --skip-bad` left frames out, and each row's position.
struct Inputs {
    descriptors: Array2<f32>,
    row_frames: Option<Vec<usize>>,
    positions: Array2<f64>,
}

/// Claims `--out` before any work: a second run on it fails at once, naming
/// this one's pid.
fn claim(cli: &Cli) -> Result<spl_core::staging::RunOutput> {
    spl_core::staging::RunOutput::begin(
        &cli.out,
        &[OUT_DESCRIPTORS, OUT_POSITIONS, OUT_QUERY_MAP, OUT_JSON],
        cli.force,
    )
    .map_err(|e| match e {
        spl_core::Error::Exists { path } => anyhow::anyhow!(
            "{} already exists; pass --force to overwrite the outputs in {}",
            path.display(),
            cli.out.display()
        ),
        e => e.into(),
    })
}

/// Reads `--descriptors` and `--positions` and pairs each descriptor row with
/// its frame's position.
fn read_inputs(cli: &Cli) -> Result<Inputs> {
    let descriptors = spl_core::npy::read_f32_2d(&cli.descriptors)
        .with_context(|| format!("--descriptors {}", cli.descriptors.display()))?;
    spl_core::check_descriptors(
        &cli.descriptors.display().to_string(),
        descriptors.view(),
        None,
    )
    .with_context(|| format!("--descriptors {}", cli.descriptors.display()))?;
    let all_positions = spl_core::positions::read(&cli.positions)
        .with_context(|| format!("--positions {}", cli.positions.display()))?;
    // `spl-extract --skip-bad` may have left unreadable frames out: its sidecar
    // then names each row's original frame, and row r takes the position of
    // that frame (the positions file has one row per original frame).
    let row_frames = spl_core::read_row_frames(&cli.descriptors, descriptors.nrows())
        .with_context(|| format!("--descriptors {}", cli.descriptors.display()))?;
    let positions = match &row_frames {
        None if descriptors.nrows() != all_positions.nrows() => bail!(
            "--descriptors {} has {} rows but --positions {} has {}: they must hold one row per \
             query frame, in the same order",
            cli.descriptors.display(),
            descriptors.nrows(),
            cli.positions.display(),
            all_positions.nrows()
        ),
        None => all_positions,
        Some(f) => {
            let last = *f.last().expect("at least one row");
            if last >= all_positions.nrows() {
                bail!(
                    "--descriptors {}: its last row is frame {last} (sidecar {}), but --positions \
                     {} has only {} rows (one per original frame)",
                    cli.descriptors.display(),
                    spl_core::frames::sidecar_path(&cli.descriptors).display(),
                    cli.positions.display(),
                    all_positions.nrows()
                );
            }
            all_positions.select(ndarray::Axis(0), f)
        }
    };
    Ok(Inputs {
        descriptors,
        row_frames,
        positions,
    })
}

/// How the resampling changed the frames: input frames never shown, and
/// output frames that repeat one shown before.
struct FrameCounts {
    input: usize,
    output: usize,
    skipped: usize,
    repeats: usize,
}

impl FrameCounts {
    fn of(input: usize, frames: &[usize]) -> Self {
        let mut shown = vec![0usize; input];
        for &f in frames {
            shown[f] += 1;
        }
        let skipped = shown.iter().filter(|&&c| c == 0).count();
        FrameCounts {
            input,
            output: frames.len(),
            skipped,
            repeats: frames.len() - (input - skipped),
        }
    }
}

/// The contents of `perturbation.json` before the run record is added.
fn record_json(
    cli: &Cli,
    pert: &Perturbation,
    inputs: &Inputs,
    out: &perturb::Perturbed,
    counts: &FrameCounts,
) -> Result<serde_json::Value> {
    let n = counts.input;
    let mut in_desc = serde_json::json!({
        "path": cli.descriptors.display().to_string(),
        "sha256": spl_core::sha256_file(&cli.descriptors)?,
        "frames": n,
        "dim": inputs.descriptors.ncols(),
    });
    if let Some(f) = &inputs.row_frames {
        in_desc["row_frames"] = serde_json::json!(f);
        in_desc["row_frames_meaning"] = serde_json::json!(
            "original frame of each input row (spl-extract --skip-bad left the others out); \
             speed resampling steps over rows, query_map.csv names original frames"
        );
    }
    let in_pos = serde_json::json!({
        "path": cli.positions.display().to_string(),
        "sha256": spl_core::sha256_file(&cli.positions)?,
        "frames": n,
        "mean_step": perturb::mean_step(inputs.positions.view()),
    });
    Ok(serde_json::json!({
        "tool": "spl-perturb",
        "version": env!("CARGO_PKG_VERSION"),
        "perturbation": pert,
        "scale": out.scale,
        "scale_meaning": match pert.unit {
            Unit::Native => "1: noise and offset are in the positions' units",
            Unit::Steps => "the input positions' mean step: noise and offset in steps times this",
        },
        "resolved": {
            "noise": pert.noise * out.scale,
            "offset": [pert.offset[0] * out.scale, pert.offset[1] * out.scale],
            "drift": pert.drift,
        },
        "order": ["speed", "drift", "noise", "offset", "pieces"],
        "jumps": out.jumps,
        "speed_model": "t_0 = 0, t_{k+1} = t_k + speed·(1 + speed_variation·sin(2π·k/speed_period + φ)), φ ~ U[0, 2π) from the seed; frame k = round(t_k) while t_k ≤ N − 1",
        "drift_model": "e_0 = 0, e_t = e_{t−1} + N(0, (drift·‖p_t − p_{t−1}‖)²) per axis, steps of the resampled unperturbed positions",
        "inputs": { "descriptors": in_desc, "positions": in_pos },
        "frames": {
            "input": n,
            "output": counts.output,
            "input_frames_skipped": counts.skipped,
            "output_frames_repeated": counts.repeats,
        },
        "outputs": {
            "descriptors": OUT_DESCRIPTORS,
            "positions": OUT_POSITIONS,
            "query_map": OUT_QUERY_MAP,
        },
    }))
}

fn run(cli: &Cli, mut run_record: spl_core::record::RunRecord) -> Result<()> {
    let pert = perturbation(cli)?;

    // The folder is claimed before any work; the four files are written
    // beside it and swapped in together, and perturbation.json records the
    // run's id and the others' SHA-256.
    let mut run = claim(cli)?;
    let inputs = read_inputs(cli)?;
    let out = pert
        .apply(inputs.descriptors.view(), inputs.positions.view())
        .map_err(flag_error)?;
    let counts = FrameCounts::of(inputs.positions.nrows(), &out.frames);
    let mut record = record_json(cli, &pert, &inputs, &out, &counts)?;

    spl_core::npy::write_f32(&run.path(OUT_DESCRIPTORS), &out.descriptors)?;
    run.add(OUT_DESCRIPTORS)?;
    spl_core::positions::write(&run.path(OUT_POSITIONS), out.positions.view())?;
    run.add(OUT_POSITIONS)?;
    // The map names original frames, which the reference is aligned with.
    let original: Vec<usize> = match &inputs.row_frames {
        None => out.frames.clone(),
        Some(f) => out.frames.iter().map(|&r| f[r]).collect(),
    };
    write_query_map(&run.path(OUT_QUERY_MAP), &original)?;
    run.add(OUT_QUERY_MAP)?;
    run_record.resolve("perturbation", &pert);
    run_record.resolve("scale", out.scale);
    run_record.insert_into(&mut record);
    run.write_run_json(OUT_JSON, &record)?;
    run.commit()?;

    let FrameCounts {
        input: n,
        output: m,
        skipped,
        repeats,
    } = counts;
    println!(
        "{}: {m} frames from {n} ({skipped} skipped, {repeats} repeats); noise σ {}, drift {}, \
         offset [{}, {}] (positions' units; scale {}), seed {}",
        cli.out.display(),
        pert.noise * out.scale,
        pert.drift,
        pert.offset[0] * out.scale,
        pert.offset[1] * out.scale,
        out.scale,
        pert.seed
    );
    Ok(())
}
