//! The command line: the top-level help, and one subcommand per method with
//! its help text.

use crate::common::Common;
use crate::methods::{
    AbleArgs, DeltaArgs, FusionArgs, HmmArgs, IsmArgs, McnArgs, OprArgs, PairwiseArgs, SeqslamArgs,
    VprArgs,
};
use clap::{Parser, Subcommand};
use spl_baselines::run::MethodSpec;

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
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) method: Method,
}

#[derive(Subcommand, Debug)]
pub(crate) enum Method {
    /// Single-frame matching: cosine similarity or negative L2 distance of descriptors.
    Pairwise(PairwiseArgs),
    /// SeqSLAM exactly as OpenSeqSLAM: contrast-enhanced difference matrix, trajectory
    /// search over velocities, ratio score. matches.csv's confidence is 1 − ratio (ratio ≤ 0.9
    /// ⇔ ≥ 0.1), not the column maximum of scores.npy (the negated trajectory scores, −∞ where
    /// no trajectory reaches): a PR curve from scores.npy gives other numbers than spl-eval's
    /// from matches.csv.
    Seqslam(SeqslamArgs),
    /// Delta Descriptors: mean of the next L/2 frames minus mean of the previous L/2
    /// (zero padding), matched by cosine similarity.
    Delta(DeltaArgs),
    /// HMM after Hansen & Browning 2014: Viterbi over the last T frames with moves of
    /// min-step…max-step places per frame; confidence as SeqSLAM's.
    Hmm(HmmArgs),
    /// ABLE (Arroyo et al. 2015): distance of the concatenated descriptors of the last
    /// `length` frames (Hamming of mean-binarised descriptors by default).
    Able(AbleArgs),
    /// OPR (Vysotska & Stachniss 2016): lazy best-first search in the data-association graph
    /// (node cost 1/cosine similarity, fan-out ±K); reports the final best path.
    Opr(OprArgs),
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
    Vpr(VprArgs),
    /// ISM (Vysotska et al. 2015): the shortest path through the data-association graph over the
    /// whole query traversal (offline), as the authors' image_sequence_matcher code finds it.
    ///
    /// Node cost: 1/cosine similarity (1/max(s, 1e-9)); with --matrix, a similarity matrix gets
    /// the same, a difference matrix is used as the costs themselves (the reference code's input;
    /// no negative values). matches.csv: the path's node for every query, confidence
    /// non_matching_cost − cost (> 0: a match; ≤ 0: 'hidden', non-matching, ranked below every
    /// match). scores.npy: −(accumulated cost of the cheapest path to each node), as for OPR;
    /// only entries of one column compare.
    Ism(IsmArgs),
    /// MCN (Neubert, Schubert & Protzel, RA-L 2019): sLSBH binary codes (a seeded random
    /// projection, the largest and the smallest s·m projections set) feed a minicolumn network
    /// that learns the reference sequence; it then runs on the query with learning off. scores.npy
    /// holds the Jaccard index of the two frames' winner cells (0…1). Descriptors only (no
    /// --matrix). Defaults from the ports of the authors' MATLAB (see the rustdoc of
    /// spl_baselines::mcn). Settings whose network could need more than 8 GiB on the given
    /// traversals (up to --columns-per-pattern new columns per reference frame, each of
    /// --cells-per-column cells, and the winner cells of up to --max-active-columns columns per
    /// frame) are refused before any work, as are --sparsity values that set every bit.
    Mcn(McnArgs),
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
    Fusion(FusionArgs),
}

impl Method {
    /// The subcommand's name, as typed.
    pub(crate) fn name(&self) -> &'static str {
        match self {
            Method::Pairwise(_) => "pairwise",
            Method::Seqslam(_) => "seqslam",
            Method::Delta(_) => "delta",
            Method::Hmm(_) => "hmm",
            Method::Able(_) => "able",
            Method::Opr(_) => "opr",
            Method::Vpr(_) => "vpr",
            Method::Ism(_) => "ism",
            Method::Mcn(_) => "mcn",
            Method::Fusion(_) => "fusion",
        }
    }

    /// The method's parameters (notes on its settings, printed after the run,
    /// into `notes`) and the options every method shares.
    pub(crate) fn into_parts(self, notes: &mut Vec<String>) -> (MethodSpec, Common) {
        match self {
            Method::Pairwise(a) => (MethodSpec::Pairwise(a.params()), a.common),
            Method::Seqslam(a) => (MethodSpec::SeqSlam(a.params(notes)), a.common),
            Method::Delta(a) => (MethodSpec::Delta(a.params()), a.common),
            Method::Hmm(a) => (MethodSpec::Hmm(a.params(notes)), a.common),
            Method::Able(a) => (MethodSpec::Able(a.params()), a.common),
            Method::Opr(a) => (MethodSpec::Opr(a.params()), a.common),
            Method::Vpr(a) => (MethodSpec::Vpr(a.params()), a.common),
            Method::Ism(a) => (MethodSpec::Ism(a.params()), a.common),
            Method::Mcn(a) => (MethodSpec::Mcn(a.params()), a.common),
            Method::Fusion(a) => (a.spec(), a.common),
        }
    }
}
