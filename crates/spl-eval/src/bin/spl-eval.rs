//! `spl-eval`: turns method outputs into metrics, tables and figures.
//!
//! Thin driver: argument parsing and file loading here, every metric,
//! table and figure in the `spl_eval` library.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use spl_core::record::RunRecord;
use spl_core::{Matches, RunFrames, ScoreMatrix};
use spl_eval::{
    io, plot, strip, tables, Convention, Coordinates, EvalSettings, Experiment, GroundTruth,
    InputFile, MethodInput, Outputs, Provenance, QuerySelection, QueryToReference,
    RecallDenominator, Report, Thresholds,
};
use std::path::{Path, PathBuf};

/// Every file `spl-eval evaluate` may write into its folder: a new run
/// replaces all of them (an older run's figures are not kept beside a run
/// without figures).
const EVALUATE_OUTPUTS: [&str; 10] = [
    "metrics.json",
    "metrics.csv",
    "pr_curves.csv",
    "report.md",
    "pr.png",
    "pr.svg",
    "auc_vs_tolerance.png",
    "auc_vs_tolerance.svg",
    "strip.png",
    "strip.svg",
];

/// Frame tolerance when no ground-truth option is given (stated in the
/// report and on the terminal).
const DEFAULT_TOLERANCE: usize = 10;

/// Evaluate place-recognition outputs exactly as SPEC §5 says, for every method alike.
///
/// A method's output is a score matrix `[reference × query]` (`.npy`, higher = better,
/// NaN = not scored) and/or its best matches (`query,reference,score` CSV as written by
/// `spl_core::Matches::write_csv`). The PR curve uses the best matches (from the CSV,
/// or the column arg-max of the scores); recall@K needs the score matrix.
#[derive(Parser, Debug)]
#[command(name = "spl-eval", version, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Evaluate one or more methods on one reference/query pair; writes metrics.json,
    /// metrics.csv, pr_curves.csv, report.md and figures into --out.
    ///
    /// Example: spl-eval evaluate --method SPL=runs/spl --method SeqSLAM=runs/seqslam
    ///   --tolerance 10 --dataset gardens_point --reference day_left --query night_right
    ///   --tw 10 --weights offline-imagenet-vgg16 --out results/gp-dl-nr
    Evaluate(Box<EvaluateArgs>),
    /// Combine several metrics.json into tables shaped as the paper's Tables III–V,
    /// the paper's numbers beside ours.
    Tables(TablesArgs),
    /// Plot AUC against TW from a CSV `method,tw,auc` (AUC as a fraction).
    PlotTw(PointsArgs),
    /// Plot AUC against deployment latency (paper Fig. 1) from a CSV `method,latency_s,auc`.
    PlotLatency(PointsArgs),
    /// Plot AUC against the level of a query perturbation from a CSV `method,X,auc`, where X is
    /// `--x-column` (e.g. `noise`, `drift`, `speed`); writes STEM.png and STEM.svg into --out.
    ///
    /// Example: spl-eval plot-sweep sweep-noise-tol2.csv --x-column noise
    ///   --x-label "position noise σ (mean steps)" --title "D-L→N-R, tolerance 2"
    ///   --stem auc_vs_noise_tol2 --out results/figures
    PlotSweep(SweepArgs),
}

#[derive(Args, Debug)]
struct SweepArgs {
    /// CSV of points with header `method,X,auc` (X = --x-column; AUC as a fraction).
    points: PathBuf,
    /// Name of the CSV's second column.
    #[arg(long, default_value = "level")]
    x_column: String,
    /// Axis label for X (units included).
    #[arg(long)]
    x_label: Option<String>,
    /// Figure title.
    #[arg(long, default_value = "AUC vs query perturbation")]
    title: String,
    /// File stem of the figure.
    #[arg(long, default_value = "auc_vs_perturbation")]
    stem: String,
    /// A caption line under the figure (data, weights, settings). Repeatable.
    #[arg(long = "caption")]
    captions: Vec<String>,
    #[command(flatten)]
    common: CommonArgs,
}

#[derive(Args, Debug)]
struct EvaluateArgs {
    /// A method as LABEL=DIR: DIR/scores.npy and/or DIR/matches.csv (at least one), as
    /// `spl-match` and SPL localisation write them; DIR/run.json, when present, is hashed into
    /// the report. Repeatable.
    #[arg(long = "method", value_name = "LABEL=DIR")]
    methods: Vec<String>,
    /// A method's score matrix as LABEL=FILE.npy ([reference × query]). Repeatable.
    #[arg(long = "scores", value_name = "LABEL=FILE")]
    scores: Vec<String>,
    /// A method's best matches as LABEL=FILE.csv (`query,reference,score`). Repeatable.
    #[arg(long = "matches", value_name = "LABEL=FILE")]
    matches: Vec<String>,

    /// Frame ground truth: a match is correct when |predicted − true reference| ≤ N frames.
    /// Default 10 when no ground-truth option is given (the report and the terminal then say
    /// so); 0 with --ground-truth (exactly the listed references).
    #[arg(long, value_name = "N", conflicts_with = "metres")]
    tolerance: Option<usize>,
    /// Frame ground truth: the true reference of query j is j + N (e.g. −(TW−1) when rows are
    /// windows labelled by their first frame). Default 0 (aligned traversals).
    #[arg(
        long,
        value_name = "N",
        allow_hyphen_values = true,
        default_value_t = 0
    )]
    query_offset: i64,
    /// Frame ground truth from a `query,reference` CSV: one row per correct reference (a query
    /// may have several rows); queries not listed, or with an empty reference, have no true
    /// match. Needs --tolerance (use 0 for exactly the listed references).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["query_offset", "ground_truth"])]
    query_map: Option<PathBuf>,
    /// Ground truth as a file of correct references per query, in the forms other benchmarks
    /// ship: VPR-Bench's `ground_truth_new.npy` (a pickled object array of rows
    /// `[query, [references]]`, read without Python) or a `query,reference` CSV as --query-map.
    /// Indices are image positions in natural order (as spl-extract lists a folder). Exactly the
    /// listed references count as correct unless --tolerance N widens each by N frames.
    #[arg(long, value_name = "FILE.npy|FILE.csv", conflicts_with_all = ["query_offset", "metres", "ref_positions"])]
    ground_truth: Option<PathBuf>,
    /// Number of reference places when no score matrix says it (default: the number of queries).
    #[arg(long, value_name = "N")]
    n_reference: Option<usize>,
    /// Position ground truth: reference positions, [frames × 2] as CSV (x,y) or .npy.
    #[arg(long, value_name = "FILE", requires_all = ["query_positions", "metres"])]
    ref_positions: Option<PathBuf>,
    /// Position ground truth: query positions, [frames × 2] as CSV (x,y) or .npy.
    #[arg(long, value_name = "FILE", requires = "ref_positions")]
    query_positions: Option<PathBuf>,
    /// Position ground truth: a match is correct within this many metres.
    #[arg(long, value_name = "M", requires = "ref_positions")]
    metres: Option<f64>,
    /// Positions are latitude,longitude in degrees (haversine distance) instead of planar metres.
    #[arg(long, requires = "ref_positions")]
    lat_lon: bool,

    /// Evaluated queries: `common` (matched by every method; default), `all`, or a list such as
    /// `9..=199` or `0..50,60`.
    #[arg(long, value_name = "SET", default_value = "common")]
    queries: String,
    /// Evaluated queries from a file (one index or range per line); overrides --queries.
    #[arg(long, value_name = "FILE")]
    queries_file: Option<PathBuf>,

    /// PR thresholds. Anything but the default is named in every output.
    #[arg(long, value_enum, default_value_t = ThresholdsArg::EveryDistinctScore)]
    thresholds: ThresholdsArg,
    /// Recall's denominator. Anything but the default is named in every output.
    #[arg(long, value_enum, default_value_t = RecallArg::QueriesWithTrueMatch)]
    recall_denominator: RecallArg,
    /// K values for recall@K (from score matrices; values above the number of places are dropped).
    #[arg(long, value_delimiter = ',', default_value = "1,5,10,20")]
    recall_k: Vec<usize>,

    #[command(flatten)]
    experiment: ExperimentArgs,

    /// Reference images for the qualitative strip: a folder (its images in natural order, as
    /// spl-extract lists them) or a file listing one path per line. Needs --query-images.
    #[arg(long, value_name = "DIR|LIST", requires = "query_images")]
    reference_images: Option<PathBuf>,
    /// Query images for the qualitative strip (as --reference-images).
    #[arg(long, value_name = "DIR|LIST", requires = "reference_images")]
    query_images: Option<PathBuf>,
    /// Rows of the qualitative strip (evenly spaced evaluated queries).
    #[arg(long, default_value_t = 10)]
    strip_places: usize,
    /// Skip the figures (no font needed then).
    #[arg(long)]
    no_figures: bool,
    /// Print the time of each stage (load, evaluate, figures, write) to stderr.
    #[arg(long)]
    timings: bool,

    #[command(flatten)]
    common: CommonArgs,
}

#[derive(Args, Debug)]
struct ExperimentArgs {
    /// Dataset key, for the report and for matching the paper's numbers
    /// (gardens_point, nordland, oxford_robotcar, st_lucia).
    #[arg(long)]
    dataset: Option<String>,
    /// Reference traversal (e.g. day_left, summer, overcast, 190809_0845).
    #[arg(long)]
    reference: Option<String>,
    /// Query traversal (e.g. night_right, winter, night).
    #[arg(long)]
    query: Option<String>,
    /// Temporal window of the sequence methods (the paper's tables use 10).
    #[arg(long)]
    tw: Option<usize>,
    /// Which front-end weights produced the descriptors (free text, recorded in every report).
    #[arg(long)]
    weights: Option<String>,
    /// A note for the report. Repeatable.
    #[arg(long = "note")]
    notes: Vec<String>,
}

#[derive(Args, Debug)]
struct CommonArgs {
    /// Output folder (created when missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Overwrite existing output files.
    #[arg(long)]
    force: bool,
    /// TrueType font for figure text (default: $SPL_FONT, then common system fonts such as
    /// Debian's fonts-dejavu-core /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf).
    #[arg(long, value_name = "FILE")]
    font: Option<PathBuf>,
}

#[derive(Args, Debug)]
struct TablesArgs {
    /// metrics.json files written by `spl-eval evaluate`.
    #[arg(required = true)]
    reports: Vec<PathBuf>,
    /// Markdown file to write.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Overwrite the output.
    #[arg(long)]
    force: bool,
}

#[derive(Args, Debug)]
struct PointsArgs {
    /// CSV of points (header `method,tw,auc` or `method,latency_s,auc`).
    points: PathBuf,
    /// A caption line under the figure (data, weights, settings). Repeatable.
    #[arg(long = "caption")]
    captions: Vec<String>,
    #[command(flatten)]
    common: CommonArgs,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum ThresholdsArg {
    /// Every distinct best-match confidence (the exact curve, SPEC §5).
    EveryDistinctScore,
    /// VPR_Tutorial's np.linspace(max, min, 100).
    #[value(name = "vpr-tutorial-linspace-100")]
    VprTutorialLinspace100,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum RecallArg {
    /// Queries of the set that have a true match (SPEC §5, VPR_Tutorial).
    QueriesWithTrueMatch,
    /// Queries whose best match is correct (VPR-Bench, Delta Descriptors).
    CorrectBestMatches,
}

fn split_label(s: &str, flag: &str) -> Result<(String, PathBuf)> {
    match s.split_once('=') {
        Some((l, p)) if !l.trim().is_empty() && !p.is_empty() => Ok((l.trim().into(), p.into())),
        _ => bail!("{flag} {s:?}: expected LABEL=PATH"),
    }
}

/// A method's label and files: a folder (`--method`, read as one run by
/// [`spl_eval::method_dir::read`]) or files given one by one.
#[derive(Default)]
struct MethodFiles {
    label: String,
    dir: Option<PathBuf>,
    scores: Option<PathBuf>,
    matches: Option<PathBuf>,
}

/// Per label, in order of first appearance.
///
/// A label names one method: `--scores L=…` and `--matches L=…` may give its
/// two files, but a label given twice for the same thing (two `--method L=…`,
/// or `--method L=…` and then `--scores L=…`) is an error naming both paths,
/// never one silently replacing the other.
fn method_files(a: &EvaluateArgs) -> Result<Vec<MethodFiles>> {
    let mut out: Vec<MethodFiles> = Vec::new();
    // Where each label came from, for the error: (label, flag, path).
    let mut given: Vec<(String, &'static str, PathBuf)> = Vec::new();
    let mut claim = |label: &str, flag: &'static str, path: &Path| -> Result<()> {
        // `--method` claims both files; `--scores` and `--matches` one each.
        let clashes = |f: &str| f == "--method" || flag == "--method" || f == flag;
        if let Some((_, f, p)) = given.iter().find(|(l, f, _)| l == label && clashes(f)) {
            bail!(
                "method label {label:?} given twice: {f} {label}={} and {flag} {label}={}; \
                 each method needs its own label",
                p.display(),
                path.display()
            );
        }
        given.push((label.into(), flag, path.into()));
        Ok(())
    };
    fn slot<'a>(out: &'a mut Vec<MethodFiles>, label: &str) -> &'a mut MethodFiles {
        if let Some(i) = out.iter().position(|m| m.label == label) {
            &mut out[i]
        } else {
            out.push(MethodFiles {
                label: label.into(),
                ..Default::default()
            });
            out.last_mut().unwrap()
        }
    }
    for s in &a.methods {
        let (label, dir) = split_label(s, "--method")?;
        claim(&label, "--method", &dir)?;
        if !dir.is_dir() {
            bail!("--method {label}={}: not a folder", dir.display());
        }
        slot(&mut out, &label).dir = Some(dir);
    }
    for s in &a.scores {
        let (label, p) = split_label(s, "--scores")?;
        claim(&label, "--scores", &p)?;
        slot(&mut out, &label).scores = Some(p);
    }
    for s in &a.matches {
        let (label, p) = split_label(s, "--matches")?;
        claim(&label, "--matches", &p)?;
        slot(&mut out, &label).matches = Some(p);
    }
    if out.is_empty() {
        bail!(
            "no method given: use --method LABEL=DIR, --scores LABEL=FILE or --matches LABEL=FILE"
        );
    }
    Ok(out)
}

fn evaluate(a: &EvaluateArgs, mut record: RunRecord) -> Result<()> {
    let mut clock = Clock::new(a.timings);
    let mut inputs = Vec::new();
    let mut methods = Vec::new();
    // Notes on method folders whose files could not be checked to be one run's.
    let mut folder_notes = Vec::new();
    for f in method_files(a)? {
        let (label, sp, mp) = (&f.label, &f.scores, &f.matches);
        if let Some(dir) = &f.dir {
            // Each file read once, checked against run.json's digests and
            // parsed from the same bytes; a folder mixing two runs is refused.
            let folder = spl_eval::method_dir::read(label, dir)
                .with_context(|| format!("--method {label}={}", dir.display()))?;
            inputs.extend(folder.inputs);
            // Printed with the summary and kept in the report's notes.
            folder_notes.extend(folder.note);
            methods.push(
                MethodInput::new(label, folder.scores, folder.matches)?.with_frames(folder.frames),
            );
            continue;
        }
        // Files given one by one: read once, hashed and parsed from the same bytes.
        let mut read = |p: &Path, role: &str| -> Result<Vec<u8>> {
            let b = std::fs::read(p)
                .with_context(|| format!("{label}: reading {role} {}", p.display()))?;
            inputs.push(InputFile::of_bytes(label, role, p, &b));
            Ok(b)
        };
        let scores = match &sp {
            Some(p) => {
                let b = read(p, "scores")?;
                Some(
                    ScoreMatrix::parse_npy(p, &b)
                        .with_context(|| format!("{label}: reading scores {}", p.display()))?,
                )
            }
            None => None,
        };
        let matches = match &mp {
            Some(p) => {
                let b = read(p, "matches")?;
                let text = String::from_utf8(b)
                    .with_context(|| format!("{label}: {} is not UTF-8 text", p.display()))?;
                Some(
                    Matches::parse_csv(p, &text)
                        .with_context(|| format!("{label}: reading matches {}", p.display()))?,
                )
            }
            None => None,
        };
        // Without a run.json, rows are frames.
        methods.push(MethodInput::new(label, scores, matches)?.with_frames(RunFrames::default()));
    }
    let n_query = methods[0].matches.len();
    // Every ground truth below is by original frame; the methods must agree on them.
    let frames = spl_eval::common_frames(&methods)?;
    let mut notes = a.experiment.notes.clone();
    notes.extend(folder_notes);
    let gt = match (&a.ref_positions, &a.query_positions, a.metres) {
        (Some(rp), Some(qp), Some(m)) => {
            inputs.push(InputFile::hash("", "reference-positions", rp)?);
            inputs.push(InputFile::hash("", "query-positions", qp)?);
            let coords = if a.lat_lon {
                Coordinates::LatLonDegrees
            } else {
                Coordinates::PlanarMetres
            };
            let rpos = spl_core::positions::read(rp)
                .with_context(|| format!("reading {}", rp.display()))?;
            let qpos = spl_core::positions::read(qp)
                .with_context(|| format!("reading {}", qp.display()))?;
            // One row per original frame: as many as the methods' frames need,
            // named here rather than as a method's match out of range.
            let frames_needed = |rows: &Option<Vec<usize>>, n: Option<usize>| {
                rows.as_ref().and_then(|f| f.last().map(|l| l + 1)).or(n)
            };
            let n_ref = methods
                .iter()
                .find_map(|m| m.scores.as_ref().map(|s| s.n_reference()));
            for (flag, path, pos, need, side) in [
                (
                    "--ref-positions",
                    rp,
                    &rpos,
                    frames_needed(&frames.reference, n_ref),
                    "reference",
                ),
                (
                    "--query-positions",
                    qp,
                    &qpos,
                    frames_needed(&frames.query, Some(n_query)),
                    "query",
                ),
            ] {
                if let Some(n) = need.filter(|&n| pos.nrows() < n) {
                    bail!(
                        "{flag} {}: {} rows, but the methods' {side} has {n} frames (one row per frame)",
                        path.display(),
                        pos.nrows()
                    );
                }
            }
            GroundTruth::positions_of_rows(rpos, qpos, m, coords, frames.clone())?
        }
        _ => {
            let from_scores = methods
                .iter()
                .find_map(|m| m.scores.as_ref().map(|s| s.n_reference()))
                .or(frames.reference.as_ref().map(Vec::len));
            let n_reference = match (from_scores, a.n_reference) {
                (Some(n), Some(given)) if n != given => {
                    bail!("--n-reference {given} disagrees with the score matrices' {n} rows")
                }
                (Some(n), _) | (None, Some(n)) => n,
                (None, None) => {
                    notes.push(format!(
                        "no score matrix and no --n-reference: {n_query} reference places assumed (as many as queries)"
                    ));
                    n_query
                }
            };
            let mapping = match (&a.query_map, &a.ground_truth) {
                (Some(p), _) => {
                    inputs.push(InputFile::hash("", "query-map", p)?);
                    // Keyed by original query frame; when frames were skipped their
                    // number is not known, so any frame index is accepted.
                    QueryToReference::Map(match &frames.query {
                        None => io::read_query_map(p, n_query)?,
                        Some(_) => io::read_query_map_by_frame(p)?,
                    })
                }
                (None, Some(p)) => {
                    inputs.push(InputFile::hash("", "ground-truth", p)?);
                    let n_frames = frames
                        .query
                        .as_ref()
                        .and_then(|f| f.last().map(|&l| l + 1))
                        .unwrap_or(n_query);
                    let mut map = io::read_ground_truth_for(p, Some(n_frames))
                        .with_context(|| format!("--ground-truth {}", p.display()))?;
                    if map.iter().all(Vec::is_empty) {
                        bail!(
                            "--ground-truth {}: lists no correct reference for any query, so nothing can be judged",
                            p.display()
                        );
                    }
                    // The reader refused any query index of n_frames or more.
                    let worst = map.iter().flatten().max().copied();
                    let last_ref = frames
                        .reference
                        .as_ref()
                        .and_then(|f| f.last().copied())
                        .unwrap_or(n_reference - 1);
                    if let Some(r) = worst.filter(|&r| r > last_ref) {
                        bail!(
                            "--ground-truth {}: reference {r} is listed, but the reference's last place is {last_ref} (are the indices 1-based, or of another image list?)",
                            p.display()
                        );
                    }
                    map.resize(n_frames, Vec::new());
                    QueryToReference::Map(map)
                }
                (None, None) if a.query_offset != 0 => QueryToReference::Offset(a.query_offset),
                (None, None) => QueryToReference::Identity,
            };
            let tolerance = match (a.tolerance, &a.ground_truth) {
                (Some(t), _) => t,
                (None, Some(_)) => {
                    notes.push(
                        "tolerance 0: exactly the references the --ground-truth file lists count as correct"
                            .into(),
                    );
                    0
                }
                (None, None) => {
                    notes.push(format!(
                        "no --tolerance given: a match counts as correct within the default \
                         {DEFAULT_TOLERANCE} frames"
                    ));
                    DEFAULT_TOLERANCE
                }
            };
            GroundTruth::frames_of_rows(n_reference, n_query, tolerance, mapping, frames.clone())?
        }
    };
    // Explicit query sets name original query frames.
    let selection = match (&a.queries_file, a.queries.as_str()) {
        (Some(p), _) => {
            inputs.push(InputFile::hash("", "query-list", p)?);
            QuerySelection::Explicit(
                gt.query_columns(&io::read_query_list(p)?)
                    .with_context(|| format!("--queries-file {}", p.display()))?,
            )
        }
        (None, "common") => QuerySelection::Common,
        (None, "all") => QuerySelection::All,
        (None, list) => QuerySelection::Explicit(
            gt.query_columns(&io::parse_query_list(list)?)
                .context("--queries")?,
        ),
    };
    let mut settings = EvalSettings::paper(&gt);
    settings.convention = Convention {
        thresholds: match a.thresholds {
            ThresholdsArg::EveryDistinctScore => Thresholds::EveryDistinctScore,
            ThresholdsArg::VprTutorialLinspace100 => Thresholds::VprTutorialLinspace100,
        },
        recall: match a.recall_denominator {
            RecallArg::QueriesWithTrueMatch => RecallDenominator::QueriesWithTrueMatch,
            RecallArg::CorrectBestMatches => RecallDenominator::CorrectBestMatches,
        },
    };
    settings.recall_ks = a.recall_k.clone();
    clock.lap("load inputs (read, sha256)");
    let evaluation = spl_eval::evaluate(&methods, &gt, &selection, &settings)?;
    record.resolve("tolerance", gt.tolerance());
    record.resolve("eval_settings", &settings);
    clock.lap("evaluate (every metric and sweep)");
    let e = &a.experiment;
    let image_lists = match (&a.reference_images, &a.query_images) {
        (Some(r), Some(q)) => Some((
            spl_core::images::from_path(r)?,
            spl_core::images::from_path(q)?,
        )),
        _ => None,
    };
    let report = Report {
        provenance: Provenance::new(
            std::env::args().collect(),
            inputs,
            Experiment {
                dataset: e.dataset.clone(),
                reference: e.reference.clone(),
                query: e.query.clone(),
                tw: e.tw,
                weights: e.weights.clone(),
                notes,
            },
        ),
        evaluation,
    };
    let out = &a.common.out;
    let mut files = Outputs::default();
    let mut figures = Vec::new();
    if !a.no_figures {
        plot::load_font(a.common.font.as_deref())?;
        for (stem, chart) in [
            ("pr", plot::pr_chart(&report)),
            ("auc_vs_tolerance", plot::auc_vs_tolerance_chart(&report)),
        ] {
            add_figure(
                &mut files,
                &mut figures,
                out,
                stem,
                plot::render(&chart, &out.join(stem))?,
            );
        }
        if let Some((refs, qs)) = &image_lists {
            let input = strip::StripInput {
                title: plot_title(&report, "Top-1 matches"),
                caption: plot::caption(&report),
                methods: methods
                    .iter()
                    .map(|m| (m.label.as_str(), &m.matches))
                    .collect(),
                gt: &gt,
                queries: &report.evaluation.queries,
                reference_images: refs,
                query_images: qs,
                n_places: a.strip_places,
            };
            add_figure(
                &mut files,
                &mut figures,
                out,
                "strip",
                strip::strip(&input, &out.join("strip"))?,
            );
        }
    } else if image_lists.is_some() {
        bail!("--no-figures and --reference-images/--query-images contradict each other");
    }
    clock.lap("figures");
    let fig_refs: Vec<&str> = figures.iter().map(String::as_str).collect();
    // `report.to_json()` with the run record as one more field, `"record"`.
    let metrics = serde_json::to_string_pretty(&record.attach(&report))? + "\n";
    files.add(out.join("metrics.json"), metrics);
    files.add(out.join("metrics.csv"), report.metrics_csv());
    files.add(out.join("pr_curves.csv"), report.pr_csv());
    files.add(out.join("report.md"), report.markdown(&fig_refs));
    // One unit: claimed, written beside the folder and swapped in whole,
    // with metrics.json naming the run and the other files by digest.
    files.write_run(out, &EVALUATE_OUTPUTS, "metrics.json", a.common.force)?;
    clock.lap("render and write outputs");
    print_summary(&report, &files);
    Ok(())
}

/// Stage timings for --timings.
struct Clock {
    on: bool,
    last: std::time::Instant,
}

impl Clock {
    fn new(on: bool) -> Self {
        Clock {
            on,
            last: std::time::Instant::now(),
        }
    }

    fn lap(&mut self, what: &str) {
        let now = std::time::Instant::now();
        if self.on {
            eprintln!("timing: {what}: {:.3} s", (now - self.last).as_secs_f64());
        }
        self.last = now;
    }
}

fn plot_title(report: &Report, what: &str) -> String {
    let e = &report.provenance.experiment;
    match (&e.dataset, &e.reference, &e.query) {
        (Some(d), Some(r), Some(q)) => format!(
            "{what} — {d}: {r} → {q}, tolerance {}",
            report.evaluation.ground_truth.tolerance
        ),
        _ => format!(
            "{what}, tolerance {}",
            report.evaluation.ground_truth.tolerance
        ),
    }
}

fn add_figure(
    files: &mut Outputs,
    names: &mut Vec<String>,
    out: &Path,
    stem: &str,
    r: plot::Rendered,
) {
    files.add(out.join(format!("{stem}.png")), r.png);
    files.add(out.join(format!("{stem}.svg")), r.svg);
    names.push(format!("{stem}.png"));
}

fn print_summary(report: &Report, files: &Outputs) {
    let ev = &report.evaluation;
    for n in &report.provenance.experiment.notes {
        if n.starts_with("no --tolerance given")
            || n.starts_with("tolerance 0: exactly")
            || n.ends_with("could not be checked to be one run's")
        {
            eprintln!("spl-eval: {n}");
        }
    }
    eprintln!("convention {}; {}", ev.convention, ev.queries.describe());
    if let Some(sk) = &ev.ground_truth.skipped_frames {
        eprintln!(
            "frames skipped at extraction: {}; ground truth is by original frame",
            sk.describe()
        );
    }
    for m in &ev.methods {
        eprintln!(
            "{:>16}: AUC {:.4}  R@100P {:.4}  R@1 {:.4}  (tolerance {})",
            m.label, m.auc, m.recall_at_100_precision, m.recall_at_1, ev.ground_truth.tolerance
        );
    }
    for p in files.paths() {
        println!("{}", p.display());
    }
}

fn tables_cmd(a: &TablesArgs) -> Result<()> {
    let reports = a
        .reports
        .iter()
        .map(|p| Report::read_json(p).with_context(|| format!("reading {}", p.display())))
        .collect::<Result<Vec<_>>>()?;
    let mut md = tables::multi_run_tables(&reports);
    md.push_str("\n## Inputs\n\n| Report | SHA-256 |\n|---|---|\n");
    for p in &a.reports {
        md.push_str(&format!(
            "| `{}` | `{}` |\n",
            p.display(),
            spl_core::sha256_file(p)?
        ));
    }
    let mut files = Outputs::default();
    files.add(a.out.clone(), md);
    files.write(a.force)?;
    println!("{}", a.out.display());
    Ok(())
}

/// Reads a points CSV and the caption lines that name it and this tool.
fn points_and_caption(
    path: &Path,
    x: &str,
    captions: &[String],
) -> Result<(Vec<io::Point>, Vec<String>)> {
    let points = io::read_points(path, x).with_context(|| format!("reading {}", path.display()))?;
    let caption = plot::points_caption(path, captions)?;
    Ok((points, caption))
}

/// Renders one chart as STEM.png / STEM.svg into `common.out`.
fn write_chart(common: &CommonArgs, stem: &str, chart: &plot::LineChart) -> Result<()> {
    for p in plot::write_chart(chart, &common.out, stem, common.force)? {
        println!("{}", p.display());
    }
    Ok(())
}

fn points_cmd(a: &PointsArgs, latency: bool) -> Result<()> {
    let x = if latency { "latency_s" } else { "tw" };
    let (points, caption) = points_and_caption(&a.points, x, &a.captions)?;
    plot::load_font(a.common.font.as_deref())?;
    let (stem, chart) = if latency {
        (
            "auc_vs_latency",
            plot::auc_vs_latency_chart(&points, caption)?,
        )
    } else {
        ("auc_vs_tw", plot::auc_vs_tw_chart(&points, caption))
    };
    write_chart(&a.common, stem, &chart)
}

fn sweep_cmd(a: &SweepArgs) -> Result<()> {
    if a.stem.is_empty() || a.stem.contains('/') {
        bail!("--stem {:?}: expected a file stem without '/'", a.stem);
    }
    let (points, caption) = points_and_caption(&a.points, &a.x_column, &a.captions)?;
    plot::load_font(a.common.font.as_deref())?;
    let x_label = a.x_label.clone().unwrap_or_else(|| a.x_column.clone());
    let chart = plot::auc_vs_level_chart(&points, &a.title, &x_label, caption);
    write_chart(&a.common, &a.stem, &chart)
}

fn main() {
    let (cli, settings) = spl_core::record::parse_args::<Cli>();
    let record = RunRecord::start("spl-eval", env!("CARGO_PKG_VERSION")).with_settings(settings);
    let r = match &cli.cmd {
        Cmd::Evaluate(a) => evaluate(a, record),
        Cmd::Tables(a) => tables_cmd(a),
        Cmd::PlotTw(a) => points_cmd(a, false),
        Cmd::PlotLatency(a) => points_cmd(a, true),
        Cmd::PlotSweep(a) => sweep_cmd(a),
    };
    if let Err(e) = r {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
