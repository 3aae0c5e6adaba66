//! `spl`: the command-line entry point of the workspace.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use spl_cli::settings::Settings;
use spl_cli::stage::StageCache;
use std::path::PathBuf;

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
    /// D-R→D-L, D-R→N-R localised; pairwise, SeqSLAM, Delta, HMM, ABLE and OPR on
    /// the same descriptors — and Nordland 64×32 summer→winter (pixel front-end),
    /// Table VI timing. When their data is present (data/README.md), the same
    /// NetVLAD pipeline also runs Nordland full-frame summer→fall, Oxford
    /// RobotCar overcast→sunlight and overcast→night, and St Lucia 190809_0845
    /// → the paper's 8 query traversals (4,000 frames, 20 m by GPS). Every
    /// missing experiment is listed as skipped, saying what is missing. Writes
    /// OUT/RUN/REPORT.md; stages are cached in OUT/cache/ by the hash of their
    /// inputs, so a second run reuses them and an interrupted one resumes.
    Reproduce(ReproduceArgs),
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Device {
    /// CUDA when the libtorch in use has it and a GPU is visible, else CPU.
    Auto,
    /// Always the CPU.
    Cpu,
    /// The first CUDA GPU.
    Cuda,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Precision {
    /// float32 (default here, so the report's numbers are the same on every machine).
    Fp32,
    /// bfloat16 convolutions in the encoder trunk (fast only with AMX, AVX512-BF16 or CUDA;
    /// spl-extract warns where it is slow).
    Bf16,
    /// spl-extract's choice: bf16 on CUDA or a CPU with AMX or AVX512-BF16, fp32 elsewhere. The
    /// descriptors, and so every number, then depend on the machine; each sidecar records what ran.
    Auto,
}

#[derive(clap::Args, Debug)]
struct ReproduceArgs {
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
        default_value = "models/built/offline-hed-vgg16-netvlad8-gp-dayright.json"
    )]
    weights: PathBuf,
    /// Folder holding spl-extract, spl-train, spl-localize, spl-match, spl-eval (default: next to `spl`).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
    /// Parallel jobs (default: the number of cores; at least 1).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    jobs: Option<u32>,
    /// Threads per job (libtorch / rayon; at least 1). One thread per job and one job per core is fastest on a busy machine.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    threads_per_job: u32,
    /// Device for extraction, training and localisation.
    #[arg(long, value_enum, default_value_t = Device::Auto)]
    device: Device,
    /// Encoder precision. Unlike spl-extract (default auto), reproduce defaults to fp32 so that
    /// a report made on an AMX machine and one made on an AVX2-only machine agree.
    #[arg(long, value_enum, default_value_t = Precision::Fp32)]
    precision: Precision,
    /// TW (paper: 10).
    #[arg(long, default_value_t = 10)]
    tw: usize,
    /// Training epochs on Gardens Point (paper: 200).
    #[arg(long, default_value_t = 200)]
    gp_epochs: usize,
    /// Training epochs on Nordland (cut far below the paper's for the 30-minute budget; the report says so).
    #[arg(long, default_value_t = 20)]
    nordland_epochs: usize,
    /// Windows per mini-batch on Nordland (0 = all windows, the paper's full batch). Mini-batches
    /// cost more per epoch: the per-frame input products are shared only within a batch.
    #[arg(long, default_value_t = 0)]
    nordland_batch: usize,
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
    /// Print the plan (stages, cached or not, skipped experiments) and stop.
    #[arg(long)]
    dry_run: bool,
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
    }
}

fn reproduce(a: ReproduceArgs, options: serde_json::Value) -> Result<()> {
    if let Some(tw) = a.tw_sweep.iter().find(|&&t| t == 0) {
        anyhow::bail!("--tw-sweep {tw}: every TW must be at least 1");
    }
    let mut record = spl_core::record::RunRecord::start("spl reproduce", env!("CARGO_PKG_VERSION"))
        .with_settings(options);
    let date = record.started_utc.clone();
    let run = a
        .run
        .clone()
        .unwrap_or_else(|| date.replace([':', '-'], ""));
    let bin_dir = match &a.bin_dir {
        Some(d) => d.clone(),
        None => StageCache::default_bin_dir()?,
    };
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let s = Settings {
        weights: a.weights.clone(),
        tw: a.tw,
        gp_epochs: a.gp_epochs,
        nordland_epochs: a.nordland_epochs,
        nordland_batch: (a.nordland_batch > 0).then_some(a.nordland_batch),
        large_epochs: a.large_epochs,
        tolerance: a.tolerance,
        jobs: a.jobs.map_or(cores, |j| j as usize),
        threads_per_job: a.threads_per_job as usize,
        device: format!("{:?}", a.device).to_lowercase(),
        precision: format!("{:?}", a.precision).to_lowercase(),
        full: a.full,
        gardens_point: !a.skip_gardens_point,
        nordland: !a.skip_nordland,
        oxford: !a.skip_oxford,
        st_lucia: !a.skip_st_lucia,
        timing: !a.skip_timing,
        sweeps: !a.skip_sweeps,
        tw_sweep: a.tw_sweep.clone(),
    };
    if s.tw < 2 {
        anyhow::bail!("--tw {} must be at least 2", s.tw);
    }
    let cache = StageCache::new(bin_dir, a.out.join("cache"));
    let plan =
        spl_cli::experiments::build(&cache, &s, a.dry_run).context("planning the experiments")?;
    if a.dry_run {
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
    let result = spl_cli::run::run_plan(&cache, &s, &plan);
    let run_dir = a.out.join(&run);
    std::fs::create_dir_all(&run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
    let info = spl_cli::run_report::RunInfo {
        command: std::env::args().collect::<Vec<_>>().join(" "),
        run: run.clone(),
        date,
        wall_s: cache.start.elapsed().as_secs_f64(),
    };
    let report = spl_cli::run_report::write(&cache, &s, &plan, &run_dir, &info);
    // What ran, resolved: the run record beside the report.
    record.resolve("settings", &s);
    record.resolve("weights", plan.weights.line());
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
