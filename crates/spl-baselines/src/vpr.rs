//! VPR: online place recognition that relocalises by hashing when it is lost,
//! after Vysotska & Stachniss, "Relocalization under Substantial Appearance
//! Changes using Hashing", PPNIV workshop at IROS 2017, checked against the
//! authors' code `PRBonn/vpr_relocalization` (commit `17af001c`; its apps
//! `hash_features` and `feature_based_matching_dh_no_vis`, the "dimensions
//! hashing" relocaliser the paper describes).
//!
//! # The search
//!
//! It is [`crate::opr`]'s lazy search over the data-association graph (node
//! `(q, r)` of cost `1 / cosine`, `f64::MAX` below 1e-9; children `(q + 1,
//! r − K … r + K)`; the frontier popped in order of accumulated cost, a node
//! skipped unless `acc + (q* − q)·mean·expansion_rate < acc(best)`; the best
//! hypothesis moved to the cheapest child when that child is deeper, or as
//! deep and no costlier), with two changes (`online_localizer.cpp`):
//!
//! - **Relocalisation.** At the first query, and whenever the robot is lost,
//!   the frontier is dropped and the query `q` (the row after the best
//!   hypothesis) is hashed against the reference ([`DimensionsHashing`]). Of
//!   the candidates the one of least node cost becomes the single frontier
//!   node and the best hypothesis; its parent is the previous best. Without
//!   candidates, `(q, r_prev)` is used, `r_prev` the previous best's place (0
//!   at the first query). So there is no full first row as in OPR.
//! - **Lost.** After each query, when the last `lost_window` nodes of the best
//!   path back from the best hypothesis (at least that many) are more than
//!   `lost_ratio` hidden (node cost above `non_match_cost`), the next query is
//!   relocalised.
//!
//! The mean node cost of the pruning rule is the mean along the best path back
//! to the source, across relocalisations (the code walks the path; here each
//! node keeps the sum of the costs on its path). The code's accumulated cost
//! restarts at each relocalisation after the first: the new node's is its cost
//! plus the −1 that the code's copy of the best hypothesis carries. Every node
//! searched afterwards descends from that node, so the offset cancels in every
//! comparison; it is kept, because it shows in the scores.
//!
//! # The hashing
//!
//! [`DimensionsHashing`] (`dimensions_hashing.cpp`, `cnn_feature.cpp`): a
//! descriptor is binarised against the middle of its own range (dimension `d`
//! is set when `⌊(x_d − min x)·255 / (max x − min x)⌋ ≥ 127`, in `f64`; a
//! constant descriptor sets none, where the code divides by zero). An inverted
//! index lists, per dimension, the reference frames that set it, with weight
//! `w_d = ln(N_ref / |index_d|)`. A query's vote for reference `f` is the sum
//! of `w_d` over the dimensions both set, accumulated in `f32` in increasing
//! `d` (as the code's `float` map); the candidates are the frames whose vote
//! reaches `min + candidate_fraction·(max − min)` of the votes (`max` at least
//! 0), over the frames that share any indexed dimension with the query.
//!
//! # Outputs
//!
//! As [`crate::opr`]'s: matches from the final path (default) or the online
//! best hypotheses, confidence `−cost` of the matched node (hidden below
//! `−non_match_cost`); scores `−acc` of every node the search visited, `−∞`
//! elsewhere (ISM, OPR and VPR all score a node by its negated accumulated
//! cost). Only entries of one column compare, and after a relocalisation the
//! accumulated costs restart. A matched node of cost `f64::MAX` (similarity
//! below 1e-9) leaves its query unscored, and a column without a finite
//! score (every accumulated cost past `f32`'s range) is NaN.
//!
//! # Differences from the code
//!
//! - Node costs are computed when a node is first reached, from the
//!   L2-normalised descriptors in `f32` (the code: `long double`), so the whole
//!   similarity matrix is never formed.
//! - Ties: the frontier breaks equal accumulated costs by insertion order, and
//!   of equally cheap candidates the lowest index wins; the code's order there
//!   is that of its `std::priority_queue` and `unordered_set`.
//! - The optional "similar places" edges of the code (off in its example
//!   config) are not implemented.
//! - The code's index file round trip (`saveIndex` / `loadIndex`) reads one
//!   id too many per line (a `!eof()` loop), which changes its votes; the
//!   index here is the one `hashFeatures` builds in memory, as the algorithm
//!   means.
//!
//! Cost: the hashing is `O(N_ref·set dimensions)` per relocalisation (in
//! parallel over the reference frames); the search visits a thin band of the
//! graph. The scores matrix `[reference × query]` is written in full.

use crate::opr::{cost_of, Entry, OprOutput};
use crate::simd::vote;
use crate::validate;
use ndarray::{Array2, ArrayView1, ArrayView2};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use spl_core::{Match, MatchOutput, Matcher, Matches, Result, ScoreMatrix};
use std::collections::{BinaryHeap, HashMap};

/// VPR's parameters, with the reference's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VprParams {
    pub(crate) fan_out: usize,
    pub(crate) expansion_rate: f64,
    pub(crate) non_match_cost: f64,
    pub(crate) lost_window: usize,
    pub(crate) lost_ratio: f64,
    pub(crate) candidate_fraction: f64,
    pub(crate) output: OprOutput,
}

impl Default for VprParams {
    fn default() -> Self {
        VprParams {
            fan_out: 5,
            expansion_rate: 0.7,
            non_match_cost: 3.7,
            lost_window: 5,
            lost_ratio: 0.8,
            candidate_fraction: 0.7,
            output: OprOutput::FinalPath,
        }
    }
}

impl VprParams {
    /// The reference's defaults.
    pub fn new() -> Self {
        Self::default()
    }

    /// Fan-out `K` (≥ 1). Default 5 (`fanOut: 5`, `examples/config_file.yaml`).
    pub fn fan_out(mut self, k: usize) -> Self {
        self.fan_out = k;
        self
    }

    /// Expansion rate of the pruning rule (≥ 0). Default 0.7
    /// (`expansionRate: 0.7`, same file).
    pub fn expansion_rate(mut self, r: f64) -> Self {
        self.expansion_rate = r;
        self
    }

    /// Node cost above which a node is hidden (≥ 0). Default 3.7
    /// (`nonMatchCost: 3.7`, same file; OPR's app uses 6.0).
    pub fn non_match_cost(mut self, c: f64) -> Self {
        self.non_match_cost = c;
        self
    }

    /// Path nodes looked at to decide whether the robot is lost (≥ 1).
    /// Default 5 (`OnlineLocalizer`'s `_slidingWindowSize`, hard-coded).
    pub fn lost_window(mut self, n: usize) -> Self {
        self.lost_window = n;
        self
    }

    /// Fraction of hidden nodes in the window above which the robot is lost,
    /// in [0, 1). Default 0.8 (hard-coded in `isLost`).
    pub fn lost_ratio(mut self, f: f64) -> Self {
        self.lost_ratio = f;
        self
    }

    /// Candidates: votes at least `min + fraction·(max − min)`, fraction in
    /// [0, 1]. Default 0.7 (hard-coded in `DimensionsHashing::hashFeature`).
    pub fn candidate_fraction(mut self, f: f64) -> Self {
        self.candidate_fraction = f;
        self
    }

    /// Final path (default) or online hypotheses.
    pub fn output(mut self, o: OprOutput) -> Self {
        self.output = o;
        self
    }

    /// Validates; the error names the offending value.
    pub fn check(&self) -> Result<Vpr> {
        if self.fan_out == 0 {
            return Err(validate::param("fan_out", 0, "must be at least 1"));
        }
        if self.lost_window == 0 {
            return Err(validate::param("lost_window", 0, "must be at least 1"));
        }
        for (name, v) in [
            ("expansion_rate", self.expansion_rate),
            ("non_match_cost", self.non_match_cost),
        ] {
            validate::finite(name, v)?;
            if v < 0.0 {
                return Err(validate::param(name, v, "must not be negative"));
            }
        }
        validate::finite("lost_ratio", self.lost_ratio)?;
        if !(0.0..1.0).contains(&self.lost_ratio) {
            return Err(validate::param(
                "lost_ratio",
                self.lost_ratio,
                "must be in [0, 1)",
            ));
        }
        validate::finite("candidate_fraction", self.candidate_fraction)?;
        if !(0.0..=1.0).contains(&self.candidate_fraction) {
            return Err(validate::param(
                "candidate_fraction",
                self.candidate_fraction,
                "must be in [0, 1]",
            ));
        }
        Ok(Vpr {
            params: self.clone(),
        })
    }
}

/// The set dimensions of a descriptor binarised against the middle of its
/// range (see the module docs), ascending.
pub fn binarize(x: ArrayView1<f32>) -> Vec<u32> {
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v as f64), hi.max(v as f64))
        });
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        return Vec::new();
    }
    let scale = 255.0 / (hi - lo);
    x.iter()
        .enumerate()
        .filter(|(_, &v)| ((v as f64 - lo) * scale).trunc() >= 127.0)
        .map(|(d, _)| d as u32)
        .collect()
}

/// The inverted index of the reference's binarised descriptors, with idf
/// weights.
#[derive(Debug, Clone)]
pub struct DimensionsHashing {
    /// Per dimension, the reference frames that set it, as a bit set over the
    /// frames (`words` u64 each); empty for dimensions no frame sets.
    postings: Vec<Vec<u64>>,
    /// `ln(N_ref / |index_d|)`; `None` for dimensions no reference frame sets.
    weight: Vec<Option<f64>>,
    frames: usize,
    fraction: f64,
}

/// Reference frames per parallel chunk of the votes (a multiple of 64).
const VOTE_CHUNK: usize = 1024;

impl DimensionsHashing {
    /// Indexes `reference` `[frames × dim]`; candidates cut at `fraction` of
    /// the vote range.
    pub fn new(reference: ArrayView2<f32>, fraction: f64) -> Self {
        let (n, dim) = reference.dim();
        let words = n.div_ceil(64);
        let mut postings = vec![Vec::new(); dim];
        for (f, x) in reference.outer_iter().enumerate() {
            for d in binarize(x) {
                let p = &mut postings[d as usize];
                if p.is_empty() {
                    p.resize(words, 0u64);
                }
                p[f / 64] |= 1 << (f % 64);
            }
        }
        let weight = postings
            .iter()
            .map(|p| {
                let c: u32 = p.iter().map(|w| w.count_ones()).sum();
                (c > 0).then(|| (n as f64 / c as f64).ln())
            })
            .collect();
        DimensionsHashing {
            postings,
            weight,
            frames: n,
            fraction,
        }
    }

    /// The reference frames the query `x` votes for (see the module docs),
    /// ascending.
    ///
    /// The votes are accumulated densely, dimension after dimension over all
    /// frames of a chunk: a frame that does not set the dimension adds 0,
    /// which leaves its `f32` vote exactly as it was, so each vote is the
    /// code's sum in the code's order.
    pub fn candidates(&self, x: ArrayView1<f32>) -> Vec<usize> {
        let set: Vec<(usize, f64)> = binarize(x)
            .into_iter()
            .filter_map(|d| self.weight[d as usize].map(|w| (d as usize, w)))
            .collect();
        let n = self.frames;
        let mut votes = vec![0f32; n];
        let mut voted = vec![0u64; n.div_ceil(64)];
        votes
            .par_chunks_mut(VOTE_CHUNK)
            .zip(voted.par_chunks_mut(VOTE_CHUNK / 64))
            .enumerate()
            .for_each(|(c, (v, seen))| {
                let w0 = c * VOTE_CHUNK / 64;
                for &(d, w) in &set {
                    vote(v, seen, &self.postings[d][w0..w0 + seen.len()], w);
                }
            });
        let is_voted = |f: usize| (voted[f / 64] >> (f % 64)) & 1 == 1;
        let Some(min) = (0..n)
            .filter(|&f| is_voted(f))
            .map(|f| votes[f])
            .reduce(f32::min)
        else {
            return Vec::new();
        };
        let max = (0..n)
            .filter(|&f| is_voted(f))
            .map(|f| votes[f])
            .fold(0f32, f32::max);
        let cut = (self.fraction * (max - min) as f64 + min as f64) as f32;
        (0..n).filter(|&f| is_voted(f) && votes[f] >= cut).collect()
    }
}

/// Validated VPR matcher.
#[derive(Debug, Clone)]
pub struct Vpr {
    params: VprParams,
}

#[derive(Clone, Copy)]
struct Node {
    acc: f64,
    cost: f64,
    /// Sum of the node costs on the path from the source to this node.
    path_sum: f64,
    /// Parent's reference index on the previous row (`usize::MAX`: the source).
    parent: usize,
}

/// What the search did, for the outputs and the tests.
#[derive(Debug, Clone, PartialEq)]
pub struct VprTrace {
    /// Queries at which the search relocalised, with the hashing's candidates.
    pub relocalizations: Vec<(usize, Vec<usize>)>,
    /// Queries after which the robot was found lost.
    pub lost_after: Vec<usize>,
    /// The best hypothesis `(q, r)` right after each query.
    pub online: Vec<(usize, usize)>,
    /// The final path's reference place per query.
    pub path: Vec<usize>,
}

struct Search {
    rows: Vec<HashMap<usize, Node>>,
    trace: VprTrace,
}

/// Whether the robot is lost after the best hypothesis `best`: the last
/// `lost_window` nodes of its path, more than `lost_ratio` of them hidden
/// (node cost above `non_match_cost`).
fn is_lost(p: &VprParams, rows: &[HashMap<usize, Node>], best: (usize, usize)) -> bool {
    let (mut q, mut r) = best;
    let (mut seen, mut hidden) = (0usize, 0usize);
    while seen < p.lost_window {
        let n = rows[q][&r];
        seen += 1;
        hidden += (n.cost > p.non_match_cost) as usize;
        if n.parent == usize::MAX || q == 0 {
            break;
        }
        q -= 1;
        r = n.parent;
    }
    seen >= p.lost_window && hidden as f64 / seen as f64 > p.lost_ratio
}

/// The reference place per query of the path back from `best` (0 for the
/// queries before its first node).
fn final_path(
    rows: &[HashMap<usize, Node>],
    best: Option<(usize, usize)>,
    n_q: usize,
) -> Vec<usize> {
    let mut path = vec![0usize; n_q];
    if let Some((mut q, mut r)) = best {
        loop {
            path[q] = r;
            let n = rows[q][&r];
            if n.parent == usize::MAX || q == 0 {
                break;
            }
            q -= 1;
            r = n.parent;
        }
    }
    path
}

impl Vpr {
    fn search(&self, reference: ArrayView2<f32>, query: ArrayView2<f32>) -> Search {
        let p = &self.params;
        let (n_ref, n_q) = (reference.nrows(), query.nrows());
        let r_hat = spl_core::l2_normalize_rows(reference);
        let q_hat = spl_core::l2_normalize_rows(query);
        let node_cost = |q: usize, r: usize| -> f64 { cost_of(r_hat.row(r).dot(&q_hat.row(q))) };
        let hashing = DimensionsHashing::new(reference, p.candidate_fraction);
        let mut rows: Vec<HashMap<usize, Node>> = vec![HashMap::new(); n_q];
        let mut heap: BinaryHeap<Entry> = BinaryHeap::new();
        let mut seq = 0u64;
        // The best hypothesis; `None` is the source (row −1, place 0).
        let mut best: Option<(usize, usize)> = None;
        let mut trace = VprTrace {
            relocalizations: Vec::new(),
            lost_after: Vec::new(),
            online: Vec::with_capacity(n_q),
            path: Vec::new(),
        };
        let mut relocalize = true;
        for qu in 0..n_q {
            if relocalize {
                heap.clear();
                let row = best.map_or(0, |b| b.0 + 1);
                let candidates = hashing.candidates(query.row(row));
                trace.relocalizations.push((qu, candidates.clone()));
                let pool = if candidates.is_empty() {
                    vec![best.map_or(0, |b| b.1)]
                } else {
                    candidates
                };
                let (r, cost) = pool
                    .iter()
                    .map(|&r| (r, node_cost(row, r)))
                    .fold(None, |a: Option<(usize, f64)>, (r, c)| match a {
                        Some((_, ac)) if ac <= c => a,
                        _ => Some((r, c)),
                    })
                    .expect("at least one place");
                let (parent, parent_sum, offset) = match best {
                    None => (usize::MAX, 0.0, 0.0),
                    Some(b) => (b.1, rows[b.0][&b.1].path_sum, -1.0),
                };
                let acc = cost + offset;
                rows[row].insert(
                    r,
                    Node {
                        acc,
                        cost,
                        path_sum: parent_sum + cost,
                        parent,
                    },
                );
                seq += 1;
                heap.push(Entry {
                    acc,
                    seq,
                    q: row,
                    r,
                });
                best = Some((row, r));
            } else {
                while let Some(Entry {
                    acc: eacc,
                    q: eq,
                    r: er,
                    ..
                }) = heap.pop()
                {
                    let b = best.expect("relocalised at the first query");
                    if (eq, er) != b {
                        let bn = rows[b.0][&b.1];
                        let mean = bn.path_sum / (b.0 + 1) as f64;
                        let row_dist = b.0 as f64 - eq as f64;
                        if eacc + row_dist * mean * p.expansion_rate >= bn.acc {
                            continue;
                        }
                    }
                    let child_q = eq + 1;
                    let parent_sum = rows[eq][&er].path_sum;
                    let (lo, hi) = (
                        er.saturating_sub(p.fan_out),
                        er.saturating_add(p.fan_out).min(n_ref - 1),
                    );
                    let mut prominent: Option<(usize, f64)> = None;
                    for r in lo..=hi {
                        let row = &mut rows[child_q];
                        let cost = match row.get(&r) {
                            Some(n) => n.cost,
                            None => {
                                let cost = node_cost(child_q, r);
                                let acc = cost + eacc;
                                row.insert(
                                    r,
                                    Node {
                                        acc,
                                        cost,
                                        path_sum: parent_sum + cost,
                                        parent: er,
                                    },
                                );
                                seq += 1;
                                heap.push(Entry {
                                    acc,
                                    seq,
                                    q: child_q,
                                    r,
                                });
                                cost
                            }
                        };
                        if prominent.is_none_or(|(_, c)| cost < c) {
                            prominent = Some((r, cost));
                        }
                    }
                    let (pr, _) = prominent.expect("at least one child");
                    let b = best.expect("set");
                    let acc_of = |(q, r): (usize, usize)| rows[q][&r].acc;
                    if child_q > b.0 || (child_q == b.0 && acc_of((child_q, pr)) <= acc_of(b)) {
                        best = Some((child_q, pr));
                    }
                    if child_q == qu {
                        break;
                    }
                }
            }
            let b = best.expect("searched");
            trace.online.push(b);
            relocalize = is_lost(p, &rows, b);
            if relocalize && qu + 1 < n_q {
                trace.lost_after.push(qu);
            }
        }
        trace.path = final_path(&rows, best, n_q);
        Search { rows, trace }
    }

    /// Runs the search and returns what it did (relocalisations, lost
    /// decisions, online hypotheses, final path).
    pub fn trace(&self, reference: ArrayView2<f32>, query: ArrayView2<f32>) -> Result<VprTrace> {
        validate::cosine_pair(reference, query)?;
        Ok(self.search(reference, query).trace)
    }
}

impl Matcher for Vpr {
    fn name(&self) -> String {
        "vpr".into()
    }

    fn params(&self) -> serde_json::Value {
        serde_json::to_value(&self.params).expect("params serialise")
    }

    fn match_traversals(
        &self,
        reference: ArrayView2<f32>,
        query: ArrayView2<f32>,
    ) -> Result<MatchOutput> {
        validate::cosine_pair(reference, query)?;
        let (n_ref, n_q) = (reference.nrows(), query.nrows());
        let sr = self.search(reference, query);
        let mut scores = Array2::from_elem((n_ref, n_q), f32::NEG_INFINITY);
        for (q, row) in sr.rows.iter().enumerate() {
            for (&r, n) in row {
                scores[[r, q]] = -(n.acc as f32);
            }
        }
        let node = |q: usize, r: usize| -> Option<Match> {
            sr.rows[q].get(&r).map(|n| Match {
                reference: r,
                score: -(n.cost as f32),
            })
        };
        let best = match self.params.output {
            OprOutput::Online => sr.trace.online.iter().map(|&(q, r)| node(q, r)).collect(),
            OprOutput::FinalPath => (0..n_q).map(|q| node(q, sr.trace.path[q])).collect(),
        };
        // A node of similarity below 1e-9 costs f64::MAX, which is −∞ as an
        // f32 confidence: such a query is not scored rather than matched.
        Ok(MatchOutput {
            scores: ScoreMatrix::new(scores),
            matches: Matches { best },
        }
        .mark_unscored())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{array, Array2};

    #[test]
    fn binarize_splits_at_the_middle_of_the_range() {
        // Range 0…10: (x − 0)·25.5 truncated ≥ 127 from x ≈ 4.98 on.
        let x = array![0.0f32, 4.9, 4.99, 5.0, 10.0, 2.0];
        assert_eq!(binarize(x.view()), vec![2, 3, 4]);
        // Shift and scale do not matter; a constant vector sets nothing.
        let y = x.mapv(|v| 3.0 * v - 7.0);
        assert_eq!(binarize(y.view()), vec![2, 3, 4]);
        assert!(binarize(array![1.0f32, 1.0, 1.0].view()).is_empty());
    }

    #[test]
    fn votes_weigh_rare_dimensions_and_cut_at_the_fraction() {
        // Four reference frames over 4 dimensions (high = set).
        let reference = array![
            [1.0f32, 1.0, 0.0, 0.0], // sets 0, 1
            [1.0, 0.0, 1.0, 0.0],    // sets 0, 2
            [1.0, 0.0, 0.0, 0.0],    // sets 0
            [0.0, 0.0, 0.0, 1.0],    // sets 3
        ];
        let h = DimensionsHashing::new(reference.view(), 0.7);
        // Query sets 0 and 1: votes w0 + w1 = ln(4/3) + ln 4 for frame 0,
        // ln(4/3) for frames 1 and 2, none for frame 3. Cut: 0.7·ln 4 + ln(4/3).
        assert_eq!(h.candidates(array![1.0f32, 1.0, 0.0, 0.0].view()), vec![0]);
        // With fraction 0 every voted frame is a candidate.
        let all = DimensionsHashing::new(reference.view(), 0.0);
        assert_eq!(
            all.candidates(array![1.0f32, 1.0, 0.0, 0.0].view()),
            vec![0, 1, 2]
        );
        // A query sharing no indexed dimension gets none.
        let none = array![[1.0f32, 0.0], [1.0, 0.0]];
        let h2 = DimensionsHashing::new(none.view(), 0.7);
        assert!(h2.candidates(array![0.0f32, 1.0].view()).is_empty());
    }

    /// 60 reference frames of 32 positive values without structure, and a
    /// query of the same frames.
    fn route() -> Array2<f32> {
        Array2::from_shape_fn((60, 32), |(t, k)| {
            let x = ((t * 32 + k) as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            0.1 + (x >> 41) as f32 / (1u64 << 23) as f32
        })
    }

    #[test]
    fn a_query_with_no_finite_score_is_not_scored() {
        // Query 20 points away from every reference frame (cosine < 0, node cost
        // f64::MAX): before, the final path listed it with confidence −inf.
        let reference = route();
        let mut query = reference.clone();
        query.row_mut(20).mapv_inplace(|v| -v);
        for output in [OprOutput::FinalPath, OprOutput::Online] {
            let vpr = VprParams::new().output(output).check().unwrap();
            let out = vpr
                .match_traversals(reference.view(), query.view())
                .unwrap();
            assert!(
                out.matches.best[20].is_none(),
                "{output:?}: {:?}",
                out.matches.best[20]
            );
            assert!(out.scores.scores.column(20).iter().all(|v| v.is_nan()));
            for (q, m) in out.matches.best.iter().enumerate() {
                if let Some(m) = m {
                    assert!(m.score.is_finite(), "{output:?} query {q}: {m:?}");
                }
            }
            assert_eq!(out.matches.best[10].map(|m| m.reference), Some(10));
            // The queries after it keep their matches (finite node costs),
            // although their accumulated costs, and so their columns, are not
            // finite any more.
            assert_eq!(out.matches.best[40].map(|m| m.reference), Some(40));
        }
    }

    #[test]
    fn a_fan_out_beyond_the_reference_does_not_overflow() {
        let reference = route();
        let vpr = VprParams::new().fan_out(usize::MAX).check().unwrap();
        let out = vpr
            .match_traversals(reference.view(), reference.view())
            .unwrap();
        assert_eq!(out.matches.best[30].map(|m| m.reference), Some(30));
    }

    #[test]
    fn rejects_bad_parameters() {
        for (p, name) in [
            (VprParams::new().fan_out(0), "fan_out"),
            (VprParams::new().lost_window(0), "lost_window"),
            (VprParams::new().lost_ratio(1.0), "lost_ratio"),
            (
                VprParams::new().candidate_fraction(1.5),
                "candidate_fraction",
            ),
            (VprParams::new().non_match_cost(-1.0), "non_match_cost"),
            (VprParams::new().expansion_rate(f64::NAN), "expansion_rate"),
        ] {
            let e = p.check().unwrap_err().to_string();
            assert!(e.contains(name), "{e}");
        }
    }
}
