//! spl-weights: make and check encoder weight files.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use spl_encoder::fit::{fit_netvlad, FitParams};
use spl_encoder::weights::{self, Manifest, MANIFEST_FORMAT};
use spl_encoder::{EncoderConfig, InputNorm, Resize};
use spl_torch::DeviceChoice;
use std::path::PathBuf;

/// Make and check VGG16-NetVLAD weight files (safetensors + JSON manifest).
#[derive(Parser, Debug)]
#[command(version, about, long_about)]
struct Args {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
#[allow(clippy::large_enum_variant)] // parsed once; boxing buys nothing
enum Cmd {
    /// Fit NetVLAD (and optionally PCA whitening) on reference images, on top of a trained VGG16
    /// trunk, and write OUT.safetensors + OUT.json.
    ///
    /// This is how the offline default weights are made: k-means on L2-normalised conv5_3
    /// locations (NetVLAD's own initialisation), α by NetVLAD's top-1/top-2 rule, and PCA
    /// whitening fitted on the same images. They are NOT the paper's (Pitts30k) weights.
    Fit(FitArgs),
    /// Load a weight file strictly (keys, shapes, finite values) and print what it is.
    Check {
        /// NAME.json or NAME.safetensors.
        weights: PathBuf,
    },
}

/// `spl-weights fit`'s options.
#[derive(clap::Args, Debug)]
struct FitArgs {
    /// Trunk tensors encoder.{0,2,...,28}.{weight,bias} (from scripts/convert_hed.py).
    #[arg(long)]
    trunk: PathBuf,
    /// Folder of reference images to fit on (natural order).
    #[arg(long)]
    images: PathBuf,
    /// Output path without extension.
    #[arg(long)]
    out: PathBuf,
    /// Weights id recorded with every descriptor.
    #[arg(long)]
    id: String,
    /// One sentence saying what the weights are.
    #[arg(long)]
    description: String,
    /// Free-form provenance of the trunk (package, file, sha256), recorded in the manifest.
    #[arg(long, default_value = "")]
    trunk_source: String,
    /// NetVLAD clusters K (descriptor dimension K·512 without whitening).
    #[arg(long, default_value_t = 8)]
    clusters: i64,
    /// Normalised conv5_3 locations sampled for k-means.
    #[arg(long, default_value_t = 20000)]
    samples: i64,
    /// k-means iterations at most.
    #[arg(long, default_value_t = 100)]
    iterations: usize,
    /// PCA whitening output dimension (needs fewer than the number of fitting images).
    #[arg(long)]
    whiten_dim: Option<i64>,
    /// Input normalisation of the trunk: Caffe BGR minus mean (HED) or ImageNet RGB.
    #[arg(long, value_enum, default_value_t = InputKind::CaffeBgr)]
    input: InputKind,
    /// BGR mean for --input caffe-bgr (default: HED's).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "104.00699,116.66877,122.67892"
    )]
    caffe_mean: Vec<f32>,
    /// Image size (exact square) used for fitting.
    #[arg(long, default_value_t = 224)]
    size: u32,
    #[arg(long, default_value_t = 8)]
    batch_size: usize,
    #[arg(long, default_value_t = 0)]
    seed: i64,
    #[arg(long, value_enum, default_value_t = DeviceChoice::Auto)]
    device: DeviceChoice,
    /// libtorch CPU threads, at least 1 (default: libtorch's choice, usually the core count).
    #[arg(long, value_parser = spl_torch::parse_threads)]
    threads: Option<usize>,
    /// Overwrite existing outputs.
    #[arg(long)]
    force: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum InputKind {
    CaffeBgr,
    ImagenetRgb,
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> Result<()> {
    let (args, settings) = spl_core::record::parse_args::<Args>();
    let record = spl_core::record::RunRecord::start("spl-weights", env!("CARGO_PKG_VERSION"))
        .with_settings(settings);
    match args.cmd {
        Cmd::Check { weights } => check(&weights),
        Cmd::Fit(a) => fit(a, record),
    }
}

/// `spl-weights check`: loads `w` strictly and prints what it is.
fn check(w: &std::path::Path) -> Result<()> {
    let (device, _) = spl_torch::init(DeviceChoice::Cpu, None).map_err(anyhow::Error::msg)?;
    let l = weights::load(w, device).with_context(|| format!("checking {}", w.display()))?;
    let m = &l.manifest;
    println!("id:            {}", m.id);
    println!("description:   {}", m.description);
    println!("paper weights: {}", m.paper_weights);
    println!("clusters:      {}", m.architecture.clusters);
    println!("whitening:     {:?}", m.architecture.whiten_dim);
    println!("descriptor:    {}-d", m.architecture.descriptor_dim());
    println!("input:         {:?}", m.input);
    println!(
        "tensors:       {} (all keys and shapes match, all values finite)",
        l.store.variables().len()
    );
    println!("sha256:        {}", spl_core::sha256_file(&l.weights_path)?);
    Ok(())
}

/// `spl-weights fit`: NetVLAD (and PCA whitening) fitted on a trunk and
/// reference images, written as OUT.safetensors + OUT.json.
fn fit(a: FitArgs, mut record: spl_core::record::RunRecord) -> Result<()> {
    let FitArgs {
        trunk,
        images,
        out,
        id,
        description,
        trunk_source,
        clusters,
        samples,
        iterations,
        whiten_dim,
        input,
        caffe_mean,
        size,
        batch_size,
        seed,
        device,
        threads,
        force,
    } = a;
    let name = out
        .file_name()
        .context("--out needs a file name")?
        .to_string_lossy()
        .into_owned();
    let weights_path = out.with_file_name(format!("{name}.safetensors"));
    let manifest_path = out.with_file_name(format!("{name}.json"));
    if !force && (manifest_path.exists() || weights_path.exists()) {
        bail!(
            "{} exists; pass --force to overwrite",
            manifest_path.display()
        );
    }
    let norm = match input {
        InputKind::ImagenetRgb => InputNorm::ImagenetRgb,
        InputKind::CaffeBgr => {
            let m: [f32; 3] = caffe_mean.as_slice().try_into().map_err(|_| {
                anyhow::anyhow!("--caffe-mean needs three values B,G,R, got {caffe_mean:?}")
            })?;
            InputNorm::CaffeBgr { mean: m }
        }
    };
    let (device, rt) = spl_torch::init(device, threads).map_err(anyhow::Error::msg)?;
    eprintln!("spl-weights: device {}", rt.device);
    spl_torch::fill_record(&mut record, &rt);
    record.resolve("threads", rt.threads);
    let trunk_tensors = weights::read_tensors(&trunk)?;
    weights::check_finite(&trunk, &trunk_tensors)?;
    let files = spl_core::images::list_images(&images)?;
    let params = FitParams {
        clusters,
        samples,
        iterations,
        whiten_dim,
        seed,
        batch_size,
        resize: Resize::Exact {
            width: size,
            height: size,
        },
    };
    let bar = indicatif::ProgressBar::new(files.len() as u64);
    let (tensors, report) = fit_netvlad(
        &trunk_tensors,
        &files,
        &norm,
        &params,
        device,
        &|stage, done, total| {
            bar.set_message(stage.to_string());
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        },
    )?;
    bar.finish_and_clear();
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    record.resolve("images", names.len());
    record.resolve("params", &params);
    let manifest = Manifest {
        format: MANIFEST_FORMAT.into(),
        id,
        description,
        paper_weights: false,
        architecture: EncoderConfig::vgg16(clusters, whiten_dim),
        input: norm,
        flatten: "cluster-major".into(),
        weights_file: format!("{name}.safetensors"),
        provenance: serde_json::json!({
            "made_by": "spl-weights fit",
            "trunk_file": trunk.display().to_string(),
            "trunk_sha256": spl_core::sha256_file(&trunk)?,
            "trunk_source": trunk_source,
            "fitted_on": {
                "folder": images.display().to_string(),
                "images": names.len(),
                "first": names.first(),
                "last": names.last(),
                "images_sha256": spl_core::images::digest(&files, spl_core::sha256_file)?,
            },
            "params": params,
            "report": report,
            "device": rt.device,
            "libtorch": rt.libtorch_version,
        }),
        record: Some(record),
    };
    weights::check_finite(&weights_path, &tensors)
        .context("the fit produced non-finite weights; nothing was written")?;
    weights::save(&manifest_path, &manifest, &tensors)?;
    eprintln!(
        "spl-weights: wrote {} ({}-d descriptors; k-means {} iterations, α = {:.2})",
        manifest_path.display(),
        manifest.architecture.descriptor_dim(),
        report.kmeans_iterations,
        report.alpha
    );
    Ok(())
}
