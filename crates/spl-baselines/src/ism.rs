//! ISM: matching two image sequences as the shortest path through a
//! data-association graph, after Vysotska, Naseer, Spinello, Burgard &
//! Stachniss, "Efficient and Effective Matching of Image Sequences Under
//! Substantial Appearance Changes Exploiting GPS Priors", ICRA 2015, checked
//! against the authors' Python code `ovysotska/image_sequence_matcher` (commit
//! `309464c7`, `src/graph.py`, `src/topological_sorting.py`,
//! `src/path_tools.py`). Like that code (its README: "it will only find the
//! continuous path"), this is the paper's continuous-path matcher without the
//! GPS prior, and non-matching ("hidden") nodes are labelled after the search
//! rather than being nodes of the graph.
//!
//! # The graph
//!
//! Node `(q, r)` matches query frame `q` with reference place `r`; its cost
//! `c(r, q) ≥ 0` is smaller the better the two frames match. The code takes a
//! cost matrix with one row per *query* image; this crate's matrices are
//! `[reference × query]`, so its row `i`, column `j` is `c(j, i)` here. A
//! source node links to every `(0, r)`; node `(q, r)` links to `(q + 1, r')`
//! for `r'` in its fan-out window ([`FanOutWindow`]); every `(N_q − 1, r)`
//! links to a target with weight 0. An edge into a node weighs that node's
//! cost, so a path's length is the sum of the costs of its nodes.
//!
//! # Costs from descriptors
//!
//! The reference code never computes costs: it reads a precomputed matrix and
//! assumes "the better two images match, the smaller the cost" and "all the
//! costs … positive". Descriptors are turned into costs as the authors' own
//! matcher that starts from features does (`PRBonn/online_place_recognition`,
//! this crate's [`crate::opr`]): `c = 1 / s`, with `s` the cosine similarity of
//! the two descriptors (each L2-normalised, then one `f32` matrix product, as
//! [`crate::pairwise`] computes it), evaluated in `f64`. Where `s < 1e-9`
//! (orthogonal or opposed descriptors) the cost is `1 / 1e-9 ≈ 1e9`, i.e.
//! `c = 1 / max(s, 1e-9)`; the C++ code uses the largest `double` there
//! instead, which here would overflow to `+∞` as soon as a path crossed two
//! such nodes and leave no path at all. [`Ism::match_similarity`] applies the same map to a
//! precomputed similarity matrix; [`Ism::match_cost`] takes costs as they are,
//! as the reference code does (NaN and negative costs are errors, `+∞` marks a
//! node no path may use).
//!
//! # The search
//!
//! The code finds the shortest path by relaxing every node's edges in a
//! topological order (row by row, each row in increasing reference index).
//! Because every edge into `(q, r')` weighs `c(r', q)`, that is the dynamic
//! programme
//!
//! ```text
//! A(r, 0) = c(r, 0)
//! A(r', q) = c(r', q) + min { A(r, q − 1) : (q − 1, r) links to (q, r') }
//! ```
//!
//! computed here row after row (the nodes of one row in parallel once it has
//! 2,048 places or more). `A` is accumulated in `f64` in the same order as the
//! code (`A(r, q − 1) + c(r', q)`, then compared), so it is bitwise the code's
//! `dist`, and ties are broken as the code breaks them: a node keeps the
//! *first* parent, in increasing reference index, that reaches the minimum
//! (the code only replaces a parent by a strictly shorter one), and the path
//! ends at the first last-row node of least `A`. A node all of whose parents
//! are at `+∞` keeps no parent, as in the code. The path is read back from the
//! target through the parents.
//!
//! # Outputs
//!
//! - matches: the shortest path's node for every query frame (the code's
//!   `getImageCorrespodences`). Confidence: `non_matching_cost − c` of that
//!   node. The code calls a path node *real* when `c < non_matching_cost` and
//!   *hidden* otherwise (`filterPath`), so real matches have a confidence
//!   `> 0` and hidden ones `≤ 0`: every hidden node ranks below every real one
//!   in a PR curve, and thresholding at 0 reproduces the code's split. When no
//!   path of finite cost exists (a query frame with every cost `+∞`), every
//!   query is left unmatched, as the code then returns no correspondence.
//! - scores: the same convention as [`crate::opr`]'s, `−A(r, q)`, the negated
//!   accumulated cost of the cheapest path from the source to node `(q, r)`,
//!   stored as `f32`; `−∞` where no path of finite cost reaches the node, and a
//!   NaN column (not scored) for a query frame that no such path reaches. ISM
//!   reaches every node, so with costs from descriptors every entry is finite.
//!   Accumulated costs grow along the query traversal, so only entries of one
//!   column compare with each other; a column's best entry is the end of the
//!   cheapest path *so far* (the online hypothesis), which need not be the
//!   final path's node, since that one also pays for the queries after `q`.
//!
//! # Differences from the reference code
//!
//! - The code's fan-out window is `r − K … r + K − 1`
//!   (`range(max(0, c − K), min(cols, c + K))` in `Graph.initFromMatrix`),
//!   although its docstring says fan-out 1 gives 3 children. That window is the
//!   default ([`FanOutWindow::Reference`]); [`FanOutWindow::Symmetric`] gives
//!   the docstring's `r − K … r + K`, which is also what OPR's code builds.
//! - Fan-out 0 is an error: the code's window is then empty and no path
//!   crosses two query frames (its docstring's "1 child" is not what it builds).
//! - The code reads the path back with `while par_id:`, which stops at node
//!   index 0, the pair (query 0, reference 0), and then skips index 0 again
//!   (`if not index: continue`). So when the path starts at that node the code
//!   reports no match for query 0; here query 0 is matched to reference 0.
//! - The code prints its progress and plots with matplotlib; here nothing is
//!   printed or plotted.
//!
//! The committed fixtures in `tests/fixtures/ism/` come from the code itself
//! (`scripts/reference/ism_fixture.py`) and pin the paths, accumulated costs
//! and parents.
//!
//! Cost: `O(N_r · N_q · K)` time; memory, beyond the `[reference × query]`
//! input (from descriptors: the `f32` similarity matrix), the `f32` score
//! matrix and one parent offset per node (1 byte while the parent window is
//! below 255 places, 2 below 65,535, else 4): 9 bytes per node with the
//! defaults, 115 MB at 3,576 × 3,576.

use crate::pairwise::checked_cosine_similarity;
use crate::validate;
use ndarray::{Array2, ArrayView2, ShapeBuilder};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use spl_core::{Match, MatchOutput, Matcher, Matches, Result, ScoreMatrix};

/// Smallest similarity turned into a cost: below it the cost is `1 / 1e-9 ≈ 1e9`.
const MIN_SIMILARITY: f64 = 1e-9;

/// Rows of at least this many reference places are relaxed in parallel.
const PARALLEL_ROW: usize = 2048;

/// Which reference places a node reaches in the next query frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum FanOutWindow {
    /// `r − K … r + K − 1` (clipped to the reference): K places back, K − 1
    /// forward, as the reference code builds its graph
    /// (`range(max(0, c − fanout), min(cols, c + fanout))`).
    Reference,
    /// `r − K … r + K`: as the reference code's docstring describes ("for
    /// fanout = 1, 3 children") and as OPR's code builds.
    Symmetric,
}

impl FanOutWindow {
    /// The inclusive range of parents `r` (in query frame `q − 1`) of the node
    /// at reference place `k`: the `r` whose window holds `k`.
    fn parents(self, k: usize, fan_out: usize, n_ref: usize) -> (usize, usize) {
        let hi = k.saturating_add(fan_out).min(n_ref - 1);
        let lo = match self {
            // r − K ≤ k ≤ r + K − 1  ⇔  k − K + 1 ≤ r ≤ k + K
            FanOutWindow::Reference => (k + 1).saturating_sub(fan_out),
            FanOutWindow::Symmetric => k.saturating_sub(fan_out),
        };
        (lo, hi)
    }

    /// The most parents a node can have.
    fn width(self, fan_out: usize, n_ref: usize) -> usize {
        let w = match self {
            FanOutWindow::Reference => fan_out.saturating_mul(2),
            FanOutWindow::Symmetric => fan_out.saturating_mul(2).saturating_add(1),
        };
        w.min(n_ref)
    }
}

/// ISM's parameters, with the reference code's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IsmParams {
    pub(crate) fan_out: usize,
    pub(crate) non_matching_cost: f64,
    pub(crate) window: FanOutWindow,
}

impl Default for IsmParams {
    fn default() -> Self {
        IsmParams {
            fan_out: 5,
            non_matching_cost: 6.0,
            window: FanOutWindow::Reference,
        }
    }
}

impl IsmParams {
    /// The reference code's defaults.
    pub fn new() -> Self {
        Self::default()
    }

    /// Fan-out `K` (≥ 1): how far the path may move through the reference per
    /// query frame (see [`FanOutWindow`]). Default 5: `fanout=5` in the
    /// reference's `demo.sh`, and its README's "Typical value is 5" (the
    /// argparse default of `img_seq_matcher.py` is 3).
    pub fn fan_out(mut self, k: usize) -> Self {
        self.fan_out = k;
        self
    }

    /// Cost from which a path node is "hidden" (non-matching) rather than a
    /// real match (≥ 0, finite): real iff `cost < non_matching_cost`
    /// (`filterPath` in `src/path_tools.py`). Default 6.0:
    /// `non_matching_cost=6.0` in the reference's `demo.sh`
    /// (`img_seq_matcher.py` requires it and has no default), the same value
    /// as OPR's `nonMatchCost`. With costs `1/cosine` it means a similarity
    /// of 1/6.
    pub fn non_matching_cost(mut self, c: f64) -> Self {
        self.non_matching_cost = c;
        self
    }

    /// The fan-out window. Default [`FanOutWindow::Reference`], the graph the
    /// reference code builds.
    pub fn window(mut self, w: FanOutWindow) -> Self {
        self.window = w;
        self
    }

    /// Validates; the error names the offending value.
    pub fn check(&self) -> Result<Ism> {
        if self.fan_out == 0 {
            return Err(validate::param(
                "fan_out",
                0,
                "must be at least 1 (with fan-out 0 a node has no child, so no path crosses two query frames)",
            ));
        }
        validate::finite("non_matching_cost", self.non_matching_cost)?;
        if self.non_matching_cost < 0.0 {
            return Err(validate::param(
                "non_matching_cost",
                self.non_matching_cost,
                "must not be negative (costs are never negative)",
            ));
        }
        Ok(Ism {
            params: self.clone(),
        })
    }
}

/// Validated ISM matcher.
#[derive(Debug, Clone)]
pub struct Ism {
    params: IsmParams,
}

/// Where a node's cheapest path comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parent {
    /// The source: the node is in query frame 0.
    Source,
    /// Reference place `r` of the previous query frame.
    Reference(usize),
}

/// One node of the shortest path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathNode {
    /// The matched reference place.
    pub reference: usize,
    /// The node's cost.
    pub cost: f64,
    /// Whether the reference code calls it hidden: `cost ≥ non_matching_cost`.
    pub hidden: bool,
}

/// Parent offsets within each node's parent window, in the narrowest type that holds them.
#[derive(Debug, Clone)]
enum Parents {
    U8(Vec<u8>),
    U16(Vec<u16>),
    U32(Vec<u32>),
}

trait Offset: Copy + Send + Sync + PartialEq {
    /// No parent.
    const NONE: Self;
    fn new(o: usize) -> Self;
    fn get(self) -> usize;
}

macro_rules! offset {
    ($t:ty) => {
        impl Offset for $t {
            const NONE: Self = <$t>::MAX;
            fn new(o: usize) -> Self {
                o as $t
            }
            fn get(self) -> usize {
                self as usize
            }
        }
    };
}
offset!(u8);
offset!(u16);
offset!(u32);

/// The whole result of the search.
#[derive(Debug, Clone)]
pub struct IsmSolution {
    /// `[reference × query]` (column-major): `−A(r, q)`, the negated
    /// accumulated cost of the cheapest path from the source to node `(q, r)`;
    /// `−∞` where no path of finite cost reaches it.
    pub scores: Array2<f32>,
    /// The shortest path, one node per query frame; `None` when no path of
    /// finite cost exists.
    pub path: Option<Vec<PathNode>>,
    /// The path's cost (the sum of its node costs, in the code's order of
    /// additions); `+∞` when there is no path.
    pub total_cost: f64,
    parents: Parents,
    n_ref: usize,
    fan_out: usize,
    window: FanOutWindow,
}

impl IsmSolution {
    /// The parent that node `(q, r)` keeps; `None` where no path of finite
    /// cost reaches it.
    pub fn parent(&self, q: usize, r: usize) -> Option<Parent> {
        let i = q * self.n_ref + r;
        let o = match &self.parents {
            Parents::U8(p) => (p[i] != u8::NONE).then(|| p[i].get()),
            Parents::U16(p) => (p[i] != u16::NONE).then(|| p[i].get()),
            Parents::U32(p) => (p[i] != u32::NONE).then(|| p[i].get()),
        }?;
        if q == 0 {
            return Some(Parent::Source);
        }
        let (lo, _) = self.window.parents(r, self.fan_out, self.n_ref);
        Some(Parent::Reference(lo + o))
    }

    /// Matches and scores in the crate's output contract (see the module docs).
    fn into_output(self, non_matching_cost: f64) -> MatchOutput {
        let n_q = self.scores.ncols();
        let best = match &self.path {
            Some(p) => p
                .iter()
                .map(|n| {
                    Some(Match {
                        reference: n.reference,
                        score: (non_matching_cost - n.cost) as f32,
                    })
                })
                .collect(),
            None => vec![None; n_q],
        };
        MatchOutput {
            scores: ScoreMatrix::new(self.scores),
            matches: Matches { best },
        }
        .mark_unscored()
    }
}

/// `c = 1 / max(s, 1e-9)` in `f64`.
fn cost_of_similarity(s: f32) -> f64 {
    1.0 / (s as f64).max(MIN_SIMILARITY)
}

fn cost_as_is(c: f32) -> f64 {
    c as f64
}

/// Relaxes the nodes `k0 .. k0 + cur.len()` of one query frame (the code's
/// edge relaxation, see the module docs): the first parent of least
/// `A(r, q − 1) + c` wins, and a node whose candidates are all `+∞` keeps none.
fn relax<T: Offset>(
    k0: usize,
    prev: &[f64],
    col: &[f32],
    cost: fn(f32) -> f64,
    window: FanOutWindow,
    fan_out: usize,
    cur: &mut [f64],
    par: &mut [T],
    score: &mut [f32],
) {
    let n_ref = prev.len();
    for (i, ((a, p), s)) in cur.iter_mut().zip(par.iter_mut()).zip(score).enumerate() {
        let k = k0 + i;
        let w = cost(col[k]);
        let (lo, hi) = window.parents(k, fan_out, n_ref);
        let mut best = f64::INFINITY;
        let mut arg = T::NONE;
        for (o, &d) in prev[lo..=hi].iter().enumerate() {
            let cand = d + w;
            if cand < best {
                best = cand;
                arg = T::new(o);
            }
        }
        *a = best;
        *p = arg;
        *s = -(best as f32);
    }
}

impl Ism {
    /// The search over `input` `[reference × query]`, column-major, whose
    /// entries `cost` maps to node costs.
    fn search<T: Offset>(
        &self,
        input: ArrayView2<f32>,
        cost: fn(f32) -> f64,
        wrap: fn(Vec<T>) -> Parents,
    ) -> IsmSolution {
        let (n_ref, n_q) = input.dim();
        let (k, window) = (self.params.fan_out, self.params.window);
        let data = input
            .t()
            .to_slice()
            .expect("the search reads a column-major matrix");
        let mut scores = vec![0f32; n_ref * n_q];
        let mut parents = vec![T::NONE; n_ref * n_q];
        let mut prev = vec![0f64; n_ref];
        let mut cur = vec![0f64; n_ref];
        for q in 0..n_q {
            let col = &data[q * n_ref..(q + 1) * n_ref];
            let sc = &mut scores[q * n_ref..(q + 1) * n_ref];
            let pa = &mut parents[q * n_ref..(q + 1) * n_ref];
            if q == 0 {
                // The source's edges: dist(source) = 0, then 0 + c, kept if below +∞.
                for r in 0..n_ref {
                    let a = 0.0 + cost(col[r]);
                    cur[r] = a;
                    sc[r] = -(a as f32);
                    pa[r] = if a < f64::INFINITY {
                        T::new(0)
                    } else {
                        T::NONE
                    };
                }
            } else if n_ref < PARALLEL_ROW {
                relax(0, &prev, col, cost, window, k, &mut cur, pa, sc);
            } else {
                let chunk = n_ref.div_ceil(4 * rayon::current_num_threads()).max(512);
                cur.par_chunks_mut(chunk)
                    .zip(pa.par_chunks_mut(chunk))
                    .zip(sc.par_chunks_mut(chunk))
                    .enumerate()
                    .for_each(|(c, ((cu, p), s))| {
                        relax(c * chunk, &prev, col, cost, window, k, cu, p, s)
                    });
            }
            std::mem::swap(&mut prev, &mut cur);
        }
        // The target: the first last-row node of least accumulated cost.
        let mut total_cost = f64::INFINITY;
        let mut end = None;
        for (r, &a) in prev.iter().enumerate() {
            if a < total_cost {
                total_cost = a;
                end = Some(r);
            }
        }
        let mut sol = IsmSolution {
            scores: Array2::from_shape_vec((n_ref, n_q).f(), scores).expect("n_ref × n_q values"),
            path: None,
            total_cost,
            parents: wrap(parents),
            n_ref,
            fan_out: k,
            window,
        };
        if let Some(mut r) = end {
            let mut path = Vec::with_capacity(n_q);
            for q in (0..n_q).rev() {
                let c = cost(data[q * n_ref + r]);
                path.push(PathNode {
                    reference: r,
                    cost: c,
                    // The code's `v < non_matching_cost` is real; costs are never NaN.
                    hidden: c >= self.params.non_matching_cost,
                });
                match sol.parent(q, r) {
                    Some(Parent::Reference(p)) => r = p,
                    Some(Parent::Source) => break,
                    None => unreachable!("a node of finite accumulated cost has a parent"),
                }
            }
            path.reverse();
            sol.path = Some(path);
        }
        sol
    }

    /// Runs the search on a matrix that is already validated.
    fn solve(&self, m: ArrayView2<f32>, cost: fn(f32) -> f64) -> IsmSolution {
        // The search walks query columns; give it a column-major copy if needed.
        let owned;
        let m: ArrayView2<f32> = if m.t().is_standard_layout() {
            m.reborrow()
        } else {
            owned = {
                let mut o = Array2::zeros(m.dim().f());
                o.assign(&m);
                o
            };
            owned.view()
        };
        let width = self
            .params
            .window
            .width(self.params.fan_out, m.nrows().max(1));
        if width < u8::MAX as usize {
            self.search::<u8>(m, cost, Parents::U8)
        } else if width < u16::MAX as usize {
            self.search::<u16>(m, cost, Parents::U16)
        } else {
            self.search::<u32>(m, cost, Parents::U32)
        }
    }

    /// The search on a cost matrix `[reference × query]` used as it is (the
    /// reference code's input, transposed): smaller = better, no NaN, no
    /// negative value; `+∞` marks a node that no path may use.
    pub fn solve_cost(&self, cost: ArrayView2<f32>) -> Result<IsmSolution> {
        validate::no_nan("cost matrix", cost)?;
        if let Some(((r, q), &v)) = cost.indexed_iter().find(|(_, &v)| v < 0.0) {
            return Err(validate::param(
                &format!("cost matrix [reference {r}, query {q}]"),
                v,
                "ISM costs must not be negative (the reference code assumes positive costs)",
            ));
        }
        Ok(self.solve(cost, cost_as_is))
    }

    /// The search on a similarity matrix `[reference × query]` (higher = more
    /// alike), with node costs `1 / max(s, 1e-9)`.
    pub fn solve_similarity(&self, s: ArrayView2<f32>) -> Result<IsmSolution> {
        validate::no_nan("similarity matrix", s)?;
        Ok(self.solve(s, cost_of_similarity))
    }

    /// ISM on a cost matrix, in the crate's output contract (module docs).
    pub fn match_cost(&self, cost: ArrayView2<f32>) -> Result<MatchOutput> {
        Ok(self
            .solve_cost(cost)?
            .into_output(self.params.non_matching_cost))
    }

    /// ISM on a similarity matrix, in the crate's output contract (module docs).
    pub fn match_similarity(&self, s: ArrayView2<f32>) -> Result<MatchOutput> {
        Ok(self
            .solve_similarity(s)?
            .into_output(self.params.non_matching_cost))
    }
}

impl Matcher for Ism {
    fn name(&self) -> String {
        "ism".into()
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
    use ndarray::array;

    /// splitmix64, so that test frames have no periodic structure.
    fn mix(mut z: u64) -> u64 {
        z = z.wrapping_add(0x9E3779B97F4A7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }

    fn path_of(sol: &IsmSolution) -> Vec<usize> {
        sol.path
            .as_ref()
            .expect("a path")
            .iter()
            .map(|n| n.reference)
            .collect()
    }

    /// The reference code's own `test/test_matrix.py`: query rows
    /// `[0.1, 0.2, 4.0]` and `[3.0, 2.0, 0.2]`, fan-out 2. Node (0, 0) cannot
    /// reach reference 2 (its window is 0 … 1), so the path is 1 → 2 at cost 0.4.
    #[test]
    fn reproduces_the_reference_unit_test() {
        let cost_qr = array![[0.1f32, 0.2, 4.0], [3.0, 2.0, 0.2]];
        let ism = IsmParams::new()
            .fan_out(2)
            .non_matching_cost(0.24)
            .check()
            .unwrap();
        let sol = ism.solve_cost(cost_qr.t()).unwrap();
        assert_eq!(path_of(&sol), [1, 2]);
        assert!((sol.total_cost - (0.2f32 as f64 + 0.2f32 as f64)).abs() < 1e-12);
        assert!(sol.path.as_ref().unwrap().iter().all(|n| !n.hidden));
        // A(2, 1) = 0.2 + min(A(1, 0), A(2, 0)) = 0.2 + 0.2, from parent 1.
        assert_eq!(sol.parent(1, 2), Some(Parent::Reference(1)));
        assert_eq!(sol.parent(0, 2), Some(Parent::Source));
        // A(0, 1) = 3.0 + min(0.1, 0.2): the parent window of reference 0 is 0 … 2.
        assert!((-sol.scores[[0, 1]] - 3.1).abs() < 1e-6);
        assert_eq!(sol.parent(1, 0), Some(Parent::Reference(0)));
    }

    #[test]
    fn reference_window_reaches_k_back_and_k_minus_1_forward() {
        // 10 places; query 0 is cheapest at place 5; query 1 costs 0 at `target`.
        for (window, target, reachable) in [
            (FanOutWindow::Reference, 0, true),   // 5 − 5
            (FanOutWindow::Reference, 9, true),   // 5 + 4
            (FanOutWindow::Symmetric, 9, true),   // 5 + 4 ≤ 5 + 5
            (FanOutWindow::Reference, 10, false), // 5 + 5: one too far
            (FanOutWindow::Symmetric, 10, true),  // 5 + 5
        ] {
            let n = 12;
            let mut c = Array2::from_elem((n, 2), 10.0f32);
            c[[5, 0]] = 0.0;
            c[[target, 1]] = 0.0;
            let sol = IsmParams::new()
                .window(window)
                .check()
                .unwrap()
                .solve_cost(c.view())
                .unwrap();
            let p = path_of(&sol);
            assert_eq!(
                p == [5, target],
                reachable,
                "{window:?} target {target}: {p:?}"
            );
            assert_eq!(sol.total_cost == 0.0, reachable);
        }
    }

    #[test]
    fn ties_keep_the_first_parent_and_the_first_end() {
        // All costs equal: every node's first parent in its window, the path ends at place 0.
        let c = Array2::from_elem((6, 4), 1.0f32);
        let sol = IsmParams::new()
            .fan_out(2)
            .check()
            .unwrap()
            .solve_cost(c.view())
            .unwrap();
        // Parents of place k under the reference window with K = 2: k − 1 … k + 2.
        assert_eq!(sol.parent(1, 0), Some(Parent::Reference(0)));
        assert_eq!(sol.parent(1, 3), Some(Parent::Reference(2)));
        assert_eq!(path_of(&sol), [0, 0, 0, 0]);
        assert_eq!(sol.total_cost, 4.0);
    }

    #[test]
    fn a_fan_out_beyond_the_reference_picks_each_columns_minimum() {
        let c = array![[3.0f32, 1.0, 2.0], [1.0, 3.0, 0.5], [2.0, 2.0, 3.0]];
        let sol = IsmParams::new()
            .fan_out(10)
            .check()
            .unwrap()
            .solve_cost(c.view())
            .unwrap();
        assert_eq!(path_of(&sol), [1, 0, 1]);
        assert_eq!(sol.total_cost, 2.5);
    }

    #[test]
    fn hidden_nodes_rank_below_real_ones() {
        // A clean diagonal of cost 1 except queries 3 and 4, where the diagonal costs 8 > 6.
        let n = 10;
        let mut c = Array2::from_elem((n, n), 9.0f32);
        for q in 0..n {
            c[[q, q]] = if q == 3 || q == 4 { 8.0 } else { 1.0 };
        }
        let ism = IsmParams::new().check().unwrap();
        let out = ism.match_cost(c.view()).unwrap();
        for q in 0..n {
            let m = out.matches.best[q].unwrap();
            assert_eq!(m.reference, q);
            let expected = if q == 3 || q == 4 { 6.0 - 8.0 } else { 5.0 };
            assert_eq!(m.score, expected, "query {q}");
        }
        let sol = ism.solve_cost(c.view()).unwrap();
        let hidden: Vec<bool> = sol.path.unwrap().iter().map(|n| n.hidden).collect();
        assert_eq!(hidden.iter().filter(|&&h| h).count(), 2);
        assert!(hidden[3] && hidden[4]);
        // A cost exactly at the threshold is hidden, as `v < non_matching_cost` decides.
        let at = IsmParams::new().non_matching_cost(8.0).check().unwrap();
        let sol = at.solve_cost(c.view()).unwrap();
        assert!(sol.path.unwrap()[3].hidden);
    }

    #[test]
    fn scores_are_negated_accumulated_costs() {
        let c = array![[1.0f32, 4.0, 2.0], [2.0, 1.0, 8.0]];
        let sol = IsmParams::new()
            .fan_out(1)
            .check()
            .unwrap()
            .solve_cost(c.view())
            .unwrap();
        // Fan-out 1 (reference window): r reaches r − 1 and r, so place k's parents are k, k + 1.
        // A(·, 0) = [1, 2]; A(0, 1) = 4 + min(1, 2) = 5; A(1, 1) = 1 + min(2) = 3;
        // A(0, 2) = 2 + min(5, 3) = 5 (parent 1); A(1, 2) = 8 + 3 = 11.
        let expected = array![[-1.0f32, -5.0, -5.0], [-2.0, -3.0, -11.0]];
        assert_eq!(sol.scores, expected);
        assert_eq!(path_of(&sol), [1, 1, 0]);
        assert_eq!(sol.parent(2, 0), Some(Parent::Reference(1)));
    }

    #[test]
    fn infinite_costs_block_nodes_and_a_blocked_frame_leaves_no_path() {
        let inf = f32::INFINITY;
        // Query 1 may only use place 2; place 0 of query 2 is then out of reach (fan-out 1).
        let c = array![[1.0f32, inf, 1.0], [1.0, inf, 1.0], [1.0, 1.0, 1.0]];
        let ism = IsmParams::new().fan_out(1).check().unwrap();
        let sol = ism.solve_cost(c.view()).unwrap();
        assert_eq!(sol.parent(1, 0), None);
        assert_eq!(sol.scores[[0, 1]], f32::NEG_INFINITY);
        assert_eq!(sol.parent(2, 0), None);
        assert_eq!(path_of(&sol), [2, 2, 1]);
        // Query 1 blocked everywhere: no path, no match; the queries that no
        // path reaches are not scored (NaN columns, −∞ before).
        let c = array![[1.0f32, inf, 1.0], [1.0, inf, 1.0]];
        let out = ism.match_cost(c.view()).unwrap();
        assert!(out.matches.best.iter().all(|m| m.is_none()));
        for q in [1, 2] {
            assert!(out.scores.scores.column(q).iter().all(|v| v.is_nan()));
        }
        assert_eq!(out.scores.scores[[0, 0]], -1.0);
    }

    #[test]
    fn similarity_cost_is_the_inverse_capped_at_1e9() {
        assert_eq!(cost_of_similarity(0.5), 2.0);
        // 1 / 1e-9 in f64 is 999,999,999.9999999, as numpy computes it.
        assert_eq!(cost_of_similarity(0.0), 1.0 / 1e-9);
        assert_eq!(cost_of_similarity(-0.7), 1.0 / 1e-9);
        assert!((cost_of_similarity(0.0) - 1e9).abs() < 1e-6);
        let s = array![[0.9f32, 0.1], [0.2, 0.8]];
        let out = IsmParams::new()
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
        assert_eq!(m, [0, 1]);
        let a0 = 1.0 / (0.9f32 as f64);
        assert!((out.scores.scores[[0, 0]] as f64 + a0).abs() < 1e-6);
        let a1 = a0 + 1.0 / (0.8f32 as f64);
        assert!((out.scores.scores[[1, 1]] as f64 + a1).abs() < 1e-5);
        assert!((out.matches.best[1].unwrap().score as f64 - (6.0 - 1.0 / 0.8)).abs() < 1e-6);
    }

    #[test]
    fn follows_a_route_on_descriptors() {
        // 60 reference frames; the query drives at varying speed (steps 0 … 2).
        let h = |x: u64| (mix(x) >> 40) as f32 / 16777216.0 - 0.5;
        let reference = Array2::from_shape_fn((60, 32), |(t, k)| h((t * 32 + k) as u64 + 1));
        let steps = [1usize, 1, 2, 0, 1, 2, 2, 1, 0, 1];
        let mut places = vec![3usize];
        for i in 0..40 {
            places.push(places.last().unwrap() + steps[i % steps.len()]);
        }
        let query = Array2::from_shape_fn((places.len(), 32), |(q, k)| {
            reference[[places[q], k]] + 0.2 * h((q * 32 + k) as u64 + 7777)
        });
        let out = IsmParams::new()
            .check()
            .unwrap()
            .match_traversals(reference.view(), query.view())
            .unwrap();
        let got: Vec<usize> = out
            .matches
            .best
            .iter()
            .map(|m| m.unwrap().reference)
            .collect();
        assert_eq!(got, places);
        assert!(out.matches.best.iter().all(|m| m.unwrap().score > 0.0));
        assert_eq!(out.scores.scores.dim(), (60, places.len()));
    }

    #[test]
    fn a_parallel_row_gives_the_sequential_result() {
        // 3,000 places exceed PARALLEL_ROW; compare with the same search on narrow chunks.
        let n_ref = 3000;
        let c = Array2::from_shape_fn((n_ref, 6).f(), |(r, q)| {
            ((r * 7919 + q * 104729) % 1000) as f32 / 100.0
        });
        let ism = IsmParams::new().check().unwrap();
        let sol = ism.solve_cost(c.view()).unwrap();
        let mut prev: Vec<f64> = c.column(0).iter().map(|&v| v as f64).collect();
        for q in 1..6 {
            let col: Vec<f32> = c.column(q).to_vec();
            let mut cur = vec![0f64; n_ref];
            let mut par = vec![0u8; n_ref];
            let mut sc = vec![0f32; n_ref];
            relax(
                0,
                &prev,
                &col,
                cost_as_is,
                FanOutWindow::Reference,
                5,
                &mut cur,
                &mut par,
                &mut sc,
            );
            for r in 0..n_ref {
                assert_eq!(sc[r], sol.scores[[r, q]], "({q}, {r})");
                let (lo, _) = FanOutWindow::Reference.parents(r, 5, n_ref);
                assert_eq!(
                    sol.parent(q, r),
                    Some(Parent::Reference(lo + par[r] as usize))
                );
            }
            prev = cur;
        }
    }

    #[test]
    fn wide_windows_store_wider_offsets() {
        // Fan-out 200 over 500 places: offsets up to 399 need u16.
        let c = Array2::from_shape_fn((500, 3), |(r, q)| ((r * 31 + q * 17) % 97) as f32);
        let sol = IsmParams::new()
            .fan_out(200)
            .check()
            .unwrap()
            .solve_cost(c.view())
            .unwrap();
        assert!(matches!(sol.parents, Parents::U16(_)));
        // Each column's minimum is reachable from anywhere within ±200: check one parent by hand.
        let (lo, hi) = FanOutWindow::Reference.parents(450, 200, 500);
        assert_eq!((lo, hi), (251, 499));
        let best = (lo..=hi)
            .min_by(|&a, &b| (-sol.scores[[a, 1]]).total_cmp(&-sol.scores[[b, 1]]))
            .unwrap();
        assert_eq!(sol.parent(2, 450), Some(Parent::Reference(best)));
    }

    #[test]
    fn rejects_bad_parameters_and_inputs() {
        let e = IsmParams::new().fan_out(0).check().unwrap_err().to_string();
        assert!(e.contains("fan_out = 0"), "{e}");
        let e = IsmParams::new()
            .non_matching_cost(-1.5)
            .check()
            .unwrap_err()
            .to_string();
        assert!(e.contains("non_matching_cost = -1.5"), "{e}");
        let e = IsmParams::new()
            .non_matching_cost(f64::INFINITY)
            .check()
            .unwrap_err()
            .to_string();
        assert!(e.contains("non_matching_cost = inf"), "{e}");
        let ism = IsmParams::new().check().unwrap();
        let e = ism
            .solve_cost(array![[1.0f32, 2.0], [-0.5, 1.0]].view())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("reference 1, query 0") && e.contains("-0.5"),
            "{e}"
        );
        let e = ism
            .match_similarity(array![[1.0f32, f32::NAN]].view())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("similarity matrix") && e.contains("column 1"),
            "{e}"
        );
        assert!(ism
            .match_traversals(array![[1.0f32, 2.0]].view(), array![[1.0f32]].view())
            .is_err());
    }
}
