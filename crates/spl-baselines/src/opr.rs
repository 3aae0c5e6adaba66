//! OPR: online place recognition by lazy search in a data-association graph,
//! after Vysotska & Stachniss, "Lazy Data Association for Image Sequences
//! Matching Under Substantial Appearance Changes", RA-L 2016 (and Vysotska et
//! al., ICRA 2015), transcribed from their code `PRBonn/online_place_recognition`
//! (`online_localizer.cpp`, `successor_manager.cpp`, `cost_matrix_database.cpp`,
//! `feature.cpp`).
//!
//! The graph: node `(q, r)` matches query `q` with reference `r`, its cost is
//! `1 / similarity(q, r)` (`f64::MAX` when the similarity is below 1e-9), with
//! the cosine similarity of the descriptors (`Feature::computeSimilarityScore`).
//! A source connects to every `(0, r)`; `(q, r)` connects to `(q + 1, r − K …
//! r + K)` (the fan-out, clipped to the reference). For each new query the search
//! pops frontier nodes in order of accumulated cost and expands them until a node
//! of the previous row has been expanded, skipping nodes that are not "worth
//! expanding": `acc + (q* − q)·mean·expansion_rate ≥ acc(best)`, with `q*` the
//! row of the current best hypothesis and `mean` the mean node cost on its path.
//! The best hypothesis becomes the cheapest child of an expansion when that child
//! lies on a deeper row, or on the same row with an accumulated cost no larger.
//! Nodes whose own cost exceeds `non_match_cost` are "hidden" (non-matching) in
//! the reported path.
//!
//! Outputs:
//! - matches: with [`OprOutput::FinalPath`] (default; what the reference app writes
//!   to its matched-path file) the best path at the end of the sequence, one
//!   node per query; with [`OprOutput::Online`] the best hypothesis right after
//!   each query was processed. Confidence: `−cost` of the matched node (higher =
//!   better); the code's hidden nodes are those with confidence `< −non_match_cost`.
//!   A node of cost `f64::MAX` has no finite confidence: its query is not
//!   scored (no match) rather than matched with confidence `−∞`.
//! - scores: `−accumulated cost` of every node the search visited, `−inf` for
//!   nodes it never reached (the point of the lazy search is that most of the
//!   matrix is never looked at).
//!
//! Differences from the reference code, all immaterial to results: the frontier
//! is a binary heap (ties broken by insertion order; the code re-sorts a vector
//! with the unstable `std::sort` on every push), and the path's mean cost is
//! `acc(best) / (q* + 1)`, which equals the code's walk along the path because a
//! node's accumulated cost is the sum of the costs on its path. The code aborts
//! if a visited node would get a cheaper accumulated cost ("BINGO"); since a
//! child's cost does not depend on its parent and parents leave the frontier in
//! cost order, that cannot happen, and it is not checked.
//!
//! Cost: sequential (the search is inherently online); memory proportional to the
//! visited nodes plus the similarity matrix `N_r × N_q` that it reads.

use crate::pairwise::checked_cosine_similarity;
use crate::validate;
use ndarray::{Array2, ArrayView2};
use serde::{Deserialize, Serialize};
use spl_core::{Match, MatchOutput, Matcher, Matches, Result, ScoreMatrix};
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

/// Which matches OPR reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum OprOutput {
    /// The best path after the last query (the reference app's `matched_path.txt`).
    FinalPath,
    /// The best hypothesis right after each query (online use).
    Online,
}

/// OPR's parameters, with the reference app's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OprParams {
    pub(crate) fan_out: usize,
    pub(crate) expansion_rate: f64,
    pub(crate) non_match_cost: f64,
    pub(crate) output: OprOutput,
}

impl Default for OprParams {
    fn default() -> Self {
        OprParams {
            fan_out: 5,
            expansion_rate: 0.7,
            non_match_cost: 6.0,
            output: OprOutput::FinalPath,
        }
    }
}

impl OprParams {
    /// The reference app's defaults.
    pub fn new() -> Self {
        Self::default()
    }

    /// Fan-out `K` (≥ 1): reference places reachable either side per query
    /// frame. Default 5 (`fanOut: 5`, `apps/cost_matrix_based_matching/config_cost_matrix.yaml`).
    pub fn fan_out(mut self, k: usize) -> Self {
        self.fan_out = k;
        self
    }

    /// Expansion rate of the pruning heuristic (≥ 0). Default 0.7
    /// (`expansionRate: 0.7`, same file).
    pub fn expansion_rate(mut self, r: f64) -> Self {
        self.expansion_rate = r;
        self
    }

    /// Node cost above which a match is "hidden" (≥ 0). Default 6.0
    /// (`nonMatchCost: 6.0`, same file).
    pub fn non_match_cost(mut self, c: f64) -> Self {
        self.non_match_cost = c;
        self
    }

    /// Final path (default) or online hypotheses.
    pub fn output(mut self, o: OprOutput) -> Self {
        self.output = o;
        self
    }

    /// Validates; the error names the offending value.
    pub fn check(&self) -> Result<Opr> {
        if self.fan_out == 0 {
            return Err(validate::param("fan_out", 0, "must be at least 1"));
        }
        validate::finite("expansion_rate", self.expansion_rate)?;
        if self.expansion_rate < 0.0 {
            return Err(validate::param(
                "expansion_rate",
                self.expansion_rate,
                "must not be negative",
            ));
        }
        validate::finite("non_match_cost", self.non_match_cost)?;
        if self.non_match_cost < 0.0 {
            return Err(validate::param(
                "non_match_cost",
                self.non_match_cost,
                "must not be negative",
            ));
        }
        Ok(Opr {
            params: self.clone(),
        })
    }
}

/// Validated OPR matcher.
#[derive(Debug, Clone)]
pub struct Opr {
    params: OprParams,
}

#[derive(Clone, Copy)]
struct Visited {
    acc: f64,
    cost: f64,
    /// Parent's reference index (`usize::MAX` for the source).
    parent: usize,
}

/// A frontier node (shared with [`crate::vpr`]'s search).
#[derive(Clone, Copy)]
pub(crate) struct Entry {
    pub(crate) acc: f64,
    pub(crate) seq: u64,
    pub(crate) q: usize,
    pub(crate) r: usize,
}

impl PartialEq for Entry {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Entry {
    /// Max-heap order: the smallest accumulated cost (then the oldest) on top.
    fn cmp(&self, o: &Self) -> Ordering {
        o.acc.total_cmp(&self.acc).then(o.seq.cmp(&self.seq))
    }
}

/// The search's state and result.
struct Search {
    /// Per query row: visited reference → node.
    rows: Vec<HashMap<usize, Visited>>,
    online: Vec<(usize, usize)>,
    best: (usize, usize),
}

/// The node cost of a similarity: `1/s`, `f64::MAX` below 1e-9.
pub(crate) fn cost_of(sim: f32) -> f64 {
    let s = sim as f64;
    if s < 1e-9 {
        f64::MAX
    } else {
        1.0 / s
    }
}

impl Opr {
    /// The lazy search over a similarity matrix `[reference × query]`.
    fn search(&self, s: ArrayView2<f32>) -> Search {
        let (n_ref, n_q) = s.dim();
        let k = self.params.fan_out;
        let rate = self.params.expansion_rate;
        let mut rows: Vec<HashMap<usize, Visited>> = vec![HashMap::new(); n_q];
        let mut heap = BinaryHeap::new();
        let mut seq = 0u64;
        let mut best: Option<(usize, usize)> = None; // (q, r); None = source
        let mut online = Vec::with_capacity(n_q);
        let mut source_done = false;
        let acc_of = |rows: &Vec<HashMap<usize, Visited>>, (q, r): (usize, usize)| rows[q][&r].acc;

        for qu in 0..n_q {
            loop {
                // The source is expanded first, once (it heads the frontier with cost 0).
                let (eq, er, eacc, is_source) = if !source_done {
                    source_done = true;
                    (0, 0, 0.0, true)
                } else {
                    match heap.pop() {
                        Some(Entry { acc, q, r, .. }) => (q, r, acc, false),
                        None => break,
                    }
                };
                if !is_source {
                    let b = best.expect("a best hypothesis exists once the source is expanded");
                    if (eq, er) != b {
                        // The best hypothesis is never shallower than a frontier node.
                        let row_dist = b.0.saturating_sub(eq) as f64;
                        let best_acc = acc_of(&rows, b);
                        let mean = best_acc / (b.0 + 1) as f64;
                        if eacc + row_dist * mean * rate >= best_acc {
                            continue;
                        }
                    }
                }
                let (child_q, lo, hi) = if is_source {
                    (0, 0, n_ref - 1)
                } else {
                    (
                        eq + 1,
                        er.saturating_sub(k),
                        er.saturating_add(k).min(n_ref - 1),
                    )
                };
                // updateGraph, then updateSearch with the cheapest child.
                let mut prominent: Option<(usize, f64)> = None;
                for r in lo..=hi {
                    let cost = cost_of(s[[r, child_q]]);
                    if prominent.is_none_or(|(_, c)| cost < c) {
                        prominent = Some((r, cost));
                    }
                    let row = &mut rows[child_q];
                    if let std::collections::hash_map::Entry::Vacant(v) = row.entry(r) {
                        let acc = cost + eacc;
                        v.insert(Visited {
                            acc,
                            cost,
                            parent: if is_source { usize::MAX } else { er },
                        });
                        seq += 1;
                        heap.push(Entry {
                            acc,
                            seq,
                            q: child_q,
                            r,
                        });
                    }
                }
                let (pr, _) = prominent.expect("at least one child");
                let cand = (child_q, pr);
                best = Some(match best {
                    None => cand,
                    Some(b) if cand.0 > b.0 => cand,
                    Some(b) if cand.0 == b.0 && acc_of(&rows, cand) <= acc_of(&rows, b) => cand,
                    Some(b) => b,
                });
                // Stop once the row before `qu` has been expanded (the source is row −1).
                if is_source || eq + 1 == qu {
                    break;
                }
            }
            let b = best.expect("searched");
            online.push(b);
        }
        Search {
            rows,
            online,
            best: best.expect("searched"),
        }
    }

    /// OPR on a precomputed similarity matrix `[reference × query]` (higher =
    /// more alike; the node cost is `1/similarity`).
    pub fn match_similarity(&self, s: ArrayView2<f32>) -> Result<MatchOutput> {
        validate::no_nan("similarity matrix", s)?;
        let (n_ref, n_q) = s.dim();
        let sr = self.search(s);
        let mut scores = Array2::from_elem((n_ref, n_q), f32::NEG_INFINITY);
        for (q, row) in sr.rows.iter().enumerate() {
            for (&r, v) in row {
                scores[[r, q]] = -(v.acc as f32);
            }
        }
        let node = |q: usize, r: usize| -> Option<Match> {
            sr.rows[q].get(&r).map(|v| Match {
                reference: r,
                score: -(v.cost as f32),
            })
        };
        let best = match self.params.output {
            OprOutput::Online => sr.online.iter().map(|&(q, r)| node(q, r)).collect(),
            OprOutput::FinalPath => {
                let mut out = vec![None; n_q];
                let (mut q, mut r) = sr.best;
                loop {
                    out[q] = node(q, r);
                    let p = sr.rows[q][&r].parent;
                    if p == usize::MAX || q == 0 {
                        break;
                    }
                    q -= 1;
                    r = p;
                }
                out
            }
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

impl Matcher for Opr {
    fn name(&self) -> String {
        "opr".into()
    }

    fn params(&self) -> serde_json::Value {
        serde_json::to_value(&self.params).expect("params serialise")
    }

    fn match_traversals(
        &self,
        reference: ArrayView2<f32>,
        query: ArrayView2<f32>,
    ) -> Result<MatchOutput> {
        let s = checked_cosine_similarity(reference, query)?;
        self.match_similarity(s.view())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Similarity 0.1 everywhere, 0.9 along `path[q]` (the place of query `q`).
    fn with_path(n_ref: usize, path: &[usize]) -> Array2<f32> {
        let mut s = Array2::from_elem((n_ref, path.len()), 0.1f32);
        for (q, &r) in path.iter().enumerate() {
            s[[r, q]] = 0.9;
        }
        s
    }

    #[test]
    fn follows_speed_changes_and_small_backward_moves_lazily() {
        // Forward, a stop, a jump of 4, a step back of 2: all within the fan-out of 5.
        let mut path: Vec<usize> = (30..60).collect();
        path.extend([60, 60, 60, 64, 68, 66, 67, 68]);
        path.extend(69..120);
        let s = with_path(200, &path);
        let opr = OprParams::new().check().unwrap();
        let out = opr.match_similarity(s.view()).unwrap();
        for (q, &r) in path.iter().enumerate() {
            let m = out.matches.best[q].unwrap();
            assert_eq!(m.reference, r, "query {q}");
            assert!((m.score + 1.0 / 0.9).abs() < 1e-5);
        }
        // Lazy: after the first row, only a thin band around the path is visited.
        let visited = out.scores.scores.iter().filter(|v| v.is_finite()).count();
        assert!(visited < 200 + 40 * path.len(), "visited {visited} nodes");
        // Online hypotheses agree on this clean path.
        let online = OprParams::new().output(OprOutput::Online).check().unwrap();
        let o = online.match_similarity(s.view()).unwrap();
        assert_eq!(o.matches.best[80].unwrap().reference, path[80]);
    }

    #[test]
    fn moves_beyond_the_fan_out_are_impossible() {
        // The true path jumps 20 places at query 20; with fan-out 5 the path must
        // lag behind and catch up at most 5 places per frame.
        let path: Vec<usize> = (10..30).chain(50..80).collect();
        let s = with_path(100, &path);
        let out = OprParams::new()
            .check()
            .unwrap()
            .match_similarity(s.view())
            .unwrap();
        let m: Vec<usize> = out
            .matches
            .best
            .iter()
            .map(|m| m.unwrap().reference)
            .collect();
        for w in m.windows(2) {
            assert!(w[0].abs_diff(w[1]) <= 5, "{w:?}");
        }
        // Low-similarity nodes on the way are "hidden": cost 1/0.1 = 10 > 6.
        assert!(out.matches.best[20].unwrap().score < -6.0);
        assert_eq!(out.matches.best[49].unwrap().reference, 79);
    }

    #[test]
    fn a_query_of_no_positive_similarity_is_not_scored() {
        // Query 5 is unlike every place (similarity ≤ 0: cost f64::MAX); before,
        // it was matched with confidence −inf.
        let mut s = with_path(40, &(0..20).collect::<Vec<_>>());
        s.column_mut(5).fill(-0.2);
        for output in [OprOutput::FinalPath, OprOutput::Online] {
            let out = OprParams::new()
                .output(output)
                .check()
                .unwrap()
                .match_similarity(s.view())
                .unwrap();
            assert!(
                out.matches.best[5].is_none(),
                "{output:?}: {:?}",
                out.matches.best[5]
            );
            assert!(out.scores.scores.column(5).iter().all(|v| v.is_nan()));
            for m in out.matches.best.iter().flatten() {
                assert!(m.score.is_finite(), "{output:?}: {m:?}");
            }
        }
    }

    #[test]
    fn a_fan_out_beyond_the_reference_reaches_every_place() {
        // usize::MAX overflowed r + K and panicked; it means "any place".
        let path: Vec<usize> = vec![3, 30, 7, 18, 2];
        let s = with_path(40, &path);
        let out = OprParams::new()
            .fan_out(usize::MAX)
            .check()
            .unwrap()
            .match_similarity(s.view())
            .unwrap();
        let got: Vec<usize> = out
            .matches
            .best
            .iter()
            .map(|m| m.unwrap().reference)
            .collect();
        assert_eq!(got, path);
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(OprParams::new()
            .fan_out(0)
            .check()
            .unwrap_err()
            .to_string()
            .contains("fan_out = 0"));
        assert!(OprParams::new().expansion_rate(-1.0).check().is_err());
        assert!(OprParams::new().non_match_cost(f64::NAN).check().is_err());
    }
}
