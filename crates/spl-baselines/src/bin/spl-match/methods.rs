//! The arguments of each method's subcommand, each beside the function that
//! turns them into the library's parameters (the help texts of the
//! subcommands themselves are on `cli::Method`).

use crate::common::{Common, DiffArgs};
use clap::Args;
use spl_baselines::run::MethodSpec;
use spl_baselines::{
    AbleDistance, AbleParams, DeltaParams, FanOutWindow, FusionParams, HmmParams, IsmParams,
    McnParams, McnProjection, McnTies, Metric, OprOutput, OprParams, PairwiseParams, SearchWindow,
    SeqSlamParams, VprParams,
};
use std::path::PathBuf;

// `spl-match pairwise`.
#[derive(Args, Debug)]
pub(crate) struct PairwiseArgs {
    /// Single-frame similarity.
    #[arg(long, value_enum, default_value_t = Metric::Cosine)]
    metric: Metric,
    #[command(flatten)]
    pub(crate) common: Common,
}

impl PairwiseArgs {
    pub(crate) fn params(&self) -> PairwiseParams {
        PairwiseParams::new().metric(self.metric)
    }
}

// `spl-match seqslam`.
#[derive(Args, Debug)]
pub(crate) struct SeqslamArgs {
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
    pub(crate) common: Common,
}

impl SeqslamArgs {
    /// The parameters; a note about the default difference into `notes`.
    pub(crate) fn params(&self, notes: &mut Vec<String>) -> SeqSlamParams {
        SeqSlamParams::new()
            .ds(self.ds)
            .vmin(self.vmin)
            .vmax(self.vmax)
            .r_window(self.r_window)
            .window(self.window)
            .difference(self.diff.resolve("seqslam", &self.common, notes))
            .contrast_enhancement(!self.diff.no_contrast)
            .contrast_r(self.diff.contrast_r)
    }
}

// `spl-match delta`.
#[derive(Args, Debug)]
pub(crate) struct DeltaArgs {
    /// Sequence length L (even).
    #[arg(long, default_value_t = 16)]
    l: usize,
    #[command(flatten)]
    pub(crate) common: Common,
}

impl DeltaArgs {
    pub(crate) fn params(&self) -> DeltaParams {
        DeltaParams::new().l(self.l)
    }
}

// `spl-match hmm`.
#[derive(Args, Debug)]
pub(crate) struct HmmArgs {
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
    pub(crate) common: Common,
}

impl HmmArgs {
    /// The parameters; a note about the default difference into `notes`.
    pub(crate) fn params(&self, notes: &mut Vec<String>) -> HmmParams {
        HmmParams::new()
            .length(self.length)
            .min_step(self.min_step)
            .max_step(self.max_step)
            .p_advance(self.p_advance)
            .place_prior(!self.no_place_prior)
            .r_window(self.r_window)
            .difference(self.diff.resolve("hmm", &self.common, notes))
            .contrast_enhancement(!self.diff.no_contrast)
            .contrast_r(self.diff.contrast_r)
    }
}

// `spl-match able`.
#[derive(Args, Debug)]
pub(crate) struct AbleArgs {
    /// Frames concatenated.
    #[arg(long, default_value_t = 10)]
    length: usize,
    /// Distance of the concatenations.
    #[arg(long, value_enum, default_value_t = AbleDistance::Hamming)]
    distance: AbleDistance,
    #[command(flatten)]
    pub(crate) common: Common,
}

impl AbleArgs {
    pub(crate) fn params(&self) -> AbleParams {
        AbleParams::new()
            .length(self.length)
            .distance(self.distance)
    }
}

// `spl-match opr`.
#[derive(Args, Debug)]
pub(crate) struct OprArgs {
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
    pub(crate) common: Common,
}

impl OprArgs {
    pub(crate) fn params(&self) -> OprParams {
        OprParams::new()
            .fan_out(self.fan_out)
            .expansion_rate(self.expansion_rate)
            .non_match_cost(self.non_match_cost)
            .output(self.output)
    }
}

// `spl-match vpr`.
#[derive(Args, Debug)]
pub(crate) struct VprArgs {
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
    pub(crate) common: Common,
}

impl VprArgs {
    pub(crate) fn params(&self) -> VprParams {
        VprParams::new()
            .fan_out(self.fan_out)
            .expansion_rate(self.expansion_rate)
            .non_match_cost(self.non_match_cost)
            .lost_window(self.lost_window)
            .lost_ratio(self.lost_ratio)
            .candidate_fraction(self.candidate_fraction)
            .output(self.output)
    }
}

// `spl-match ism`.
#[derive(Args, Debug)]
pub(crate) struct IsmArgs {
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
    pub(crate) common: Common,
}

impl IsmArgs {
    pub(crate) fn params(&self) -> IsmParams {
        IsmParams::new()
            .fan_out(self.fan_out)
            .non_matching_cost(self.non_matching_cost)
            .window(self.fan_out_window)
    }
}

// `spl-match mcn`.
#[derive(Args, Debug)]
pub(crate) struct McnArgs {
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
    pub(crate) common: Common,
}

impl McnArgs {
    pub(crate) fn params(&self) -> McnParams {
        McnParams::new()
            .projection_dim(self.projection_dim)
            .sparsity(self.sparsity)
            .cells_per_column(self.cells_per_column)
            .connections_per_column(self.connections_per_column)
            .min_column_activity(self.min_column_activity)
            .columns_per_pattern(self.columns_per_pattern)
            .max_active_columns(self.max_active_columns)
            .prob_additional_connection(self.prob_additional_connection)
            .ties(self.ties)
            .random_projection(self.projection)
            .seed(self.seed)
    }
}

// `spl-match fusion`.
#[derive(Args, Debug)]
pub(crate) struct FusionArgs {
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
    /// Per-place bias correction: each place's z-score is lowered by its summed z-scores over the
    /// past query frames over (frames seen + K), so that a place that resembles every query frame
    /// stops drawing the belief; 0 turns it off.
    #[arg(
        long,
        value_name = "K",
        default_value_t = 10.0,
        allow_negative_numbers = true
    )]
    hub_frames: f64,
    /// Fast similarities: each frame's similarity to every place in a K-dimensional subspace
    /// fitted on the reference (seconds to fit), then the --rescore best places exactly. Default:
    /// exact similarities.
    #[arg(long, value_name = "K")]
    similarity_dim: Option<usize>,
    /// With --similarity-dim: places computed again exactly per frame.
    #[arg(long, value_name = "M", default_value_t = 64)]
    rescore: usize,
    #[command(flatten)]
    pub(crate) common: Common,
}

impl FusionArgs {
    /// The parameters and the position files (reference, query) when given.
    pub(crate) fn spec(&self) -> MethodSpec {
        MethodSpec::Fusion {
            params: FusionParams::new()
                .vision(!self.no_vision)
                .vision_outlier(self.vision_outlier)
                .vision_factors(self.vision_factors.clone())
                .vision_snr(self.vision_snr)
                .sigma_steps(self.sigma_steps.clone())
                .position_outlier(self.position_outlier)
                .speeds(self.speeds.clone())
                .speed_prior(self.speed_prior.clone())
                .jump(self.jump)
                .forget(self.forget)
                .confidence_radius(self.confidence_radius)
                .hub_frames(self.hub_frames)
                .similarity_dim(self.similarity_dim)
                .rescore(self.rescore),
            positions: self
                .reference_positions
                .clone()
                .zip(self.query_positions.clone()),
        }
    }
}
