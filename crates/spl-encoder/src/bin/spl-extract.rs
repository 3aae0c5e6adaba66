//! spl-extract: images → VGG16-NetVLAD (or any TorchScript network's)
//! descriptors (`.npy` + JSON sidecar).

use anyhow::{bail, Context, Result};
use clap::{Parser, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use spl_encoder::extract::{self, ExtractOptions};
use spl_encoder::shard::{self, ShardSpec};
use spl_encoder::{
    resolve_precision, weights, Bayer, FrontEnd, Normalise, PrecisionChoice, Resize, Shard,
    TorchScript,
};
use spl_torch::DeviceChoice;
use std::path::PathBuf;

/// Encode route images with a frozen VGG16-NetVLAD network (--weights), or
/// with any TorchScript descriptor network (--model).
///
/// Writes OUT (float32 [N, D] .npy, one row per image, in natural sort order of
/// the file names for --images, or list order for --list) and a JSON sidecar
/// beside it (OUT with .json: image names in row order, `frames` (each row's
/// index in the input list, which differs from the row number once --skip-bad
/// left an image out), weights id and sha256, preprocessing (resize, Bayer
/// demosaic), precision and why, device and CPU, timings). Finished batches are
/// kept in OUT.partial/ so an interrupted run resumes where it stopped; a batch
/// whose images changed since (size, modification time, inode) is computed
/// again.
///
/// Across machines: each of N jobs runs `--shard I/N` (I = 0 … N−1) with its own
/// OUT, and `spl-data merge --out ALL.npy SHARD.npy…` joins their outputs into the
/// file one unsharded run writes (README: "Extraction on many machines").
#[derive(Parser, Debug)]
#[command(version, about, long_about)]
struct Args {
    /// Weights manifest (NAME.json beside NAME.safetensors); see models/README.md.
    #[arg(long, env = "SPL_WEIGHTS")]
    weights: Option<PathBuf>,
    /// A traced or scripted TorchScript network (torch.jit.trace/script(..).save) to use instead
    /// of VGG16-NetVLAD: fed [B, 3, H, W] float32 batches (--size, --resize, --normalise), it
    /// must return one float tensor [B, D]. Not with --weights (SPL_WEIGHTS is then ignored).
    #[arg(long, value_name = "NET.pt")]
    model: Option<PathBuf>,
    /// With --model: the input normalisation. imagenet: RGB in [0, 1] minus the ImageNet mean,
    /// over its std; caffe-bgr: BGR in 0..255 minus the Caffe VGG mean; none: RGB in [0, 1];
    /// MEAN,STD or R,G,B,R,G,B (three means, three stds) on RGB in [0, 1].
    #[arg(long, default_value = "imagenet", requires = "model")]
    normalise: Normalise,
    /// With --model: scale each output row to unit L2 norm.
    #[arg(long, requires = "model")]
    l2_normalise: bool,
    /// Folder of images (png, jpg, jpeg; hidden files skipped), taken in natural order of names.
    #[arg(long, conflicts_with = "list", required_unless_present = "list")]
    images: Option<PathBuf>,
    /// Text file with one image path per line (relative to the list's folder), in row order.
    #[arg(long)]
    list: Option<PathBuf>,
    /// Output descriptors (.npy); the sidecar goes beside it with .json.
    #[arg(long, short)]
    out: PathBuf,
    /// How images are resized: exact SIZE×SIZE (the paper), shorter side to SIZE keeping the
    /// aspect ratio, or native size.
    #[arg(long, value_enum, default_value_t = ResizeMode::Exact)]
    resize: ResizeMode,
    /// Target size in pixels for --resize exact / shorter-side.
    #[arg(long, default_value_t = 224)]
    size: u32,
    /// The images are raw Bayer mosaics (single-channel 8- or 16-bit) with this pattern, the
    /// colours of the top-left 2×2 cell in reading order (Oxford RobotCar's stereo camera: gbrg):
    /// each is demosaiced bilinearly at full resolution before the resize. Default: none, images
    /// are read as stored. A colour image with --bayer is an error naming it.
    #[arg(long, value_enum)]
    bayer: Option<Bayer>,
    /// Images per forward pass.
    #[arg(long, default_value_t = 8)]
    batch_size: usize,
    /// Numerical precision of the CNN trunk (bf16 uses channels-last oneDNN kernels; NetVLAD and
    /// whitening stay float32; with --model the whole module runs in bf16). auto: bf16 on CUDA and on CPUs with AMX or AVX512-BF16, where it
    /// is several times faster, fp32 elsewhere (bf16 without that hardware is emulated and was 6-9x
    /// slower than fp32 on an AVX2-only CPU). The sidecar records the choice and why.
    #[arg(long, value_enum, default_value_t = PrecisionChoice::Auto)]
    precision: PrecisionChoice,
    /// Where the network runs: auto picks CUDA when the libtorch in use has it and a GPU is visible.
    #[arg(long, value_enum, default_value_t = DeviceChoice::Auto)]
    device: DeviceChoice,
    /// libtorch CPU threads, at least 1 (default: libtorch's choice, usually the core count).
    #[arg(long, value_parser = spl_torch::parse_threads)]
    threads: Option<usize>,
    /// Skip unreadable or corrupt images (listed in the sidecar) instead of stopping.
    #[arg(long)]
    skip_bad: bool,
    /// Encode only the I-th of N contiguous slices of the images, counted from 0: 0/4, 1/4,
    /// 2/4, 3/4 (Slurm: --array=0-3 with --shard $SLURM_ARRAY_TASK_ID/4; a Kubernetes indexed
    /// Job: --shard $JOB_COMPLETION_INDEX/4; GNU parallel: --shard {}/4 ... ::: 0 1 2 3).
    /// Slices end on batch boundaries (--batch-size), so each shard's batches are an unsharded
    /// run's and the joined file equals that run's byte for byte on the same kind of machine;
    /// there can be at most as many shards as batches. Rows are still numbered by frame of the
    /// whole list (sidecar `frames`); the sidecar's `shard` records I, N, the slice's first and
    /// last frame, the list's length and its sha256 (of the names relative to the --images
    /// folder or the --list's folder), which `spl-data merge` checks. Each shard resumes on its
    /// own (OUT.partial/). With --skip-bad, a shard whose every image is unreadable writes no
    /// rows (the merge counts its frames as skipped).
    #[arg(long, value_name = "I/N", value_parser = spl_encoder::shard::parse_shard)]
    shard: Option<Shard>,
    /// Overwrite existing outputs, and discard a partial run made with other settings.
    #[arg(long)]
    force: bool,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ResizeMode {
    Exact,
    ShorterSide,
    Native,
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> Result<()> {
    let (args, settings) = spl_core::record::parse_args::<Args>();
    let mut record = spl_core::record::RunRecord::start("spl-extract", env!("CARGO_PKG_VERSION"))
        .with_settings(settings);
    let (device, rt) = spl_torch::init(args.device, args.threads).map_err(anyhow::Error::msg)?;
    spl_torch::fill_record(&mut record, &rt);
    record.resolve("threads", rt.threads);
    eprintln!(
        "spl-extract: device {} (libtorch {}, {} threads), CPU {}",
        rt.device,
        rt.libtorch_version.as_deref().unwrap_or("?"),
        rt.threads,
        rt.cpu.summary()
    );
    let precision = resolve_precision(args.precision, device.is_cuda(), &rt.cpu);
    eprintln!("spl-extract: precision {}", precision.reason);
    if let Some(w) = &precision.warning {
        eprintln!("spl-extract: warning: {w}");
    }
    let resize = resize_of(&args)?;
    let images = images_of(&args, resize)?;
    let shard = args.shard.map(|shard| ShardSpec {
        shard,
        list_sha256: shard::list_sha256(&images, list_base(&args)),
    });
    let mut net = load_network(&args, device)?;
    if let Net::TorchScript(t) = &net {
        record.resolve("weights_id", t.id());
        record.resolve("model_sha256", &t.sha256);
    }
    record.resolve("precision", precision.used);
    record.resolve("precision_reason", &precision.reason);
    record.resolve("resize", resize);
    record.resolve("images", images.len());
    let opts = ExtractOptions {
        batch_size: args.batch_size,
        resize,
        precision: precision.used,
        precision_reason: precision.reason.clone(),
        bayer: args.bayer,
        skip_bad: args.skip_bad,
        force: args.force,
        shard,
        record: Some(record),
    };
    let bar = progress_bar(args.quiet, images.len());
    let out_what = match &args.shard {
        Some(s) => format!("shard {s} of the {} images", images.len()),
        None => format!("{} images", images.len()),
    };
    let runtime = serde_json::to_value(&rt)?;
    let mut front = match &mut net {
        Net::Native(l) => FrontEnd::Native(l),
        Net::TorchScript(t) => FrontEnd::TorchScript(t),
    };
    let sidecar = extract::extract_with(
        &mut front,
        &images,
        &args.out,
        &opts,
        device,
        runtime,
        &mut |done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64)
        },
    )
    .with_context(|| format!("extracting to {}", args.out.display()))?;
    bar.finish_and_clear();
    if sidecar.timings.recomputed_batches > 0 {
        eprintln!(
            "spl-extract: {} batch(es) of the interrupted run computed again: their images changed",
            sidecar.timings.recomputed_batches
        );
    }
    if let Some(s) = &sidecar.shard {
        eprintln!(
            "spl-extract: {out_what}: frames {} to {}",
            s.first_frame, s.last_frame
        );
    }
    eprintln!(
        "spl-extract: wrote {} ({} × {}), {} skipped, {:.1} images/s; sidecar {}",
        args.out.display(),
        sidecar.rows,
        sidecar.dim,
        sidecar.skipped.len(),
        sidecar.timings.images_per_second,
        extract::sidecar_path(&args.out).display()
    );
    Ok(())
}

/// `--resize` and `--size`, checked.
fn resize_of(args: &Args) -> Result<Resize> {
    let resize = match args.resize {
        ResizeMode::Exact => Resize::Exact {
            width: args.size,
            height: args.size,
        },
        ResizeMode::ShorterSide => Resize::ShorterSide { size: args.size },
        ResizeMode::Native => Resize::Native,
    };
    resize.check()?;
    Ok(resize)
}

/// The images of `--images` or `--list`, after checking `--out`; says when
/// `--resize exact` squashes them (their first one stands for all).
fn images_of(args: &Args, resize: Resize) -> Result<Vec<std::path::PathBuf>> {
    let images = match (&args.images, &args.list) {
        (Some(dir), _) => spl_core::images::list_images(dir)?,
        (None, Some(list)) => spl_core::images::read_list(list)?,
        _ => bail!("give --images DIR or --list FILE"),
    };
    // Say when --resize exact squashes the images (their first one stands for all).
    if let Some(first) = images.first() {
        if let Ok((w, h)) = image::image_dimensions(first) {
            let change = resize.aspect_change(w, h);
            if change > 0.10 {
                eprintln!(
                    "spl-extract: warning: --resize exact {s}x{s} changes the aspect ratio of \
                     {} ({w}x{h}) by {:.0} %; --resize shorter-side keeps it",
                    first.display(),
                    change * 100.0,
                    s = args.size
                );
            }
        }
    }
    if args.out.extension().is_none_or(|e| e != "npy") {
        bail!(
            "--out {}: the descriptor file must end in .npy",
            args.out.display()
        );
    }
    Ok(images)
}

/// The folder that `--images` or `--list` names images relative to (for
/// the list's sha256 of a shard).
fn list_base(args: &Args) -> &std::path::Path {
    match (&args.images, &args.list) {
        (Some(dir), _) => dir,
        (None, Some(list)) => list.parent().unwrap_or(std::path::Path::new("")),
        _ => std::path::Path::new(""),
    }
}

/// The network: ours or a TorchScript one.
enum Net {
    Native(Box<weights::Loaded>),
    TorchScript(Box<TorchScript>),
}

/// Whether `--weights` was given on the command line (not only by
/// `SPL_WEIGHTS`).
fn weights_on_command_line() -> bool {
    std::env::args_os().skip(1).any(|a| {
        let a = a.to_string_lossy();
        a == "--weights" || a.starts_with("--weights=")
    })
}

/// The network of `--model`, or else of `--weights` (or `SPL_WEIGHTS`), on
/// `device`.
fn load_network(args: &Args, device: tch::Device) -> Result<Net> {
    let Some(model) = &args.model else {
        return Ok(Net::Native(Box::new(load_weights(args, device)?)));
    };
    if weights_on_command_line() {
        bail!(
            "--weights and --model are exclusive: --weights loads VGG16-NetVLAD weights, --model \
             a TorchScript network that replaces it; give one"
        );
    }
    let t = TorchScript::load(model, device, args.normalise.clone(), args.l2_normalise)
        .with_context(|| format!("loading TorchScript model {}", model.display()))?;
    eprintln!(
        "spl-extract: TorchScript model {} ({}; NOT VGG16-NetVLAD)",
        model.display(),
        t.id()
    );
    Ok(Net::TorchScript(Box::new(t)))
}

/// The encoder weights of `--weights` (or `SPL_WEIGHTS`) on `device`, said
/// when they are not the paper's.
fn load_weights(args: &Args, device: tch::Device) -> Result<weights::Loaded> {
    let Some(weights_path) = &args.weights else {
        bail!(
            "no encoder weights: pass --weights NAME.json or set SPL_WEIGHTS (or --model NET.pt \
             for a TorchScript network). `make weights` builds the offline default, \
             models/built/offline-imagenet-vgg16-netvlad8-gp-dayright.json (not the paper's \
             weights; models/README.md lists the others)"
        );
    };
    let loaded = weights::load(weights_path, device)
        .with_context(|| format!("loading weights {}", weights_path.display()))?;
    if !loaded.manifest.paper_weights {
        eprintln!(
            "spl-extract: weights {:?} are NOT the paper's weights: {}",
            loaded.manifest.id, loaded.manifest.description
        );
    }
    Ok(loaded)
}

/// A progress bar over `n` images (hidden with `--quiet`).
fn progress_bar(quiet: bool, n: usize) -> ProgressBar {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(n as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} images ({per_sec}, eta {eta})",
        )
        .expect("valid template"),
    );
    bar
}
