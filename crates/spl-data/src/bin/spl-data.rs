//! `spl-data`: list, check, verify and fetch the paper's datasets.
//!
//! ```text
//! spl-data list
//! spl-data check gardens_point                  # frames, positions, repairs of every traversal
//! spl-data check nordland_64x32 summer --standardise
//! spl-data fetch gardens_point                  # verify + link from the mirror, or download
//! spl-data verify nordland_gps --dir ../shared/data/nordland_gps
//! spl-data merge --out city.npy city.shard-*.npy   # join spl-extract --shard I/N outputs
//! ```

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use spl_data::fetch::{self, FetchOptions, Manifest, Mode, Origin};
use spl_data::nordland::{FrameSet, GpsAlignment};
use spl_data::resolve::{self, Dataset, LoadOptions};
use spl_data::{frames, LocalProjection, PositionUnit, Traversal};
use std::path::{Path, PathBuf};

/// List, check, verify and fetch the datasets of the SPL paper; merge sharded extractions.
#[derive(Parser)]
#[command(name = "spl-data", version)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Clone, Copy, ValueEnum)]
enum FrameSetArg {
    /// Every 1-fps frame (35,768).
    #[value(name = "1fps")]
    Fps1,
    /// The paper's 0.1 fps: frames 1, 11, …, 35,761 (3,577).
    #[value(name = "0.1fps")]
    Fps01,
    /// The mirror's every-10th set: frames 10, 20, …, 35,760 (3,576).
    #[value(name = "0.1fps-mirror")]
    Fps01Mirror,
}

#[derive(Clone, Copy, ValueEnum)]
enum AlignArg {
    /// DeepSeqSLAM: 1-fps frame k takes GPS row k, tail padded.
    Row,
    /// Nearest `tid` to the frame's time of day (row 0 = --first-row-frame).
    TimeOfDay,
    /// As time-of-day, frames in gaps of the log interpolated between the rows either side.
    TimeOfDayInterpolated,
}

#[derive(Subcommand)]
enum Cmd {
    /// Every dataset, whether it is found (cache, then mirror) and its traversals.
    List,
    /// Load traversals and print frames, positions and every repair.
    Check(CheckArgs),
    /// Verify a dataset folder against the recorded checksums.
    Verify {
        /// Dataset name.
        dataset: String,
        /// Folder to verify (default: where `list` finds it).
        #[arg(long)]
        dir: Option<PathBuf>,
    },
    /// Verify and link/copy from the mirror into data/cache, or download.
    Fetch(FetchArgs),
    /// Join the descriptor files of `spl-extract --shard I/N` (shards 0/N … N−1/N of one image
    /// list, given in any order) into OUT and its sidecar, as one unsharded spl-extract run
    /// writes them (the same bytes on the same kind of machine; rows numbered by frame of the
    /// whole list). Refused, naming the file and the problem, unless every shard is there once,
    /// their slices cover the list with no overlap or gap, and they share the list (its length
    /// and sha256), the weights (sha256), preprocessing, precision and spl version. Reads only
    /// the .npy files and their .json sidecars (no libtorch). Both outputs are written
    /// atomically.
    Merge(MergeArgs),
    /// (Maintainers) print the checksum listing and tree digests of a folder.
    Checksums {
        /// Dataset name (for its tree folders).
        dataset: String,
        /// The dataset folder.
        #[arg(long)]
        dir: PathBuf,
    },
}

// The flags of `check` (the subcommand's help text is its variant's doc).
#[derive(Args)]
struct CheckArgs {
    /// Dataset name (see `list`).
    dataset: String,
    /// Traversals (default: all of the dataset's).
    traversals: Vec<String>,
    /// Nordland frame set (full-frame `nordland` only).
    #[arg(long, value_enum, default_value = "0.1fps-mirror")]
    frame_set: FrameSetArg,
    /// Nordland GPS alignment.
    #[arg(long, value_enum, default_value = "row")]
    align: AlignArg,
    /// Nordland: read every season's positions from this season's log (the frames are
    /// synchronised across seasons), e.g. `summer` with `--align time-of-day-interpolated`.
    #[arg(long)]
    gps_season: Option<String>,
    /// With --align time-of-day(-interpolated): the frame number of GPS row 0.
    #[arg(long, default_value_t = spl_data::nordland::SUMMER_FIRST_ROW_FRAME)]
    first_row_frame: u32,
    /// Nordland: DeepSeqSLAM's standardised positions instead of degrees.
    #[arg(long)]
    standardise: bool,
    /// Also read every image's header and end marker (catches truncated files).
    #[arg(long)]
    headers: bool,
    /// Print each repair in full (default: the first 10 per traversal).
    #[arg(long)]
    all_repairs: bool,
}

// The flags of `merge` (the subcommand's help text is its variant's doc).
#[derive(Args)]
struct MergeArgs {
    /// The shards' descriptor files (.npy, each with its .json sidecar beside it).
    #[arg(required = true, value_name = "SHARD.npy")]
    shards: Vec<PathBuf>,
    /// The merged descriptor file (.npy); its sidecar goes beside it with .json.
    #[arg(long, short)]
    out: PathBuf,
    /// Overwrite existing outputs.
    #[arg(long)]
    force: bool,
}

// The flags of `fetch` (the subcommand's help text is its variant's doc).
#[derive(Args)]
struct FetchArgs {
    /// Dataset name, or `all` for the three mirror datasets.
    dataset: String,
    /// Offline mirror (default: SPL_DATA_MIRROR, else ../shared/data).
    #[arg(long)]
    mirror: Option<PathBuf>,
    /// Cache folder (default: SPL_DATA_CACHE, else <repo>/data/cache).
    #[arg(long)]
    cache: Option<PathBuf>,
    /// Copy instead of linking.
    #[arg(long)]
    copy: bool,
    /// Do not try the public sources.
    #[arg(long)]
    no_download: bool,
    /// Replace a cache entry that fails verification.
    #[arg(long)]
    force: bool,
}

fn main() {
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e}");
        for cause in e.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        std::process::exit(1);
    }
}

fn data_dir() -> Option<PathBuf> {
    resolve::repo_root().map(|r| r.join("data"))
}

fn run(cli: Cli) -> Result<()> {
    match cli.cmd {
        Cmd::List => list(),
        Cmd::Check(args) => check(args),
        Cmd::Verify { dataset, dir } => verify(&dataset, dir),
        Cmd::Fetch(args) => fetch_datasets(args),
        Cmd::Checksums { dataset, dir } => checksums(&dataset, &dir),
        Cmd::Merge(args) => merge(args),
    }
}

/// `merge`: the shards of `spl-extract --shard` into one descriptor file.
fn merge(args: MergeArgs) -> Result<()> {
    let mut record = spl_core::record::RunRecord::start("spl-data", env!("CARGO_PKG_VERSION"));
    record.resolve("subcommand", "merge");
    record.resolve("shards", &args.shards);
    let m = spl_data::shards::merge(&args.shards, &args.out, args.force, Some(record))
        .with_context(|| format!("merging into {}", args.out.display()))?;
    println!(
        "spl-data merge: wrote {} ({} × {}, {} skipped) from {} shards; sidecar {}",
        args.out.display(),
        m.rows,
        m.dim,
        m.skipped,
        m.shards,
        spl_core::frames::sidecar_path(&args.out).display()
    );
    Ok(())
}

/// `list`: every dataset, where it is found and its traversals.
fn list() -> Result<()> {
    for d in Dataset::ALL {
        let found = match resolve::locate(d) {
            Ok(p) => p.display().to_string(),
            Err(_) => "not found".into(),
        };
        println!(
            "{:<16} {:<14} {}\n{:<16} traversals: {}",
            d.name(),
            if d.in_mirror() {
                "(mirror)"
            } else {
                "(not mirrored)"
            },
            found,
            "",
            d.traversals().join(" ")
        );
    }
    Ok(())
}

/// The loader options that `check`'s Nordland flags select.
fn load_options(args: &CheckArgs) -> LoadOptions {
    let mut opts = LoadOptions::default();
    opts.nordland.frame_set = match args.frame_set {
        FrameSetArg::Fps1 => FrameSet::Fps1,
        FrameSetArg::Fps01 => FrameSet::Fps01,
        FrameSetArg::Fps01Mirror => FrameSet::Fps01Mirror,
    };
    let first_row_frame = args.first_row_frame;
    opts.nordland.alignment = match args.align {
        AlignArg::Row => GpsAlignment::Row,
        AlignArg::TimeOfDay => GpsAlignment::TimeOfDay { first_row_frame },
        AlignArg::TimeOfDayInterpolated => GpsAlignment::TimeOfDayInterpolated { first_row_frame },
    };
    opts.nordland.gps_season = args.gps_season.clone();
    opts.nordland.standardise = args.standardise;
    opts
}

/// `check`: load each traversal, report it, and check that the traversals of
/// a frame-synchronised dataset share their frame ids.
fn check(args: CheckArgs) -> Result<()> {
    let ds = Dataset::parse(&args.dataset)?;
    let opts = load_options(&args);
    if ds == Dataset::NordlandGps {
        return check_gps(&args.traversals);
    }
    let dataset = &args.dataset;
    let names: Vec<String> = if args.traversals.is_empty() {
        ds.traversals().into_iter().map(String::from).collect()
    } else {
        args.traversals
    };
    let mut loaded: Vec<Traversal> = Vec::new();
    let mut failed = 0;
    for name in &names {
        match resolve::load(dataset, name, &opts) {
            Ok(t) => {
                report(&t, args.headers, args.all_repairs)?;
                loaded.push(t);
            }
            Err(e) => {
                failed += 1;
                println!("{dataset}/{name}: ERROR: {e}");
            }
        }
    }
    if matches!(
        ds,
        Dataset::GardensPoint | Dataset::Nordland64x32 | Dataset::Nordland
    ) {
        for w in loaded.windows(2) {
            match w[0].check_aligned(&w[1]) {
                Ok(()) => println!(
                    "aligned: {} and {} have the same {} frame ids",
                    w[0].name,
                    w[1].name,
                    w[0].len()
                ),
                Err(e) => {
                    failed += 1;
                    println!("ERROR: {e}");
                }
            }
        }
    }
    if failed > 0 {
        bail!("{failed} check(s) failed");
    }
    Ok(())
}

/// `verify`: a dataset folder against the recorded checksums.
fn verify(dataset: &str, dir: Option<PathBuf>) -> Result<()> {
    let ds = Dataset::parse(dataset)?;
    let dir = match dir {
        Some(d) => d,
        None => resolve::locate(ds)?,
    };
    let m = Manifest::embedded()?;
    let entry = m.get(dataset)?;
    let sums = spl_core::data_mirror().and_then(|m| fetch::read_mirror_sums(&m));
    let v = fetch::verify(&dir, entry, data_dir().as_deref(), sums.as_ref(), dataset)
        .with_context(|| format!("verifying {}", dir.display()))?;
    println!(
        "{dataset}: {} verified ({} files by checksum, {} files by tree digest)",
        dir.display(),
        v.files,
        v.tree_files
    );
    Ok(())
}

/// `fetch`: one dataset, or every mirror dataset for `all`.
fn fetch_datasets(args: FetchArgs) -> Result<()> {
    let cache = args
        .cache
        .or_else(resolve::cache_dir)
        .context("no cache folder: run inside the repository or set SPL_DATA_CACHE")?;
    let opts = FetchOptions {
        mirror: args.mirror.or_else(spl_core::data_mirror),
        cache,
        data_dir: data_dir(),
        mode: if args.copy { Mode::Copy } else { Mode::Link },
        download: !args.no_download,
        force: args.force,
    };
    let names: Vec<String> = if args.dataset == "all" {
        Dataset::ALL
            .iter()
            .filter(|d| d.in_mirror())
            .map(|d| d.name().to_string())
            .collect()
    } else {
        Dataset::parse(&args.dataset)?;
        vec![args.dataset]
    };
    // `all` tries every dataset, even after one fails, then reports every
    // failure and exits non-zero: the datasets that were fetched stay fetched.
    let mut failures: Vec<(String, spl_data::Error)> = Vec::new();
    for n in &names {
        let r = match fetch::fetch(n, &opts) {
            Ok(r) => r,
            Err(e) if names.len() == 1 => return Err(e.into()),
            Err(e) => {
                eprintln!("{n}: FAILED (every failure is listed at the end)");
                failures.push((n.clone(), e));
                continue;
            }
        };
        let how = match &r.origin {
            Origin::AlreadyPresent => "already present".to_string(),
            Origin::MirrorLink(p) => format!("linked to {}", p.display()),
            Origin::MirrorCopy(p) => format!("copied from {}", p.display()),
            Origin::Downloaded => "downloaded from the public sources".to_string(),
        };
        println!(
            "{n}: {} {how}; verified {} files by checksum and {} by tree digest",
            r.dest.display(),
            r.verified.files,
            r.verified.tree_files
        );
    }
    if !failures.is_empty() {
        bail!(fetch_failures(&names, &failures));
    }
    Ok(())
}

/// The error of a `fetch all` that failed for some datasets: which failed,
/// which were fetched, then each failure in full.
fn fetch_failures(names: &[String], failures: &[(String, spl_data::Error)]) -> String {
    let done: Vec<&str> = names
        .iter()
        .filter(|n| failures.iter().all(|(f, _)| f != *n))
        .map(String::as_str)
        .collect();
    let mut msg = format!(
        "{} of {} datasets could not be fetched: {} (fetched: {})",
        failures.len(),
        names.len(),
        failures
            .iter()
            .map(|(n, _)| n.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        if done.is_empty() {
            "none".to_string()
        } else {
            done.join(", ")
        }
    );
    for (n, e) in failures {
        msg.push_str(&format!("\n\n{n}: {e}"));
    }
    msg
}

/// `checksums`: the checksum listing of a folder (stdout) and its tree
/// digests (stderr).
fn checksums(dataset: &str, dir: &Path) -> Result<()> {
    let m = Manifest::embedded()?;
    let entry = m.get(dataset)?;
    let skip: Vec<String> = entry.trees.iter().map(|t| t.dir.clone()).collect();
    print!("{}", fetch::listing(dir, &skip)?);
    for t in &entry.trees {
        match fetch::tree_digest(&dir.join(&t.dir), &t.names()) {
            Ok(d) => eprintln!("tree {}: {d}", t.dir),
            Err(missing) => eprintln!("tree {}: {} files missing", t.dir, missing.len()),
        }
    }
    Ok(())
}

fn check_gps(seasons: &[String]) -> Result<()> {
    let root = resolve::locate(Dataset::NordlandGps)?;
    let all: Vec<String> = spl_data::nordland::SEASONS
        .iter()
        .map(|s| s.to_string())
        .collect();
    for s in if seasons.is_empty() { &all } else { seasons } {
        let p = root.join(format!("{s}.csv"));
        let log = spl_data::nordland::read_gps(&p)?;
        println!(
            "nordland_gps/{s}: {} data rows, line ends {}, {} repair(s)",
            log.rows.len(),
            log.line_endings.describe(),
            log.repairs.len()
        );
        for r in &log.repairs {
            println!("  repair: {r}");
        }
    }
    Ok(())
}

fn report(t: &Traversal, headers: bool, all_repairs: bool) -> Result<()> {
    println!("{}", t.summary());
    if let Some(p) = &t.positions {
        let col = |c: usize| {
            let v = p.data.column(c);
            (
                v.iter().copied().fold(f64::INFINITY, f64::min),
                v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            )
        };
        let (a, b) = (col(0), col(1));
        println!(
            "  positions: col0 {:.6}…{:.6}, col1 {:.6}…{:.6}",
            a.0, a.1, b.0, b.1
        );
        if p.unit == PositionUnit::Degrees {
            if let Some(proj) = LocalProjection::fit(&[p]) {
                let m = p.to_metres(&proj)?;
                let mut len = 0.0;
                for k in 1..m.len() {
                    len += m.distance_m(k - 1, &m, k)?;
                }
                println!(
                    "  path length {:.1} km (local transverse Mercator)",
                    len / 1000.0
                );
            }
        }
    }
    let show = if all_repairs { t.repairs.len() } else { 10 };
    for r in t.repairs.iter().take(show) {
        println!("  {:?}: {r}", r.kind);
    }
    if t.repairs.len() > show {
        println!("  … {} more (--all-repairs)", t.repairs.len() - show);
    }
    if headers {
        let mut sizes: std::collections::BTreeMap<(&str, u32, u32), usize> = Default::default();
        let mut bad = Vec::new();
        for img in &t.images {
            match frames::image_info(img) {
                Ok(i) => *sizes.entry((i.format, i.width, i.height)).or_default() += 1,
                Err(e) => bad.push(e.to_string()),
            }
        }
        for ((f, w, h), n) in &sizes {
            println!("  images: {n} × {f} {w}×{h}");
        }
        if let Some((w, h)) =
            spl_data::gardens_point::expected_size(&t.name).filter(|_| t.dataset == "gardens_point")
        {
            if sizes.keys().any(|&(_, a, b)| (a, b) != (w, h)) {
                bad.push(format!("{}: expected every image to be {w}×{h}", t.name));
            }
        }
        if !bad.is_empty() {
            for b in bad.iter().take(10) {
                println!("  ERROR: {b}");
            }
            bail!(
                "{}/{}: {} unreadable or unexpected image(s)",
                t.dataset,
                t.name,
                bad.len()
            );
        }
    }
    Ok(())
}
