//! `spl-train`: trains SPL (or the DeepSeqSLAM baseline) on a reference traversal.

use anyhow::{bail, Context, Result};
use clap::{Parser, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use ndarray::Array2;
use spl_core::record::RunRecord;
use spl_model::optim::{AdamParams, PlateauParams};
use spl_model::{
    Arch, Augment, Config, Engine, Inputs, PositionMode, PositionTransform, Preprocess,
    TrainParams, TrainRun,
};
use std::path::PathBuf;

mod option_names;

/// Quantity the learning-rate schedule watches.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum Monitor {
    /// Top-1 training accuracy, maximised (DeepSeqSLAM).
    Top1,
    /// Training loss, minimised.
    Loss,
}

/// Train SPL or the DeepSeqSLAM baseline by BPTT on precomputed descriptors of
/// a reference traversal. Writes model.{safetensors,json}, checkpoint/,
/// train_log.csv and run.json into --out.
///
/// When spl-extract --skip-bad left images out, the descriptors' sidecar
/// gives each row's original frame, and --positions (one row per original
/// frame) is read at those frames; windows are TW consecutive rows. Training
/// whose loss or weights become NaN or infinite stops with an error naming
/// the epoch, and nothing of it is saved.
///
/// The --augment-* options train for queries whose positions and speed are
/// not the reference's (resampled windows, noisy and drifting positions).
/// All are off by default (the paper's setting, trained exactly as without
/// them); their draws are seeded from --seed and the epoch number, so
/// --resume continues exactly, and they are recorded in model.json and run.json.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Reference descriptors, .npy [frames, dim].
    #[arg(long)]
    reference: PathBuf,
    /// Reference positions: CSV `x,y` rows without header, or .npy [frames, 2].
    #[arg(long)]
    positions: Option<PathBuf>,
    /// Output run folder.
    #[arg(long)]
    out: PathBuf,
    /// Network architecture.
    #[arg(long, value_enum, default_value_t = Arch::Spl)]
    arch: Arch,
    /// Inputs the network sees (ablations: descriptors only, positions only). Default: both, or
    /// descriptors with --position-mode none.
    #[arg(long, value_enum)]
    inputs: Option<Inputs>,
    /// Position transform, fitted on the reference and stored in the checkpoint.
    #[arg(long, value_enum, default_value_t = PositionMode::Standardize)]
    position_mode: PositionMode,
    /// Weight w on standardised positions (paper: 500).
    #[arg(long, default_value_t = 500.0)]
    position_weight: f64,
    /// Do not L2-normalise descriptors before training (SPEC §9 advises normalising).
    #[arg(long)]
    no_l2_normalize: bool,
    /// Window length TW.
    #[arg(long, default_value_t = 10)]
    tw: usize,
    /// Hidden units per LSTM.
    #[arg(long, default_value_t = 512)]
    hidden: usize,
    /// Total epochs.
    #[arg(long, default_value_t = 200)]
    epochs: u64,
    /// Adam learning rate.
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    /// Adam L2 weight decay.
    #[arg(long, default_value_t = 0.0)]
    weight_decay: f64,
    /// Plateau: factor on the learning rate.
    #[arg(long, default_value_t = 0.1)]
    lr_factor: f64,
    /// Plateau: epochs without improvement before reducing.
    #[arg(long, default_value_t = 100)]
    lr_patience: u64,
    /// Plateau: lowest learning rate.
    #[arg(long, default_value_t = 1e-6)]
    min_lr: f64,
    /// Plateau: monitored quantity.
    #[arg(long, value_enum, default_value_t = Monitor::Top1)]
    monitor: Monitor,
    /// Windows per batch (default: all windows in one batch).
    #[arg(long)]
    batch_size: Option<usize>,
    /// With --batch-size: shuffle runs of this many consecutive windows
    /// instead of single windows (e.g. 8). Consecutive windows share all but
    /// one frame, so each batch reads about RUN times fewer frames and its
    /// per-frame input products (most of an epoch with 4,096-d descriptors)
    /// cost that much less; the runs' boundaries move every epoch.
    /// Default: single windows.
    #[arg(long, value_name = "RUN")]
    batch_block: Option<usize>,
    /// Seed for weights and batch order.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Checkpoint every this many epochs (0: only at the end).
    #[arg(long, default_value_t = 50)]
    checkpoint_every: u64,
    /// Stop before --epochs once an epoch's training top-1 (measured on its
    /// forward passes, before their updates) reaches this fraction, e.g.
    /// 0.995. Off by default (the paper trains a fixed number of epochs).
    /// run.json says whether it stopped early; may change on --resume.
    #[arg(long, value_name = "FRACTION")]
    stop_at_top1: Option<f64>,
    /// Augmentation (off by default): each epoch also trains one window per
    /// class resampled at a speed drawn uniformly in [MIN, MAX] frames per
    /// step (e.g. 0.5,2): the window still ends at its class's frame, its
    /// earlier steps repeat frames (speed < 1) or skip them (> 1); windows
    /// that would start before frame 0 are clamped there. An epoch then
    /// trains the plain windows and the resampled ones (twice as many), in
    /// one batch or shuffled into --batch-size batches; the logged loss and
    /// top-1 are over all of them.
    #[arg(long, value_name = "MIN,MAX", value_parser = parse_speed)]
    augment_speed: Option<[f64; 2]>,
    /// Augmentation: σ of Gaussian noise added to the reference positions
    /// each epoch (fresh noise per epoch, raw positions before the
    /// standardisation; descriptors unchanged), in --augment-unit units. 0 = off.
    #[arg(long, value_name = "SIGMA", default_value_t = 0.0)]
    augment_noise: f64,
    /// Augmentation: odometry-like drift added to the reference positions each
    /// epoch, a random walk whose per-frame increments have std RATE × that
    /// frame's step length (dimensionless). 0 = off.
    #[arg(long, value_name = "RATE", default_value_t = 0.0)]
    augment_drift: f64,
    /// Unit of --augment-noise: `native` (the positions' own units) or
    /// `steps` (multiples of the reference's mean inter-frame step, for
    /// synthetic positions).
    #[arg(long, value_name = "UNIT", default_value = "native", value_parser = parse_unit)]
    augment_unit: spl_model::augment::Unit,
    /// Implementation: fast (per-frame input products, backward pass written
    /// out on the CPU), fast-autograd (the same forward pass, autograd for the
    /// gradients) or reference (nn::lstm).
    #[arg(long, value_enum, default_value_t = Engine::Fast)]
    engine: Engine,
    /// Device.
    #[arg(long, value_enum, default_value_t = spl_torch::DeviceChoice::Auto)]
    device: spl_torch::DeviceChoice,
    /// libtorch threads, at least 1 (default: libtorch's choice).
    #[arg(long, value_parser = spl_torch::parse_threads)]
    threads: Option<usize>,
    /// Replace an existing run in --out. The new run is trained beside it
    /// (in a hidden sibling folder, .NAME.new-PID) and swapped in only when
    /// complete, so an interrupted or failed run leaves the old one intact.
    #[arg(long)]
    force: bool,
    /// Continue an interrupted run from --out/checkpoint.
    #[arg(long)]
    resume: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// `MIN,MAX` → `[MIN, MAX]` (the range itself is checked with the other parameters).
fn parse_speed(s: &str) -> std::result::Result<[f64; 2], String> {
    let bad = || format!("expected MIN,MAX (two numbers, e.g. 0.5,2), got {s:?}");
    let (lo, hi) = s.split_once(',').ok_or_else(bad)?;
    let lo: f64 = lo.trim().parse().map_err(|_| bad())?;
    let hi: f64 = hi.trim().parse().map_err(|_| bad())?;
    Ok([lo, hi])
}

/// `native` | `steps`.
fn parse_unit(s: &str) -> std::result::Result<spl_model::augment::Unit, String> {
    s.parse().map_err(|e: spl_core::Error| e.to_string())
}

fn main() {
    let (args, settings) = spl_core::record::parse_args::<Args>();
    let record = RunRecord::start("spl-train", env!("CARGO_PKG_VERSION")).with_settings(settings);
    if let Err(e) = run(args, record) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(a: Args, mut run_record: RunRecord) -> Result<()> {
    let (device, rt) = spl_torch::init(a.device, a.threads).map_err(anyhow::Error::msg)?;
    spl_torch::fill_record(&mut run_record, &rt);
    run_record.resolve("threads", rt.threads);
    let Reference {
        desc,
        row_frames,
        pos,
    } = read_reference(&a)?;
    let (inputs, inputs_name, mode) = network_inputs(&a, pos.is_some())?;
    let transform =
        PositionTransform::fit(mode, a.position_weight, pos.as_ref().map(|p| p.view()))?;
    let config = Config {
        arch: a.arch,
        inputs,
        descriptor_dim: desc.ncols(),
        hidden: a.hidden,
        n_places: 0,
    };
    let params = train_params(&a);
    // run.json's "record" was `{"command", "inputs"}`; it is now the run
    // record (`spl_core::record`), with "inputs" kept beside its fields.
    run_record.resolve("network_inputs", inputs_name.as_str());
    run_record.resolve("position_mode", mode);
    run_record.resolve("params", &params);
    let mut record = run_record.to_value();
    record["inputs"] = input_files(&a)?;
    let job = TrainRun {
        config,
        params,
        preprocess: Preprocess {
            l2_normalize: !a.no_l2_normalize,
            positions: transform,
        },
        out: a.out.clone(),
        force: a.force,
        resume: a.resume,
        record,
        reference_row_frames: row_frames,
    };
    let bar = progress_bar(&a);
    let meta = job
        .run(
            desc.view(),
            pos.as_ref().map(|p| p.view()),
            &rt,
            device,
            |e, _| {
                bar.set_position(e.epoch);
                bar.set_message(format!(
                    "loss {:.4} top-1 {:.3} lr {:.0e} ({:.2} s/epoch)",
                    e.loss, e.top1, e.lr, e.seconds
                ));
            },
        )
        .map_err(option_names::name_options)?;
    bar.finish();
    eprintln!(
        "trained {} epochs on {} frames ({} places); model in {}",
        meta.epochs_done,
        meta.reference_frames,
        meta.config.n_places,
        a.out.join("model.json").display()
    );
    if let Some(f) = &meta.fit {
        eprintln!("{}", describe_fit(f));
    }
    Ok(())
}

/// The reference traversal as read from --reference and --positions.
struct Reference {
    /// Descriptors, one row per usable image.
    desc: Array2<f32>,
    /// Each row's original frame (from the sidecar), when rows are not frames.
    row_frames: Option<Vec<usize>>,
    /// The positions of the rows, when given.
    pos: Option<Array2<f32>>,
}

/// Reads the reference descriptors, their rows' frames and their positions.
fn read_reference(a: &Args) -> Result<Reference> {
    let desc = spl_core::npy::read_f32_2d(&a.reference)
        .with_context(|| format!("reading {}", a.reference.display()))?;
    // Rows are not frames when spl-extract --skip-bad left images out: the
    // positions (one per original frame) are picked by each row's frame.
    let row_frames = spl_core::read_row_frames(&a.reference, desc.nrows())?;
    let pos = a
        .positions
        .as_ref()
        .map(|p| {
            let all = spl_core::positions::read_f32(p)
                .with_context(|| format!("reading {}", p.display()))?;
            spl_model::positions::positions_of_rows(
                all,
                row_frames.as_deref(),
                &p.display().to_string(),
                &a.reference.display().to_string(),
            )
            .map_err(anyhow::Error::from)
        })
        .transpose()?;
    Ok(Reference {
        desc,
        row_frames,
        pos,
    })
}

/// What the network sees (with its `--inputs` name) and the position
/// transform it gets, checked against --position-mode and --positions.
fn network_inputs(a: &Args, has_positions: bool) -> Result<(Inputs, String, PositionMode)> {
    // `--position-mode none` alone means a network without positions.
    let inputs = a.inputs.unwrap_or(match a.position_mode {
        PositionMode::None => Inputs::Descriptors,
        _ => Inputs::Both,
    });
    let inputs_name = inputs
        .to_possible_value()
        .map_or_else(|| format!("{inputs:?}"), |v| v.get_name().to_string());
    if inputs.positions() && a.position_mode == PositionMode::None {
        bail!(
            "--position-mode none drops positions, but --inputs {inputs_name} feeds them: use \
             --inputs descriptors (or leave --inputs out)"
        );
    }
    if inputs.positions() && !has_positions {
        bail!(
            "--inputs {inputs_name} needs --positions CSV (one x,y row per reference frame); \
             without positions pass --inputs descriptors (or --position-mode none)"
        );
    }
    let mode = if inputs.positions() {
        a.position_mode
    } else {
        PositionMode::None
    };
    Ok((inputs, inputs_name, mode))
}

/// The training hyper-parameters the options set.
fn train_params(a: &Args) -> TrainParams {
    TrainParams {
        tw: a.tw,
        epochs: a.epochs,
        adam: AdamParams {
            lr: a.lr,
            weight_decay: a.weight_decay,
            ..Default::default()
        },
        plateau: PlateauParams {
            maximize: matches!(a.monitor, Monitor::Top1),
            factor: a.lr_factor,
            patience: a.lr_patience,
            min_lr: a.min_lr,
            ..Default::default()
        },
        batch_size: a.batch_size,
        batch_block: a.batch_block,
        seed: a.seed,
        checkpoint_every: a.checkpoint_every,
        engine: a.engine,
        augment: Augment {
            speed: a.augment_speed,
            noise: a.augment_noise,
            drift: a.augment_drift,
            unit: a.augment_unit,
        },
        stop_at_top1: a.stop_at_top1,
    }
}

/// The record's `"inputs"`: the input files and their SHA-256 (part of the
/// resume fingerprint).
fn input_files(a: &Args) -> Result<serde_json::Value> {
    let mut inputs = serde_json::json!({
        "reference": a.reference,
        "reference_sha256": spl_core::sha256_file(&a.reference)?,
    });
    if let Some(p) = &a.positions {
        inputs["positions"] = serde_json::json!(p);
        inputs["positions_sha256"] = serde_json::json!(spl_core::sha256_file(p)?);
    }
    Ok(inputs)
}

/// The epoch progress bar (hidden with --quiet).
fn progress_bar(a: &Args) -> ProgressBar {
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(a.epochs)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} epochs [{elapsed_precise}<{eta_precise}] {msg}",
        )
        .expect("valid template"),
    );
    bar
}

/// One line on how the trained network names its own windows.
fn describe_fit(f: &spl_model::Fit) -> String {
    let mut s = format!(
        "on its own {} windows after training: top-1 {:.4}",
        f.windows, f.top1
    );
    if let (Some(still), Some(moving)) = (f.still_windows, f.top1_moving) {
        s.push_str(&format!(
            "; {moving:.4} on the {} whose positions change ({still} windows stand still: \
             one place each, told apart by their images alone)",
            f.windows - still
        ));
    }
    s
}
