//! `spl`: the command-line entry point of the workspace.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use spl_cli::settings::Settings;
use spl_cli::stage::StageCache;
use spl_cli::tools::{Device, Precision};
use std::path::PathBuf;

// Nordland's training schedule, chosen by measurement
// (docs/results/nordland-training.md). 25 epochs is where SPL and BL name
// 0.99 of the windows in which the train moves (20 leave 0.983), and it fits
// `make reproduce`'s 30 minutes on the 2-core machine since the build and the
// sweeps' SAD got faster (a fresh clone at 20 epochs took 24.2 minutes).
const NORDLAND_EPOCHS: usize = 25;
const NORDLAND_BATCH: usize = 64;
const NORDLAND_BATCH_BLOCK: usize = 1;
const NORDLAND_LR: f64 = 3e-3;
const NORDLAND_POSITION_WEIGHT: f64 = 30.0;
const NORDLAND_STOP_AT_TOP1: f64 = 0.99;

/// Sequential Place Learning (Chancán & Milford) in Rust.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Run the paper's experiments on the data present and write one report.
    ///
    /// Default (no network): Gardens Point with the given encoder weights —
    /// descriptors of day_left, day_right, night_right; SPL, the DeepSeqSLAM
    /// baseline and the ablations trained on day_left and day_right; D-L→N-R,
    /// D-R→D-L, D-R→N-R localised; pairwise, SeqSLAM, Delta, HMM, ABLE, OPR, ISM,
    /// VPR, MCN and the fusion filter on
    /// the same descriptors — and Nordland 64×32 summer→winter (pixel front-end),
    /// Table VI timing. When their data is present (data/README.md), the same
    /// NetVLAD pipeline also runs Nordland full-frame summer→fall, Oxford
    /// RobotCar overcast→sunlight and overcast→night, and St Lucia 190809_0845
    /// → the paper's 8 query traversals (4,000 frames, 20 m by GPS). Every
    /// missing experiment is listed as skipped, saying what is missing. Writes
    /// OUT/RUN/REPORT.md; stages are cached in OUT/cache/ by the hash of their
    /// inputs, so a second run reuses them and an interrupted one resumes.
    Reproduce(ReproduceArgs),
    /// Your own route: two folders of images (or two files of descriptors) to one report.
    ///
    /// Extracts VGG16-NetVLAD descriptors of both folders (images in natural
    /// order of their names) — or reads them from --reference-descriptors and
    /// --query-descriptors (.npy [frames × D], float32 or float64; every row
    /// checked finite and non-zero), and then runs the methods on pixels only
    /// when the folders are given too — trains the learned models the inputs allow on
    /// the reference (SPL, the DeepSeqSLAM baseline and the ablations when
    /// both sides have positions; SPL on descriptors alone otherwise),
    /// localises the query, runs every classical method (pairwise, SeqSLAM,
    /// Delta Descriptors, HMM, ABLE, OPR, ISM, VPR, MCN) on the same descriptors, evaluates
    /// them together and writes OUT/RUN/REPORT.md with the table, the
    /// precision-recall curves and the qualitative strip. Ground truth: query
    /// image j shows reference image j within --tolerance frames (default 2,
    /// stated in the report), a --ground-truth file (VPR-Bench .npy or
    /// query,reference CSV), or --radius metres from the positions. The same
    /// cached stages as `spl reproduce` (OUT/cache/), so a second run reuses
    /// them. Relative paths are read against the current folder. What depends
    /// on the number of images is checked before any work: each side needs 2;
    /// a method whose sequence (TW, SeqSLAM's ds, Delta's L) is longer than the
    /// route is listed as skipped with why, and every other one still runs.
    ///
    /// Example: spl run --reference route/day --query route/night --out results
    Run(RunArgs),
}

/// The options `spl run` shares with `spl reproduce`.
#[derive(clap::Args, Debug)]
struct Common {
    /// Output folder: OUT/RUN/REPORT.md and the stage cache OUT/cache/.
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Run name (default: the UTC start time).
    #[arg(long)]
    run: Option<String>,
    /// Encoder weights manifest (NAME.json beside NAME.safetensors).
    #[arg(
        long,
        env = "SPL_WEIGHTS",
        default_value = "models/built/offline-imagenet-vgg16-netvlad8-gp-dayright.json"
    )]
    weights: PathBuf,
    /// Folder holding spl-extract, spl-train, spl-localize, spl-match, spl-eval (default: next to `spl`).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
    /// Parallel jobs (default: the number of cores; at least 1).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=256))]
    jobs: Option<u32>,
    /// Threads per job (libtorch / rayon; at least 1). One thread per job and one job per core is fastest on a busy machine.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=256))]
    threads_per_job: u32,
    /// Device for extraction, training and localisation.
    #[arg(long, value_enum, default_value_t = Device::Auto)]
    device: Device,
    /// Encoder precision. Unlike spl-extract (default auto), the default is fp32 so that a
    /// report made on an AMX machine and one made on an AVX2-only machine agree.
    #[arg(long, value_enum, default_value_t = Precision::Fp32)]
    precision: Precision,
    /// TW (paper: 10).
    #[arg(long, default_value_t = 10)]
    tw: usize,
    /// Print the plan (stages, cached or not, skipped experiments) and stop.
    #[arg(long)]
    dry_run: bool,
    /// With --dry-run: under each stage, what its key was computed from and the command it runs.
    #[arg(long, requires = "dry_run")]
    show_commands: bool,
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// Reference traversal: a folder of images (.png, .jpg, .jpeg; natural order of names).
    #[arg(
        long,
        value_name = "DIR",
        required_unless_present = "reference_descriptors",
        requires = "query"
    )]
    reference: Option<PathBuf>,
    /// Query traversal: a folder of images, as --reference.
    #[arg(
        long,
        value_name = "DIR",
        required_unless_present = "query_descriptors",
        requires = "reference"
    )]
    query: Option<PathBuf>,
    /// Reference descriptors instead of extracting them: a .npy [frames × D] of float32 or
    /// float64, one row per frame (any D). With --reference/--query beside them, the image
    /// counts must equal the rows, and the methods on pixels run too.
    #[arg(long, value_name = "FILE", requires = "query_descriptors")]
    reference_descriptors: Option<PathBuf>,
    /// Query descriptors, as --reference-descriptors (the same D).
    #[arg(long, value_name = "FILE", requires = "reference_descriptors")]
    query_descriptors: Option<PathBuf>,
    /// Reference positions: one x,y row per reference image (CSV, header optional; or .npy
    /// [frames × 2]). With --query-positions, SPL and the baseline run too.
    #[arg(long, value_name = "FILE", requires = "query_positions")]
    reference_positions: Option<PathBuf>,
    /// Query positions, as --reference-positions.
    #[arg(long, value_name = "FILE", requires = "reference_positions")]
    query_positions: Option<PathBuf>,
    /// Positions are latitude,longitude in degrees (projected to local metres).
    #[arg(long, requires = "reference_positions")]
    lat_lon: bool,
    /// Extract with this TorchScript descriptor network (a traced or scripted `.pt` taking
    /// [B, 3, 224, 224] and returning [B, D]; `spl-extract --model`) instead of VGG16-NetVLAD
    /// (--weights is then not read).
    #[arg(long, value_name = "NET.pt", conflicts_with = "reference_descriptors")]
    model: Option<PathBuf>,
    /// With --model: its input normalisation (imagenet, caffe-bgr, none, or MEAN,STD /
    /// R,G,B,R,G,B on RGB in [0, 1]; `spl-extract --normalise`).
    #[arg(
        long,
        value_name = "NORM",
        default_value = "imagenet",
        requires = "model"
    )]
    normalise: String,
    /// With --model: scale each descriptor to unit L2 norm.
    #[arg(long, requires = "model")]
    l2_normalise: bool,
    /// Ground truth: the correct references of each query, as VPR-Bench's ground_truth_new.npy
    /// or a query,reference CSV (several rows per query allowed). Exactly those count unless
    /// --tolerance widens them.
    #[arg(long, value_name = "FILE", conflicts_with = "radius")]
    ground_truth: Option<PathBuf>,
    /// Frames of tolerance: query image j shows reference image j, a match within N frames is
    /// correct (default 2 without --ground-truth; the report states it). With --ground-truth,
    /// widens each listed reference by N frames.
    #[arg(long, value_name = "N", conflicts_with = "radius")]
    tolerance: Option<usize>,
    /// Ground truth by position: a match within this many metres of the query is correct
    /// (needs both positions files).
    #[arg(long, value_name = "METRES", requires = "reference_positions")]
    radius: Option<f64>,
    /// Training epochs of the learned models (the paper: 200 for ~200 frames).
    #[arg(long, default_value_t = 200)]
    epochs: usize,
    #[command(flatten)]
    common: Common,
}

#[derive(clap::Args, Debug)]
struct ReproduceArgs {
    /// Training epochs on Gardens Point (paper: 200).
    #[arg(long, default_value_t = 200)]
    gp_epochs: usize,
    /// Training epochs on Nordland, at most (with the default mini-batches, lr and position weight
    /// SPL and BL name 0.99 of the windows in which the train moves after 25, 0.983 after 20; the
    /// paper's full-batch schedule needs thousands: docs/results/nordland-training.md).
    #[arg(long, default_value_t = NORDLAND_EPOCHS)]
    nordland_epochs: usize,
    /// Windows per mini-batch on Nordland (0 = all windows, the paper's full batch). Mini-batches
    /// cost more per epoch: the per-frame input products are shared only within a batch.
    #[arg(long, default_value_t = NORDLAND_BATCH)]
    nordland_batch: usize,
    /// Shuffle Nordland's mini-batches in runs of this many consecutive windows (0 or 1 = single
    /// windows, the default). Runs of 8 make an epoch of SPL 1.85× cheaper but cost winter AUC,
    /// most of all for SPL-positions-only (docs/results/nordland-training.md).
    #[arg(long, default_value_t = NORDLAND_BATCH_BLOCK)]
    nordland_batch_block: usize,
    /// Adam learning rate on Nordland (paper: 1e-3).
    #[arg(long, default_value_t = NORDLAND_LR)]
    nordland_lr: f64,
    /// Weight w on the standardised GPS positions on Nordland (paper: 500; see docs/results/nordland-training.md
    /// for why the default differs).
    #[arg(long, default_value_t = NORDLAND_POSITION_WEIGHT)]
    nordland_position_weight: f64,
    /// Stop a Nordland training before --nordland-epochs once its training top-1 reaches this
    /// fraction (0 = train every epoch, the paper's way).
    #[arg(long, default_value_t = NORDLAND_STOP_AT_TOP1)]
    nordland_stop_at_top1: f64,
    /// Training epochs on the datasets beyond the mirror, when present: Nordland full frames
    /// (3,577), Oxford RobotCar (1,000) and St Lucia (4,000 frames). The paper: 200 epochs for
    /// ~200 frames, up to 3,000 for 35K frames. Nordland full frames also take --nordland-batch.
    #[arg(long, default_value_t = 200)]
    large_epochs: usize,
    /// Frame tolerance of the single-tolerance metrics (Tables IV, V).
    #[arg(long, default_value_t = 2)]
    tolerance: usize,
    /// Also time a synthetic 35,768-frame route (Table VI; long, ~5 GB of temporary files).
    #[arg(long)]
    full: bool,
    /// Skip Gardens Point.
    #[arg(long)]
    skip_gardens_point: bool,
    /// Skip Nordland (the 64×32 summer→winter and, when present, full-frame summer→fall).
    #[arg(long)]
    skip_nordland: bool,
    /// Skip Oxford RobotCar (run only when its data is present).
    #[arg(long)]
    skip_oxford: bool,
    /// Skip St Lucia (run only when its data is present).
    #[arg(long)]
    skip_st_lucia: bool,
    /// Skip the Table VI timing.
    #[arg(long)]
    skip_timing: bool,
    /// Skip the query-perturbation sweeps (position noise, drift, speed changes) and the
    /// robustness-trained SPL models they compare.
    #[arg(long)]
    skip_sweeps: bool,
    /// Also draw the paper's AUC-against-TW figure on Gardens Point D-L→N-R: SPL and SPL on
    /// descriptors only trained at each of these TWs (comma-separated, e.g. 1,2,4,6,8,10,12,14,16,18).
    #[arg(long, value_delimiter = ',', value_name = "TW,...")]
    tw_sweep: Vec<usize>,
    #[command(flatten)]
    common: Common,
}

fn main() {
    if let Err(e) = real_main() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn real_main() -> Result<()> {
    let (cli, options) = spl_core::record::parse_args::<Cli>();
    match cli.command {
        Cmd::Reproduce(a) => reproduce(a, options),
        Cmd::Run(a) => route(a, options),
    }
}

/// `path` made absolute against the current folder, the error naming `flag`.
fn absolute(flag: &str, path: &std::path::Path) -> Result<PathBuf> {
    std::path::absolute(path).with_context(|| format!("{flag} {}", path.display()))
}

/// Every path `c` names, made absolute: the stages run tools in folders of
/// their own and write lists of files that outlive this folder.
fn absolute_common(c: &mut Common) -> Result<()> {
    c.out = absolute("--out", &c.out)?;
    c.weights = absolute("--weights", &c.weights)?;
    if let Some(b) = &c.bin_dir {
        c.bin_dir = Some(absolute("--bin-dir", b)?);
    }
    Ok(())
}

/// `spl run`.
fn route(mut a: RunArgs, options: serde_json::Value) -> Result<()> {
    use spl_cli::experiments::route::{Route, RouteTruth, Side, DEFAULT_TOLERANCE};
    // Resolved once, at planning: relative folders are the README's own example.
    absolute_common(&mut a.common)?;
    for (flag, p) in [
        ("--reference", &mut a.reference),
        ("--query", &mut a.query),
        ("--reference-descriptors", &mut a.reference_descriptors),
        ("--query-descriptors", &mut a.query_descriptors),
        ("--reference-positions", &mut a.reference_positions),
        ("--query-positions", &mut a.query_positions),
        ("--ground-truth", &mut a.ground_truth),
        ("--model", &mut a.model),
    ] {
        if let Some(path) = p.as_mut() {
            *path = absolute(flag, path)?;
        }
    }
    let c = &a.common;
    let record = spl_core::record::RunRecord::start("spl run", env!("CARGO_PKG_VERSION"))
        .with_settings(options);
    if c.tw < 2 {
        anyhow::bail!("--tw {} must be at least 2", c.tw);
    }
    if let Some(m) = a.radius.filter(|m| !(m.is_finite() && *m > 0.0)) {
        anyhow::bail!("--radius {m}: must be a positive number of metres");
    }
    let truth = match (&a.ground_truth, a.radius) {
        (Some(p), _) => RouteTruth::File {
            path: p.clone(),
            tolerance: a.tolerance,
        },
        (None, Some(m)) => RouteTruth::Radius(m),
        (None, None) => RouteTruth::Tolerance(a.tolerance.unwrap_or(DEFAULT_TOLERANCE)),
    };
    let r = Route {
        reference: Side {
            images: a.reference.clone(),
            descriptors: a.reference_descriptors.clone(),
            positions: a.reference_positions.clone(),
        },
        query: Side {
            images: a.query.clone(),
            descriptors: a.query_descriptors.clone(),
            positions: a.query_positions.clone(),
        },
        truth,
        lat_lon: a.lat_lon,
        model: a
            .model
            .clone()
            .map(|m| (m, a.normalise.clone(), a.l2_normalise)),
    };
    let mut s = settings(c);
    s.large_epochs = a.epochs;
    s.gp_epochs = a.epochs;
    // The tables' single tolerance is the one the evaluation applies.
    s.tolerance = r.truth.frame_tolerance();
    let cache = cache(c)?.for_command("spl run");
    let plan = spl_cli::experiments::route::build(&cache, &s, &r, c.dry_run)
        .context("planning the route")?;
    execute(
        &cache,
        &s,
        &plan,
        c,
        record,
        spl_cli::run_report::write_route,
    )
}

/// The settings of `c` (both commands), the rest at `spl reproduce`'s
/// defaults with every dataset, sweep and timing off.
fn settings(c: &Common) -> Settings {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    Settings {
        weights: c.weights.clone(),
        tw: c.tw,
        gp_epochs: 200,
        nordland_epochs: NORDLAND_EPOCHS,
        nordland_schedule: spl_cli::tools::Schedule::PAPER,
        large_epochs: 200,
        tolerance: 2,
        jobs: c.jobs.map_or(cores, |j| j as usize),
        threads_per_job: c.threads_per_job as usize,
        device: c.device,
        precision: c.precision,
        full: false,
        gardens_point: false,
        nordland: false,
        oxford: false,
        st_lucia: false,
        timing: false,
        sweeps: false,
        tw_sweep: Vec::new(),
    }
}

/// The stage cache of `c`: OUT/cache/, the tools from --bin-dir or beside `spl`.
fn cache(c: &Common) -> Result<StageCache> {
    let bin_dir = match &c.bin_dir {
        Some(d) => d.clone(),
        None => StageCache::default_bin_dir()?,
    };
    Ok(StageCache::new(bin_dir, c.out.join("cache")))
}

/// A report writer: `spl reproduce`'s or `spl run`'s.
type WriteReport = fn(
    &StageCache,
    &Settings,
    &spl_cli::plan::Plan,
    &std::path::Path,
    &spl_cli::run_report::RunInfo,
) -> Result<PathBuf>;

fn reproduce(mut a: ReproduceArgs, options: serde_json::Value) -> Result<()> {
    absolute_common(&mut a.common)?;
    if let Some(tw) = a.tw_sweep.iter().find(|&&t| t == 0) {
        anyhow::bail!("--tw-sweep {tw}: every TW must be at least 1");
    }
    if !(a.nordland_lr.is_finite() && a.nordland_lr > 0.0) {
        anyhow::bail!("--nordland-lr {}: must be a positive number", a.nordland_lr);
    }
    let w = a.nordland_position_weight;
    if !(w.is_finite() && w > 0.0) {
        anyhow::bail!("--nordland-position-weight {w}: must be a positive number");
    }
    if !(0.0..=1.0).contains(&a.nordland_stop_at_top1) {
        anyhow::bail!(
            "--nordland-stop-at-top1 {}: must be a fraction in [0, 1] (0 = off)",
            a.nordland_stop_at_top1
        );
    }
    let c = &a.common;
    let record = spl_core::record::RunRecord::start("spl reproduce", env!("CARGO_PKG_VERSION"))
        .with_settings(options);
    let s = Settings {
        gp_epochs: a.gp_epochs,
        nordland_epochs: a.nordland_epochs,
        nordland_schedule: spl_cli::tools::Schedule {
            batch: (a.nordland_batch > 0).then_some(a.nordland_batch),
            batch_block: (a.nordland_batch_block > 1).then_some(a.nordland_batch_block),
            lr: Some(a.nordland_lr),
            position_weight: Some(a.nordland_position_weight),
            stop_at_top1: (a.nordland_stop_at_top1 > 0.0).then_some(a.nordland_stop_at_top1),
        },
        large_epochs: a.large_epochs,
        tolerance: a.tolerance,
        full: a.full,
        gardens_point: !a.skip_gardens_point,
        nordland: !a.skip_nordland,
        oxford: !a.skip_oxford,
        st_lucia: !a.skip_st_lucia,
        timing: !a.skip_timing,
        sweeps: !a.skip_sweeps,
        tw_sweep: a.tw_sweep.clone(),
        ..settings(c)
    };
    if s.tw < 2 {
        anyhow::bail!("--tw {} must be at least 2", s.tw);
    }
    let cache = cache(c)?;
    let plan =
        spl_cli::experiments::build(&cache, &s, c.dry_run).context("planning the experiments")?;
    execute(&cache, &s, &plan, c, record, spl_cli::run_report::write)
}

/// A command as one line, each word quoted where a shell would need it.
fn shell_words(c: &std::process::Command) -> String {
    let quote = |w: &std::ffi::OsStr| {
        let w = w.to_string_lossy();
        let plain = |ch: char| ch.is_ascii_alphanumeric() || "-_./=:,+@%".contains(ch);
        if !w.is_empty() && w.chars().all(plain) {
            w.into_owned()
        } else {
            format!("'{}'", w.replace('\'', "'\\''"))
        }
    };
    std::iter::once(quote(c.get_program()))
        .chain(c.get_args().map(quote))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Prints the plan (`--dry-run`), or runs it and writes the report and the
/// run record: what both commands do once planned.
fn execute(
    cache: &StageCache,
    s: &Settings,
    plan: &spl_cli::plan::Plan,
    c: &Common,
    mut record: spl_core::record::RunRecord,
    write_report: WriteReport,
) -> Result<()> {
    let date = record.started_utc.clone();
    let run = c
        .run
        .clone()
        .unwrap_or_else(|| date.replace([':', '-'], ""));
    if c.dry_run {
        use std::fmt::Write as _;
        let mut o = String::new();
        writeln!(
            o,
            "plan: {} stages, {} experiments (tools from {})",
            plan.stages.len(),
            plan.experiments.len(),
            cache.bin_dir.display()
        )?;
        for p in &plan.stages {
            writeln!(
                o,
                "  phase {} {:<45} {} {}",
                p.phase.number(),
                p.stage.name,
                p.stage.key,
                if p.stage.is_done() {
                    "cached"
                } else {
                    "to run"
                }
            )?;
            if c.show_commands {
                writeln!(o, "      key of: {}", p.stage.fingerprint)?;
                match spl_cli::run::command(cache, s, &p.action, &p.stage.dir)? {
                    Some(cmd) => writeln!(o, "      $ {}", shell_words(&cmd))?,
                    None => writeln!(o, "      (in-process: {})", p.action.what())?,
                }
            }
        }
        for e in &plan.experiments {
            writeln!(
                o,
                "  experiment {}: {} — {} methods, ground truth {}",
                e.id,
                e.title,
                e.methods.len(),
                e.ground_truth.describe()
            )?;
        }
        for k in &plan.skipped {
            writeln!(o, "  skipped: {} — {}", k.what, k.why)?;
        }
        if let Some(w) = plan.weights.not_held_out() {
            writeln!(o, "  warning: {w}")?;
        }
        // A reader that stops early (`| head`) is not an error.
        use std::io::Write as _;
        return match std::io::stdout().lock().write_all(o.as_bytes()) {
            Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
            _ => Ok(()),
        };
    }
    cache.say(&format!(
        "{} stages, {} experiments; cache {}; {} jobs × {} threads",
        plan.stages.len(),
        plan.experiments.len(),
        cache.root.display(),
        s.jobs,
        s.threads_per_job
    ));
    if let Some(w) = plan.weights.not_held_out() {
        eprintln!("spl: warning: {w}");
    }
    let result = spl_cli::run::run_plan(cache, s, plan);
    let run_dir = c.out.join(&run);
    std::fs::create_dir_all(&run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
    let info = spl_cli::run_report::RunInfo {
        command: std::env::args().collect::<Vec<_>>().join(" "),
        run: run.clone(),
        date,
        wall_s: cache.start.elapsed().as_secs_f64(),
    };
    let report = write_report(cache, s, plan, &run_dir, &info);
    // What ran, resolved: the run record beside the report.
    record.resolve("settings", s);
    // A run that extracted nothing (descriptors given) read no weights.
    let weights = match plan.weights.id.is_empty() {
        true => "none (no descriptors were extracted)".to_string(),
        false => plan.weights.line(),
    };
    record.resolve("weights", weights);
    let record_path = run_dir.join("record.json");
    let bytes = serde_json::to_vec_pretty(&record.to_value())?;
    spl_core::write_atomic(&record_path, |w| w.write_all(&bytes))
        .with_context(|| format!("writing {}", record_path.display()))?;
    // A failed stage is the error to show; a report that could not be
    // written (or lacks a figure) is said beside it.
    let path = match (result, report) {
        (Ok(()), report) => report?,
        (Err(stages), Ok(path)) => {
            return Err(stages.context(format!("the report of what finished: {}", path.display())))
        }
        (Err(stages), Err(report)) => {
            return Err(stages.context(format!("and the report: {report:#}")));
        }
    };
    cache.say(&format!("report: {}", path.display()));
    Ok(())
}
