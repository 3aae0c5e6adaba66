//! `spl-match`: run a classical place-recognition method on two traversals.
//!
//! Thin driver: argument parsing and the progress bar here; loading, matching
//! and writing live in `spl_baselines::run`.

use anyhow::{Context, Result};
use clap::{Args, CommandFactory, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use spl_baselines::run::{run, MatchInputs, MatrixKind, MethodSpec, RunConfig};
use spl_baselines::FusionParams;
use spl_baselines::VprParams;
use spl_baselines::{
    AbleDistance, AbleParams, DeltaParams, Difference, HmmParams, Metric, OprOutput, OprParams,
    PairwiseParams, PixelParams, SearchWindow, SeqSlamParams,
};
use spl_baselines::{FanOutWindow, IsmParams};
use spl_baselines::{McnParams, McnProjection, McnTies};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Match a query traversal against a reference traversal with a classical method
/// (pairwise, SeqSLAM, Delta Descriptors, HMM, ABLE, OPR, ISM, MCN) or the fusion filter of vision
/// and positions (beyond the paper), writing the same outputs as
/// SPL localisation into --out:
///
///   scores.npy   [reference × query] float32, higher = better, NaN = query not scored
///   matches.csv  query,reference,score: best match and confidence per query
///   run.json     method, parameters, inputs (paths, sha256), timings, command, and
///                "frames": each row's original frame when spl-extract --skip-bad left
///                unreadable images out (read from the descriptors' .json sidecar)
///
/// Inputs: --reference and --query are each a descriptor .npy [frames × dim] or a
/// folder of images (.png/.jpg, natural order of names), which go through
/// OpenSeqSLAM's pixel front-end (grey, optional resize, 8×8 patch normalisation);
/// or --matrix, a precomputed [reference × query] difference or similarity .npy.
///
/// Example (OpenSeqSLAM on Nordland, pixel front-end):
///   spl-match seqslam --reference nordland_64x32/summer --query nordland_64x32/winter --out runs/seqslam
#[derive(Parser, Debug)]
#[command(
    name = "spl-match",
    version,
    propagate_version = true,
    verbatim_doc_comment
)]
struct Cli {
    #[command(subcommand)]
    method: Method,
}

#[derive(Subcommand, Debug)]
enum Method {
    /// Single-frame matching: cosine similarity or negative L2 distance of descriptors.
    Pairwise {
        /// Single-frame similarity.
        #[arg(long, value_enum, default_value_t = Metric::Cosine)]
        metric: Metric,
        #[command(flatten)]
        common: Common,
    },
    /// SeqSLAM exactly as OpenSeqSLAM: contrast-enhanced difference matrix, trajectory
    /// search over velocities, ratio score. matches.csv's confidence is 1 − ratio (ratio ≤ 0.9
    /// ⇔ ≥ 0.1), not the column maximum of scores.npy (the negated trajectory scores, −∞ where
    /// no trajectory reaches): a PR curve from scores.npy gives other numbers than spl-eval's
    /// from matches.csv.
    Seqslam {
        /// Sequence length (even); a trajectory spans ds + 1 frames.
        #[arg(long, default_value_t = 10)]
        ds: usize,
        /// Slowest velocity (reference frames per query frame).
        #[arg(long, default_value_t = 0.8)]
        vmin: f64,
        /// Fastest velocity.
        #[arg(long, default_value_t = 1.2)]
        vmax: f64,
        /// Width of the window around the best match excluded from the ratio test (even).
        #[arg(long, default_value_t = 10)]
        r_window: usize,
        /// Search window: centred (OpenSeqSLAM) or causal (past frames only, online).
        #[arg(long, value_enum, default_value_t = SearchWindow::Centred)]
        window: SearchWindow,
        #[command(flatten)]
        diff: DiffArgs,
        #[command(flatten)]
        common: Common,
    },
    /// Delta Descriptors: mean of the next L/2 frames minus mean of the previous L/2
    /// (zero padding), matched by cosine similarity.
    Delta {
        /// Sequence length L (even).
        #[arg(long, default_value_t = 16)]
        l: usize,
        #[command(flatten)]
        common: Common,
    },
    /// HMM after Hansen & Browning 2014: Viterbi over the last T frames with moves of
    /// min-step…max-step places per frame; confidence as SeqSLAM's.
    Hmm {
        /// Frames in the local query sequence.
        #[arg(long, default_value_t = 10)]
        length: usize,
        /// Smallest move per query frame (reference places).
        #[arg(long, default_value_t = 0)]
        min_step: usize,
        /// Largest move per query frame.
        #[arg(long, default_value_t = 2)]
        max_step: usize,
        /// Probability of advancing exactly one reference place per query frame
        /// (the other steps share the rest equally).
        #[arg(long, default_value_t = 0.88)]
        p_advance: f64,
        /// Use the emissions as they are, without dividing by each place's prior
        /// (its mean posterior over the query traversal).
        #[arg(long)]
        no_place_prior: bool,
        /// Width of the window excluded from the ratio test (even).
        #[arg(long, default_value_t = 10)]
        r_window: usize,
        #[command(flatten)]
        diff: DiffArgs,
        #[command(flatten)]
        common: Common,
    },
    /// ABLE (Arroyo et al. 2015): distance of the concatenated descriptors of the last
    /// `length` frames (Hamming of mean-binarised descriptors by default).
    Able {
        /// Frames concatenated.
        #[arg(long, default_value_t = 10)]
        length: usize,
        /// Distance of the concatenations.
        #[arg(long, value_enum, default_value_t = AbleDistance::Hamming)]
        distance: AbleDistance,
        #[command(flatten)]
        common: Common,
    },
    /// OPR (Vysotska & Stachniss 2016): lazy best-first search in the data-association graph
    /// (node cost 1/cosine similarity, fan-out ±K); reports the final best path.
    Opr {
        /// Reference places reachable either side per query frame.
        #[arg(long, default_value_t = 5)]
        fan_out: usize,
        /// Expansion rate of the pruning heuristic.
        #[arg(long, default_value_t = 0.7)]
        expansion_rate: f64,
        /// Node cost above which a match is 'hidden' (non-matching).
        #[arg(long, default_value_t = 6.0)]
        non_match_cost: f64,
        /// Final best path (the reference app's output) or online hypotheses.
        #[arg(long, value_enum, default_value_t = OprOutput::FinalPath)]
        output: OprOutput,
        #[command(flatten)]
        common: Common,
    },
    /// VPR (Vysotska & Stachniss 2017): OPR's lazy search that relocalises by hashing when lost,
    /// as the authors' vpr_relocalization code does (its "dimensions hashing").
    ///
    /// At the first query, and after the last --lost-window nodes of the best path were more
    /// than --lost-ratio hidden (node cost above --non-match-cost), the search restarts from the
    /// cheapest of the reference frames the query's binarised descriptor votes for (inverted
    /// index, idf weights, votes within the top --candidate-fraction of their range). Node cost
    /// 1/cosine similarity. matches.csv and scores.npy as OPR's (confidence −cost; scores
    /// −accumulated cost, −inf where the search never went; accumulated costs restart at each
    /// relocalisation). Descriptors only (no --matrix).
    Vpr {
        /// Reference places reachable either side per query frame.
        #[arg(long, default_value_t = 5)]
        fan_out: usize,
        /// Expansion rate of the pruning heuristic.
        #[arg(long, default_value_t = 0.7)]
        expansion_rate: f64,
        /// Node cost above which a node is 'hidden' (the reference's example config: 3.7).
        #[arg(long, default_value_t = 3.7)]
        non_match_cost: f64,
        /// Path nodes looked at to decide whether the robot is lost.
        #[arg(long, default_value_t = 5)]
        lost_window: usize,
        /// Lost when more than this fraction of the window is hidden.
        #[arg(long, default_value_t = 0.8)]
        lost_ratio: f64,
        /// Relocalisation candidates: votes at least min + fraction·(max − min).
        #[arg(long, default_value_t = 0.7)]
        candidate_fraction: f64,
        /// Final best path (the reference app's output) or online hypotheses.
        #[arg(long, value_enum, default_value_t = OprOutput::FinalPath)]
        output: OprOutput,
        #[command(flatten)]
        common: Common,
    },
    /// ISM (Vysotska et al. 2015): the shortest path through the data-association graph over the
    /// whole query traversal (offline), as the authors' image_sequence_matcher code finds it.
    ///
    /// Node cost: 1/cosine similarity (1/max(s, 1e-9)); with --matrix, a similarity matrix gets
    /// the same, a difference matrix is used as the costs themselves (the reference code's input;
    /// no negative values). matches.csv: the path's node for every query, confidence
    /// non_matching_cost − cost (> 0: a match; ≤ 0: 'hidden', non-matching, ranked below every
    /// match). scores.npy: −(accumulated cost of the cheapest path to each node), as for OPR;
    /// only entries of one column compare.
    Ism {
        /// Fan-out K ≥ 1: how far the path may move through the reference per query frame (see
        /// --fan-out-window). 5 as in the reference's demo.sh and README ("typical value is 5").
        #[arg(long, default_value_t = 5)]
        fan_out: usize,
        /// Cost from which a path node is 'hidden' (non-matching) rather than a match. 6.0 as in
        /// the reference's demo.sh; with costs 1/cosine, a similarity of 1/6.
        #[arg(long, default_value_t = 6.0)]
        non_matching_cost: f64,
        /// reference: places r−K … r+K−1 of the next frame, the graph the reference code builds;
        /// symmetric: r−K … r+K, as its docstring describes (and OPR builds).
        #[arg(long, value_enum, default_value_t = FanOutWindow::Reference)]
        fan_out_window: FanOutWindow,
        #[command(flatten)]
        common: Common,
    },
    /// MCN (Neubert, Schubert & Protzel, RA-L 2019): sLSBH binary codes (a seeded random
    /// projection, the largest and the smallest s·m projections set) feed a minicolumn network
    /// that learns the reference sequence; it then runs on the query with learning off. scores.npy
    /// holds the Jaccard index of the two frames' winner cells (0…1). Descriptors only (no
    /// --matrix). Defaults from the ports of the authors' MATLAB (see the rustdoc of
    /// spl_baselines::mcn). Settings whose network could need more than 8 GiB on the given
    /// traversals (up to --columns-per-pattern new columns per reference frame, each of
    /// --cells-per-column cells, and the winner cells of up to --max-active-columns columns per
    /// frame) are refused before any work, as are --sparsity values that set every bit.
    Mcn {
        /// Random projections m; codes have 2m bits.
        #[arg(long, default_value_t = 4096)]
        projection_dim: usize,
        /// Fraction s of each half of the code that is set (round(s·m) bits).
        #[arg(long, default_value_t = 0.25)]
        sparsity: f64,
        /// Cells per minicolumn.
        #[arg(long, default_value_t = 32)]
        cells_per_column: usize,
        /// Feed-forward connections per minicolumn (drawn from a frame's set bits).
        #[arg(long, default_value_t = 200)]
        connections_per_column: usize,
        /// Activity (fraction of connections on set bits) a column must exceed while learning.
        #[arg(long, default_value_t = 0.75)]
        min_column_activity: f64,
        /// Fewest active columns per reference frame (k_min): new columns top them up.
        #[arg(long, default_value_t = 50)]
        columns_per_pattern: usize,
        /// Most active columns kept per frame (k_max).
        #[arg(long, default_value_t = 100)]
        max_active_columns: usize,
        /// Probability of a connection to a cell the column already predicts.
        #[arg(long, default_value_t = 0.05)]
        prob_additional_connection: f64,
        /// Columns tied with the k_max-th activity: include all (MATLAB) or truncate to k_max.
        #[arg(long, value_enum, default_value_t = McnTies::Include)]
        ties: McnTies,
        /// The random projection of the codes: seeded Hadamard rotations (H·S·H·S·H·S, unit and
        /// orthogonal projections in O(m log dim) per frame), or a dense Gaussian matrix with
        /// unit rows (the authors' kind; 2·dim·m flops per frame, most of MCN's time at 4,096-d).
        #[arg(long, value_enum, default_value_t = McnProjection::Hadamard)]
        projection: McnProjection,
        /// Seed of the projection and of the network's random draws.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[command(flatten)]
        common: Common,
    },
    /// Fusion filter (not in the paper): a bank of discrete Bayes filters over the reference
    /// places that fuses the descriptors with the query's positions, each model with its own
    /// vision sharpness (calibrated on the reference alone), position noise scale and speed,
    /// weighted online by how well it predicts what it sees. No noise scale is given: the filter
    /// finds out from the data how far to trust the positions. Causal: each match uses only the
    /// frames up to it.
    ///
    /// With --reference-positions and --query-positions it reads positions (one x,y row per
    /// frame, CSV or .npy, the same planar unit for both); without them, descriptors only; with
    /// --no-vision, positions only. matches.csv: the posterior's arg-max and, as confidence, its
    /// mass within ±--confidence-radius places. scores.npy: the posterior (each column sums to 1).
    /// Descriptors only (no --matrix). The model and every default: rustdoc of
    /// spl_baselines::fusion.
    Fusion {
        /// Reference positions, one x,y row per reference frame.
        #[arg(long, requires = "query_positions")]
        reference_positions: Option<PathBuf>,
        /// Query positions, one x,y row per query frame (GPS, odometry; as imperfect as they are).
        #[arg(long, requires = "reference_positions")]
        query_positions: Option<PathBuf>,
        /// Positions only: ignore the descriptors.
        #[arg(long, requires = "query_positions")]
        no_vision: bool,
        /// Probability ρ that vision says nothing about a frame, in (0, 1).
        #[arg(long, default_value_t = 0.5)]
        vision_outlier: f64,
        /// Factors of the reference-calibrated vision signal-to-noise μ_ref in the bank, each in (0, 1].
        #[arg(long, value_delimiter = ',', default_value = "0.5,0.25,0.125")]
        vision_factors: Vec<f64>,
        /// The vision signal-to-noise μ_ref to use instead of calibrating it on the reference (whose
        /// neighbouring frames must resemble each other for the calibration).
        #[arg(long)]
        vision_snr: Option<f64>,
        /// Position noise scales of the bank in mean reference steps (the route's extent is added).
        #[arg(long, value_delimiter = ',', default_value = "0.1,0.5,2,8,32")]
        sigma_steps: Vec<f64>,
        /// Probability ε that a position is an outlier, in (0, 1).
        #[arg(long, default_value_t = 0.05)]
        position_outlier: f64,
        /// Query speeds of the bank, reference places per query frame.
        #[arg(long, value_delimiter = ',', default_value = "0.5,1,2")]
        speeds: Vec<f64>,
        /// Prior weight of each speed (one per speed).
        #[arg(long, value_delimiter = ',', default_value = "0.1,0.8,0.1")]
        speed_prior: Vec<f64>,
        /// Probability per frame of a jump to anywhere (recovery from a lost track), in [0, 1).
        #[arg(long, default_value_t = 1e-3)]
        jump: f64,
        /// Forgetting λ of the model weights, in (0, 1]; 1 = plain Bayesian model averaging.
        #[arg(long, default_value_t = 0.99)]
        forget: f64,
        /// Half-width of the window whose posterior mass is the confidence.
        #[arg(long, default_value_t = 2)]
        confidence_radius: usize,
        #[command(flatten)]
        common: Common,
    },
}

/// Difference matrix options of SeqSLAM and HMM.
#[derive(Args, Debug)]
struct DiffArgs {
    /// How D is computed: sad (OpenSeqSLAM's, meant for patch-normalised pixels; the default),
    /// cosine or l2. On CNN descriptors cosine is usually the better choice; spl-match says so
    /// when the default meets a descriptor .npy.
    #[arg(long, value_enum)]
    difference: Option<Difference>,
    /// Skip local contrast enhancement.
    #[arg(long)]
    no_contrast: bool,
    /// Contrast-enhancement window R (even; R + 1 rows).
    #[arg(long, default_value_t = 10)]
    contrast_r: usize,
}

impl DiffArgs {
    /// `--difference`, or `sad` with a note (printed after the run) when the
    /// default meets descriptors (a `.npy` traversal) rather than images
    /// (issue 19).
    fn resolve(&self, method: &str, common: &Common, notes: &mut Vec<String>) -> Difference {
        if let Some(d) = self.difference {
            return d;
        }
        let npy = |p: &Option<PathBuf>| {
            p.as_ref()
                .is_some_and(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("npy")))
        };
        if npy(&common.reference) || npy(&common.query) {
            notes.push(format!(
                "spl-match {method}: note: --difference sad (the default, OpenSeqSLAM's for \
                 patch-normalised pixels) on descriptors; --difference cosine usually suits CNN \
                 descriptors better"
            ));
        }
        Difference::Sad
    }
}

#[derive(Args, Debug)]
struct Common {
    /// Reference traversal: descriptor .npy [frames × dim] or image folder.
    #[arg(long, requires = "query", required_unless_present = "matrix")]
    reference: Option<PathBuf>,
    /// Query traversal: descriptor .npy [frames × dim] or image folder.
    #[arg(long, requires = "reference")]
    query: Option<PathBuf>,
    /// Precomputed [reference × query] matrix .npy instead of traversals.
    #[arg(long, conflicts_with_all = ["reference", "query"])]
    matrix: Option<PathBuf>,
    /// What --matrix holds.
    #[arg(long, value_enum, default_value_t = MatrixKind::Difference, requires = "matrix")]
    matrix_kind: MatrixKind,
    /// Resize images to WIDTHxHEIGHT before patch normalisation. Default: no resize, images
    /// at their own size, which is not OpenSeqSLAM's setting: it resizes to 64x32 (pass
    /// --resize 64x32), and native-size images can score far lower (about half the AUC on a
    /// 160x120 indoor route).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    resize: Option<(u32, u32)>,
    /// Side of the patch-normalisation patches.
    #[arg(long, default_value_t = 8)]
    patch: usize,
    /// Skip patch normalisation of images.
    #[arg(long)]
    no_patch_norm: bool,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Overwrite existing outputs.
    #[arg(long)]
    force: bool,
    /// Worker threads (default: all cores; at most 256).
    #[arg(long, value_parser = spl_core::threads::parse)]
    threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("expected WIDTHxHEIGHT, got {s:?}"))?;
    let p = |v: &str| {
        v.trim()
            .parse::<u32>()
            .map_err(|_| format!("bad number {v:?} in {s:?}"))
    };
    Ok((p(w)?, p(h)?))
}

fn main() -> ExitCode {
    match real_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

impl Method {
    /// The subcommand's name, as typed.
    fn name(&self) -> &'static str {
        match self {
            Method::Pairwise { .. } => "pairwise",
            Method::Seqslam { .. } => "seqslam",
            Method::Delta { .. } => "delta",
            Method::Hmm { .. } => "hmm",
            Method::Able { .. } => "able",
            Method::Opr { .. } => "opr",
            Method::Vpr { .. } => "vpr",
            Method::Ism { .. } => "ism",
            Method::Mcn { .. } => "mcn",
            Method::Fusion { .. } => "fusion",
        }
    }
}

/// Library parameter names that are not their option's name with `_` for `-`.
const RENAMED: [(&str, &str); 2] = [
    ("random_projection", "projection"),
    ("window", "fan-out-window"),
];

/// The option of `subcommand` that sets the library parameter `name`
/// (`columns_per_pattern` → `--columns-per-pattern`), if it has one.
fn option_for(subcommand: &str, name: &str) -> Option<String> {
    let cmd = Cli::command();
    let sub = cmd.find_subcommand(subcommand)?;
    let has = |long: &str| sub.get_arguments().any(|a| a.get_long() == Some(long));
    let kebab = name.replace('_', "-");
    if has(&kebab) {
        return Some(format!("--{kebab}"));
    }
    RENAMED
        .iter()
        .find(|(lib, long)| *lib == name && has(long))
        .map(|(_, long)| format!("--{long}"))
}

/// `text` with every `NAME = ` of a library parameter of `subcommand` written
/// as its option (`max_active_columns = 100` → `--max-active-columns = 100`).
fn options_in(subcommand: &str, text: &str) -> String {
    let cmd = Cli::command();
    let Some(sub) = cmd.find_subcommand(subcommand) else {
        return text.to_string();
    };
    let mut out = text.to_string();
    for long in sub.get_arguments().filter_map(|a| a.get_long()) {
        let lib = RENAMED
            .iter()
            .find(|(_, l)| *l == long)
            .map_or(long.replace('-', "_"), |(lib, _)| lib.to_string());
        let pattern = format!("{lib} = ");
        let mut rewritten = String::with_capacity(out.len());
        let mut rest = out.as_str();
        while let Some(i) = rest.find(&pattern) {
            let word_start = rest[..i]
                .chars()
                .next_back()
                .is_none_or(|c| !(c.is_alphanumeric() || c == '_' || c == '-'));
            rewritten.push_str(&rest[..i]);
            if word_start {
                rewritten.push_str(&format!("--{long} = "));
            } else {
                rewritten.push_str(&pattern);
            }
            rest = &rest[i + pattern.len()..];
        }
        rewritten.push_str(rest);
        out = rewritten;
    }
    out
}

/// A matcher's error as the command line should show it: a parameter named as
/// the option the user typed (`--sparsity`), other parameters in its reason
/// too, and descriptor rows named with their file.
fn for_the_command_line(
    e: spl_baselines::Error,
    subcommand: &str,
    reference: Option<&Path>,
    query: Option<&Path>,
) -> spl_baselines::Error {
    use spl_baselines::Error::Core;
    match e {
        Core(spl_core::Error::Param {
            name,
            value,
            reason,
        }) => Core(spl_core::Error::Param {
            name: option_for(subcommand, &name).unwrap_or(name),
            value,
            reason: options_in(subcommand, &reason),
        }),
        Core(spl_core::Error::ZeroNorm {
            what,
            first,
            count,
            total,
            rows,
            min_norm,
        }) => {
            let file = if what.starts_with("reference") {
                reference.map(|p| format!(" {} (--reference)", p.display()))
            } else if what.starts_with("query") {
                query.map(|p| format!(" {} (--query)", p.display()))
            } else {
                None
            };
            Core(spl_core::Error::ZeroNorm {
                what: format!("{what}{}", file.unwrap_or_default()),
                first,
                count,
                total,
                rows,
                min_norm,
            })
        }
        e => e,
    }
}

fn real_main() -> Result<()> {
    let (cli, settings) = spl_core::record::parse_args::<Cli>();
    let subcommand = cli.method.name();
    let record = spl_core::record::RunRecord::start("spl-match", env!("CARGO_PKG_VERSION"))
        .with_settings(settings);
    let mut notes = Vec::new();
    let (spec, common) = match cli.method {
        Method::Pairwise { metric, common } => (
            MethodSpec::Pairwise(PairwiseParams::new().metric(metric)),
            common,
        ),
        Method::Seqslam {
            ds,
            vmin,
            vmax,
            r_window,
            window,
            diff,
            common,
        } => (
            MethodSpec::SeqSlam(
                SeqSlamParams::new()
                    .ds(ds)
                    .vmin(vmin)
                    .vmax(vmax)
                    .r_window(r_window)
                    .window(window)
                    .difference(diff.resolve("seqslam", &common, &mut notes))
                    .contrast_enhancement(!diff.no_contrast)
                    .contrast_r(diff.contrast_r),
            ),
            common,
        ),
        Method::Delta { l, common } => (MethodSpec::Delta(DeltaParams::new().l(l)), common),
        Method::Hmm {
            length,
            min_step,
            max_step,
            p_advance,
            no_place_prior,
            r_window,
            diff,
            common,
        } => (
            MethodSpec::Hmm(
                HmmParams::new()
                    .length(length)
                    .min_step(min_step)
                    .max_step(max_step)
                    .p_advance(p_advance)
                    .place_prior(!no_place_prior)
                    .r_window(r_window)
                    .difference(diff.resolve("hmm", &common, &mut notes))
                    .contrast_enhancement(!diff.no_contrast)
                    .contrast_r(diff.contrast_r),
            ),
            common,
        ),
        Method::Able {
            length,
            distance,
            common,
        } => (
            MethodSpec::Able(AbleParams::new().length(length).distance(distance)),
            common,
        ),
        Method::Opr {
            fan_out,
            expansion_rate,
            non_match_cost,
            output,
            common,
        } => (
            MethodSpec::Opr(
                OprParams::new()
                    .fan_out(fan_out)
                    .expansion_rate(expansion_rate)
                    .non_match_cost(non_match_cost)
                    .output(output),
            ),
            common,
        ),
        Method::Vpr {
            fan_out,
            expansion_rate,
            non_match_cost,
            lost_window,
            lost_ratio,
            candidate_fraction,
            output,
            common,
        } => (
            MethodSpec::Vpr(
                VprParams::new()
                    .fan_out(fan_out)
                    .expansion_rate(expansion_rate)
                    .non_match_cost(non_match_cost)
                    .lost_window(lost_window)
                    .lost_ratio(lost_ratio)
                    .candidate_fraction(candidate_fraction)
                    .output(output),
            ),
            common,
        ),
        Method::Ism {
            fan_out,
            non_matching_cost,
            fan_out_window,
            common,
        } => (
            MethodSpec::Ism(
                IsmParams::new()
                    .fan_out(fan_out)
                    .non_matching_cost(non_matching_cost)
                    .window(fan_out_window),
            ),
            common,
        ),
        Method::Mcn {
            projection_dim,
            sparsity,
            cells_per_column,
            connections_per_column,
            min_column_activity,
            columns_per_pattern,
            max_active_columns,
            prob_additional_connection,
            ties,
            projection,
            seed,
            common,
        } => (
            MethodSpec::Mcn(
                McnParams::new()
                    .projection_dim(projection_dim)
                    .sparsity(sparsity)
                    .cells_per_column(cells_per_column)
                    .connections_per_column(connections_per_column)
                    .min_column_activity(min_column_activity)
                    .columns_per_pattern(columns_per_pattern)
                    .max_active_columns(max_active_columns)
                    .prob_additional_connection(prob_additional_connection)
                    .ties(ties)
                    .random_projection(projection)
                    .seed(seed),
            ),
            common,
        ),
        Method::Fusion {
            reference_positions,
            query_positions,
            no_vision,
            vision_outlier,
            vision_factors,
            vision_snr,
            sigma_steps,
            position_outlier,
            speeds,
            speed_prior,
            jump,
            forget,
            confidence_radius,
            common,
        } => (
            MethodSpec::Fusion {
                params: FusionParams::new()
                    .vision(!no_vision)
                    .vision_outlier(vision_outlier)
                    .vision_factors(vision_factors)
                    .vision_snr(vision_snr)
                    .sigma_steps(sigma_steps)
                    .position_outlier(position_outlier)
                    .speeds(speeds)
                    .speed_prior(speed_prior)
                    .jump(jump)
                    .forget(forget)
                    .confidence_radius(confidence_radius),
                positions: reference_positions.zip(query_positions),
            },
            common,
        ),
    };
    if let Some(n) = common.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("setting up the worker threads")?;
    }
    let inputs = match (common.matrix, common.reference, common.query) {
        (Some(path), _, _) => MatchInputs::Matrix {
            path,
            kind: common.matrix_kind,
        },
        (None, Some(reference), Some(query)) => MatchInputs::Traversals { reference, query },
        _ => anyhow::bail!("give --reference and --query, or --matrix"),
    };
    let bar = (!common.quiet).then(|| {
        let b = ProgressBar::new(0);
        b.set_style(
            ProgressStyle::with_template("matching [{bar:40}] {pos}/{len} queries ({eta})")
                .expect("valid template")
                .progress_chars("=> "),
        );
        b
    });
    let progress = bar.clone().map(|b| {
        let total = b.clone();
        spl_baselines::difference::Progress::new(move |n| b.inc(n as u64))
            .with_total(move |n| total.set_length(n as u64))
    });
    let cfg = RunConfig {
        method: spec,
        inputs,
        pixel: PixelParams::new()
            .resize(common.resize)
            .patch(common.patch)
            .patch_normalise(!common.no_patch_norm),
        out: common.out,
        force: common.force,
        command: std::env::args().collect(),
        record: Some(record),
        progress,
    };
    let (reference, query) = match &cfg.inputs {
        MatchInputs::Traversals { reference, query } => {
            (Some(reference.clone()), Some(query.clone()))
        }
        MatchInputs::Matrix { .. } => (None, None),
    };
    let summary = run(&cfg)
        .map_err(|e| for_the_command_line(e, subcommand, reference.as_deref(), query.as_deref()))
        .context("spl-match failed")?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    eprintln!(
        "{}: {} queries × {} references, {} matched, {:.2} s; wrote {}",
        summary.method,
        summary.n_query,
        summary.n_reference,
        summary.matched,
        summary.match_seconds,
        summary.out.display()
    );
    for (side, f) in [
        ("reference", &summary.frames.reference),
        ("query", &summary.frames.query),
    ] {
        if let Some(f) = f {
            eprintln!(
                "{side}: {} rows stand for frames {}..={} (spl-extract --skip-bad left {} out); \
                 matched over rows, run.json records each row's frame for spl-eval",
                f.len(),
                f.first().copied().unwrap_or(0),
                f.last().copied().unwrap_or(0),
                f.last().map_or(0, |&l| l + 1 - f.len())
            );
        }
    }
    for n in notes {
        eprintln!("{n}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn library_parameters_are_named_as_the_options_typed() {
        assert_eq!(
            option_for("mcn", "columns_per_pattern").as_deref(),
            Some("--columns-per-pattern")
        );
        assert_eq!(
            option_for("mcn", "random_projection").as_deref(),
            Some("--projection")
        );
        assert_eq!(
            option_for("ism", "window").as_deref(),
            Some("--fan-out-window")
        );
        assert_eq!(option_for("seqslam", "window").as_deref(), Some("--window"));
        assert_eq!(option_for("delta", "l").as_deref(), Some("--l"));
        assert_eq!(
            option_for("seqslam", "matrix_kind").as_deref(),
            Some("--matrix-kind")
        );
        assert_eq!(
            option_for("ism", "cost matrix [reference 0, query 1]"),
            None
        );
        assert_eq!(
            options_in(
                "mcn",
                "is larger than max_active_columns = 10 (with cells_per_column = 4, not \
                 xmax_active_columns = 1)"
            ),
            "is larger than --max-active-columns = 10 (with --cells-per-column = 4, not \
             xmax_active_columns = 1)"
        );
        assert_eq!(
            options_in(
                "seqslam",
                "with ds = 10, vmin = 0.8 and vmax = 1e9; ds + 1 frames"
            ),
            "with --ds = 10, --vmin = 0.8 and --vmax = 1e9; ds + 1 frames"
        );
    }
}
