//! spl-extract: images → VGG16-NetVLAD descriptors (`.npy` + JSON sidecar).

use anyhow::{bail, Context, Result};
use clap::{Parser, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use spl_encoder::extract::{self, ExtractOptions};
use spl_encoder::{resolve_precision, weights, Bayer, PrecisionChoice, Resize};
use spl_torch::DeviceChoice;
use std::path::PathBuf;

/// Encode route images with a frozen VGG16-NetVLAD network.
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
#[derive(Parser, Debug)]
#[command(version, about, long_about)]
struct Args {
    /// Weights manifest (NAME.json beside NAME.safetensors); see models/README.md.
    #[arg(long, env = "SPL_WEIGHTS")]
    weights: Option<PathBuf>,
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
    /// whitening stay float32). auto: bf16 on CUDA and on CPUs with AMX or AVX512-BF16, where it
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
    let mut loaded = load_weights(&args, device)?;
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
        record: Some(record),
    };
    let bar = progress_bar(args.quiet, images.len());
    let runtime = serde_json::to_value(&rt)?;
    let sidecar = extract::extract(
        &mut loaded,
        &images,
        &args.out,
        &opts,
        device,
        runtime,
        &mut |done, _| bar.set_position(done as u64),
    )
    .with_context(|| format!("extracting to {}", args.out.display()))?;
    bar.finish_and_clear();
    if sidecar.timings.recomputed_batches > 0 {
        eprintln!(
            "spl-extract: {} batch(es) of the interrupted run computed again: their images changed",
            sidecar.timings.recomputed_batches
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

/// The encoder weights of `--weights` (or `SPL_WEIGHTS`) on `device`, said
/// when they are not the paper's.
fn load_weights(args: &Args, device: tch::Device) -> Result<weights::Loaded> {
    let Some(weights_path) = &args.weights else {
        bail!(
            "no encoder weights: pass --weights NAME.json or set SPL_WEIGHTS. `make weights` \
             builds the offline default, models/built/offline-imagenet-vgg16-netvlad8-gp-dayright.json \
             (not the paper's weights; models/README.md lists the others)"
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
