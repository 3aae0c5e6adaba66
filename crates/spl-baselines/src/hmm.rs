//! HMM sequence matching after Hansen & Browning, "Visual Place Recognition
//! using HMM Sequence Matching", IROS 2014.
//!
//! The paper's model: the hidden states are the reference places, the
//! observations the query frames; emission probabilities come from a matrix of
//! low-resolution, contrast-enhanced image similarities (the SeqSLAM front-end);
//! state transitions enforce local velocity constraints; the most likely path
//! through a local query sequence — a path through the matrix that may pause or
//! skip, unlike SeqSLAM's straight lines — is recovered with the Viterbi
//! algorithm, "reminiscent of Dynamic Time Warping".
//!
//! What the paper states (in its abstract):
//! the states are database places, the optimal alignment "can be viewed as a
//! discontinuous path through the matrix", "the state transitions enforce local
//! velocity constraints", Viterbi recovers the most likely path, and a rank
//! reduction of the similarity-probability matrix makes the *scoring* of
//! sequence matches more robust. Its parameter values (velocity range,
//! transition probabilities, sequence length) were not available to check
//! here, so every default below is marked as this crate's choice.
//!
//! This implementation, for the local query sequence `N − T + 1 … N` (the
//! match is the state at the current frame `N`; causal except for the place
//! prior below, estimated from the whole query traversal):
//! - emissions `log b_i(t) = −DD(i, t)`, with `DD` OpenSeqSLAM's contrast-enhanced
//!   difference matrix (see [`crate::seqslam`]; NaN cells are impossible states).
//!   `DD` is a local z-score, so the emission scale is one standard deviation
//!   of the difference among neighbouring places;
//! - transitions `i → i + m` for `m ∈ min_step ..= max_step`, any other
//!   transition impossible: `a(1) = p_advance` (the reference's own speed), the
//!   other allowed steps sharing `1 − p_advance` equally; a uniform initial
//!   distribution;
//! - Viterbi on costs `c = −log`: `C_0(i) = DD(i, t_0)`,
//!   `C_k(i) = DD(i, t_k) + min_m (C_{k−1}(i − m) + ln a_max − ln a(m))`, where the
//!   constant `ln a_max` (every path makes `T − 1` moves) makes the most likely
//!   move free, so equal transitions reproduce a pure sum of differences;
//! - with [`HmmParams::place_prior`] (default), emission costs `DD(i, t) + ln π_i`,
//!   `π_i` the mean over the query traversal of `softmax_i(−DD(·, t))`.
//!
//! What issue 16 found (the HMM lost to single-frame matching): with
//! `a(0) = a(1) = a(2)` a path may stand still at no cost, and a place whose
//! row of `DD` is a little low for every query — `DD` is a z-score across
//! places, so a posterior, and such a place is favoured once per frame —
//! captured every local sequence near it as a path that never moves. On
//! Nordland 64×32 summer→winter (first 1,000 frames) one reference place took
//! 94 queries, in runs of up to 22 consecutive queries; recall@1 (±2) was 33 %
//! against 75 % with steps fixed to 1. The transition probabilities and the
//! place prior each reduce it; `baselines.md` §1 has the numbers.
//!
//! The score matrix holds `−C_{T−1}(i)`: the negative cost of the best path
//! that ends at place `i` (the global-minimum shift of the enhanced matrix is
//! applied as in SeqSLAM). The confidence is SeqSLAM's ratio test on those path
//! costs, `1 − best / (best outside ±r_window/2)`, so that the two methods' PR
//! curves are comparable; it is a choice of this crate, not the paper's score.
//!
//! Not implemented: the paper's rank reduction of the similarity-probability
//! matrix (it needs the full matrix and its SVD) and any learnt transition
//! probabilities. Parameter defaults below that the paper does not fix are this
//! crate's choices, each stated.
//!
//! Cost: `O(N_q · N_r · (dim + R + T·|steps|))`, `D` computed twice with the
//! place prior; memory as SeqSLAM's (banded).

use crate::difference::{
    block_size, descriptor_source, for_each_block, Band, Difference, DifferenceSource, Progress,
};
use crate::seqslam::{enhance_band, finish_costs, ratio_score};
use crate::validate;
use ndarray::ArrayView2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use spl_core::{MatchOutput, Matcher, Result};

/// Parameters of the HMM matcher.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HmmParams {
    pub(crate) length: usize,
    pub(crate) min_step: usize,
    pub(crate) max_step: usize,
    #[serde(default = "uniform_advance")]
    pub(crate) p_advance: f64,
    #[serde(default)]
    pub(crate) place_prior: bool,
    pub(crate) contrast_enhancement: bool,
    pub(crate) contrast_r: usize,
    pub(crate) r_window: usize,
    pub(crate) difference: Difference,
}

impl Default for HmmParams {
    fn default() -> Self {
        HmmParams {
            length: 10,
            min_step: 0,
            max_step: 2,
            p_advance: 0.88,
            place_prior: true,
            contrast_enhancement: true,
            contrast_r: 10,
            r_window: 10,
            difference: Difference::Sad,
        }
    }
}

impl HmmParams {
    /// The frames each traversal needs: `length` query frames, and at least
    /// two reference places (a transition needs somewhere to go).
    pub fn min_frames(&self) -> crate::MinFrames {
        crate::MinFrames {
            param: "length",
            value: self.length,
            reference: self.length.max(2),
            query: self.length,
        }
    }

    /// The defaults below.
    pub fn new() -> Self {
        Self::default()
    }

    /// Frames in the local query sequence `T` (≥ 1). Default 10: the sequence
    /// length of the paper's comparisons (SPEC §7, TW 10).
    pub fn length(mut self, t: usize) -> Self {
        self.length = t;
        self
    }

    /// Smallest move between consecutive query frames, in reference places.
    /// Default 0 (the vehicle may stop, as the paper's "discontinuous path"
    /// allows; this crate's choice).
    pub fn min_step(mut self, m: usize) -> Self {
        self.min_step = m;
        self
    }

    /// Largest move between consecutive query frames. Default 2 (twice the
    /// reference speed, covering OpenSeqSLAM's 0.8…1.2 with room; this crate's choice).
    pub fn max_step(mut self, m: usize) -> Self {
        self.max_step = m;
        self
    }

    /// Probability of moving exactly one reference place per query frame (the
    /// reference's own speed), in `(0, 1]`; the other allowed steps share the
    /// rest equally. `1/|steps|` gives equal transitions, this matcher's model
    /// before issue 16; ignored when step 1 is not allowed or is the only one.
    ///
    /// Default 0.88, this crate's choice (the paper's transition probabilities
    /// were not available to check), derived from OpenSeqSLAM's speed range
    /// `vmin … vmax = 0.8 … 1.2`: a speed drawn uniformly from it moves a
    /// sequence's end by `(T − 1)·v`, of variance `(T − 1)²·0.4²/12 = 1.08`
    /// places at `T = 10`; steps 0…2 drawn independently with `a(0) = a(2) = q`
    /// give `(T − 1)·2q`, equal at `q = 0.06`, so `a(1) = 0.88`. A stop or a
    /// skip then costs `ln(0.88/0.06) ≈ 2.7` nats, about 2.7 standard
    /// deviations of the enhanced difference. Without contrast enhancement the
    /// differences are in their own units, so the same probability weighs
    /// differently against them.
    pub fn p_advance(mut self, p: f64) -> Self {
        self.p_advance = p;
        self
    }

    /// Divide each emission by its place's prior (default on): a hybrid HMM's
    /// "scaled likelihood" `p(o | s) ∝ p(s | o) / p(s)` (Bourlard & Morgan,
    /// *Connectionist Speech Recognition: A Hybrid Approach*, 1994), with the
    /// posterior `p(s = i | o_t) = softmax_i(−DD(·, t))` of this matcher's own
    /// emission model and the prior `π_i` its mean over all query frames; the
    /// emission cost becomes `DD(i, t) + ln π_i`. `DD` is normalised across
    /// places for each query, which makes it a posterior, not a likelihood: a
    /// place that resembles every query a little (a "hub") would otherwise be
    /// rewarded once per frame of a path that stays on it. Uses the whole
    /// query traversal (one extra pass over `D`), so a match depends on later
    /// queries, as the paper's rank reduction of the whole matrix does. Off
    /// reproduces the emissions before issue 16.
    pub fn place_prior(mut self, on: bool) -> Self {
        self.place_prior = on;
        self
    }

    /// Contrast-enhance the difference matrix (the paper's "contrast-enhanced"
    /// similarities; OpenSeqSLAM's enhancement). Default on.
    pub fn contrast_enhancement(mut self, on: bool) -> Self {
        self.contrast_enhancement = on;
        self
    }

    /// Enhancement window `R` (even). Default 10, OpenSeqSLAM's `contrastEnhancement.R`.
    pub fn contrast_r(mut self, r: usize) -> Self {
        self.contrast_r = r;
        self
    }

    /// Exclusion window of the ratio confidence (even). Default 10, OpenSeqSLAM's `Rwindow`.
    pub fn r_window(mut self, r: usize) -> Self {
        self.r_window = r;
        self
    }

    /// Difference of descriptors. Default [`Difference::Sad`] (the SeqSLAM front-end the paper uses).
    pub fn difference(mut self, d: Difference) -> Self {
        self.difference = d;
        self
    }

    /// Validates; the error names the offending value.
    pub fn check(&self) -> Result<Hmm> {
        if self.length == 0 {
            return Err(validate::param("length", 0, "must be positive"));
        }
        if self.min_step > self.max_step {
            return Err(validate::param(
                "min_step",
                self.min_step,
                format!("is greater than max_step = {}", self.max_step),
            ));
        }
        if self.max_step > MAX_STEP {
            return Err(validate::param(
                "max_step",
                self.max_step,
                format!(
                    "must be at most {MAX_STEP} reference places per query frame (one \
                     transition cost is held and tried per allowed step)"
                ),
            ));
        }
        if !(self.p_advance > 0.0 && self.p_advance <= 1.0) {
            return Err(validate::param(
                "p_advance",
                self.p_advance,
                "must be in (0, 1]",
            ));
        }
        if self.contrast_enhancement {
            validate::even_positive("contrast_r", self.contrast_r)?;
        }
        if self.r_window % 2 == 1 {
            return Err(validate::param("r_window", self.r_window, "must be even"));
        }
        Ok(Hmm {
            step_costs: step_costs(self.min_step, self.max_step, self.p_advance),
            params: self.clone(),
            progress: None,
        })
    }
}

/// The largest `max_step` [`HmmParams::check`] accepts.
pub const MAX_STEP: usize = 1 << 20;

/// What a run record without `p_advance` (written when transitions were equal)
/// reads back as: the uniform model of the then-default steps 0…2.
fn uniform_advance() -> f64 {
    1.0 / 3.0
}

/// The transition costs `ln a_max − ln a(m)` for each allowed step `m = lo ..= hi`
/// (`a(1) = p_advance`, the other steps sharing `1 − p_advance` equally; uniform
/// when 1 is not allowed or is the only step), `+inf` where `a(m) = 0`.
///
/// Measured from the most likely step so that equal transitions cost nothing:
/// every path over `T` frames makes `T − 1` moves, so the constant changes no
/// path's rank, but the ratio confidence is not invariant to a constant added
/// to all path costs.
fn step_costs(lo: usize, hi: usize, p_advance: f64) -> Vec<f32> {
    let k = hi - lo + 1;
    if !(lo..=hi).contains(&1) || k == 1 {
        return vec![0.0; k];
    }
    let other = (1.0 - p_advance) / (k - 1) as f64;
    let best = p_advance.max(other);
    (lo..=hi)
        .map(|m| {
            let a = if m == 1 { p_advance } else { other };
            if a > 0.0 {
                (best.ln() - a.ln()) as f32
            } else {
                f32::INFINITY
            }
        })
        .collect()
}

/// Validated HMM matcher.
#[derive(Debug, Clone)]
pub struct Hmm {
    params: HmmParams,
    /// `ln a_max − ln a(m)` for `m = min_step ..= max_step` (`+inf` = impossible).
    step_costs: Vec<f32>,
    progress: Option<Progress>,
}

impl Hmm {
    /// Reports progress (query columns done) to `p` while matching.
    pub fn with_progress(mut self, p: Progress) -> Self {
        self.progress = Some(p);
        self
    }

    /// Viterbi over `cols` (the local sequence's difference columns, oldest
    /// first): `out[i]` = cost of the best path ending at place `i` (`+inf` if none).
    pub fn viterbi(&self, cols: &[&[f32]], prev: &mut Vec<f32>, out: &mut [f32]) {
        let n = out.len();
        let (lo, hi) = (self.params.min_step, self.params.max_step);
        out.copy_from_slice(cols[0]);
        for col in &cols[1..] {
            prev.clear();
            prev.extend_from_slice(out);
            out.fill(f32::INFINITY);
            for m in lo..=hi.min(n.saturating_sub(1)) {
                let c = self.step_costs[m - lo];
                for (o, &p) in out[m..].iter_mut().zip(&prev[..n - m]) {
                    if p + c < *o {
                        *o = p + c;
                    }
                }
            }
            for (o, &d) in out.iter_mut().zip(col.iter()) {
                *o += d;
            }
        }
    }

    /// Every check of the traversals' lengths that matching makes before any
    /// work, for a caller that knows the lengths before the traversals exist
    /// (a planner listing what a short route cannot run).
    pub fn check_lengths(&self, n_ref: usize, n_q: usize) -> Result<()> {
        let p = &self.params;
        p.min_frames().check(n_ref, n_q)?;
        if p.length > 1 && p.min_step >= n_ref {
            return Err(validate::param(
                "min_step",
                p.min_step,
                format!(
                    "every move of at least {} places leaves the reference traversal ({n_ref} \
                         places), so no path of length = {} exists",
                    p.min_step, p.length
                ),
            ));
        }
        validate::ratio_window(p.r_window, n_ref)
    }

    /// Runs the matcher on a difference source.
    pub fn match_source(&self, src: &dyn DifferenceSource) -> Result<MatchOutput> {
        let p = &self.params;
        let (n_ref, n_q) = (src.n_reference(), src.n_query());
        self.check_lengths(n_ref, n_q)?;
        let t = p.length;
        let prior = p.place_prior.then(|| self.log_place_prior(src));
        let mut out = vec![f32::NAN; n_ref * n_q];
        let blocks = for_each_block(
            src,
            t - 1,
            0,
            &mut out,
            |qs| qs.end >= t,
            self.progress.as_ref(),
            |qs, band, out_cols| {
                let Some(mut band) = band else {
                    return (f32::INFINITY, Vec::new());
                };
                let mut min = if p.contrast_enhancement {
                    enhance_band(&mut band, p.contrast_r / 2)
                } else {
                    f32::INFINITY
                };
                if let Some(prior) = &prior {
                    min = f32::INFINITY;
                    for col in band.columns_mut() {
                        for (v, &lp) in col.iter_mut().zip(prior) {
                            if v.is_finite() {
                                *v += lp;
                                min = min.min(*v);
                            }
                        }
                    }
                }
                let mut prev = Vec::with_capacity(n_ref);
                let mut found = Vec::new();
                for nq in qs.clone().filter(|&nq| nq + 1 >= t) {
                    let cols: Vec<&[f32]> = (0..t).map(|k| band.col(nq + 1 - t + k)).collect();
                    let o = &mut out_cols[(nq - qs.start) * n_ref..(nq - qs.start + 1) * n_ref];
                    self.viterbi(&cols, &mut prev, o);
                    found.push((nq, ratio_score(o, p.r_window)));
                }
                (min, found)
            },
        );
        Ok(finish_costs(
            out,
            n_ref,
            n_q,
            blocks,
            t,
            p.contrast_enhancement || prior.is_some(),
        ))
    }

    /// `ln π_i` for every place: the mean over all query frames of the posterior
    /// `softmax_i(−DD(·, t))` (impossible cells have posterior 0); 0 for a place
    /// that is possible in no frame, whose cells stay `+inf` anyway.
    fn log_place_prior(&self, src: &dyn DifferenceSource) -> Vec<f32> {
        let p = &self.params;
        let (n_ref, n_q) = (src.n_reference(), src.n_query());
        let block = block_size(n_q);
        let sum = (0..n_q.div_ceil(block))
            .into_par_iter()
            .map(|b| {
                let cols = b * block..((b + 1) * block).min(n_q);
                let mut band = Band {
                    start: cols.start,
                    n_ref,
                    data: vec![0f32; cols.len() * n_ref],
                };
                src.fill_columns(cols, &mut band.data);
                if p.contrast_enhancement {
                    enhance_band(&mut band, p.contrast_r / 2);
                }
                let mut sum = vec![0f64; n_ref];
                let mut w = vec![0f64; n_ref];
                for col in band.columns_mut() {
                    let m = col.iter().fold(f32::INFINITY, |m, &v| m.min(v));
                    if !m.is_finite() {
                        continue;
                    }
                    // exp(−(v − m)) is 0 for v = +inf.
                    for (w, &v) in w.iter_mut().zip(col.iter()) {
                        *w = (-((v - m) as f64)).exp();
                    }
                    let z: f64 = w.iter().sum();
                    for (s, &w) in sum.iter_mut().zip(&w) {
                        *s += w / z;
                    }
                }
                sum
            })
            .reduce(
                || vec![0f64; n_ref],
                |mut s, s2| {
                    s.iter_mut().zip(&s2).for_each(|(a, b)| *a += b);
                    s
                },
            );
        sum.iter()
            .map(|&s| {
                if s > 0.0 {
                    (s / n_q as f64).ln() as f32
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Runs the matcher on a precomputed difference matrix `[reference × query]`.
    pub fn match_difference(&self, d: ArrayView2<f32>) -> Result<MatchOutput> {
        validate::no_nan("difference matrix", d)?;
        self.match_source(&crate::difference::Precomputed::difference(d))
    }
}

impl Matcher for Hmm {
    fn name(&self) -> String {
        "hmm".into()
    }

    fn params(&self) -> serde_json::Value {
        serde_json::to_value(&self.params).expect("params serialise")
    }

    fn match_traversals(
        &self,
        reference: ArrayView2<f32>,
        query: ArrayView2<f32>,
    ) -> Result<MatchOutput> {
        validate::pair_for(self.params.difference, reference, query)?;
        let src = descriptor_source(self.params.difference, reference, query);
        self.match_source(src.as_ref())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seqslam::SeqSlamParams;
    use ndarray::Array2;

    /// Noise everywhere, zero along `path[j]` (the reference place of query `j`).
    fn with_path(n_ref: usize, path: &[usize]) -> Array2<f32> {
        let mut d = Array2::from_shape_fn((n_ref, path.len()), |(i, j)| {
            1.0 + ((i * 7919 + j * 104729) % 89) as f32 / 89.0
        });
        for (j, &i) in path.iter().enumerate() {
            d[[i, j]] = 0.0;
        }
        d
    }

    /// Deterministic pseudo-random values in `[0, 1)` (a 64-bit LCG).
    fn lcg(seed: u64, n: usize) -> Vec<f32> {
        let mut x = seed;
        (0..n)
            .map(|_| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (x >> 40) as f32 / (1u64 << 24) as f32
            })
            .collect()
    }

    /// Reference for the Viterbi recursion: every state sequence of `d`'s
    /// columns `cols` enumerated, each scored from the model's definition —
    /// `Σ_k d(s_k, k) + Σ_k (ln a_max − ln a(s_k − s_{k−1}))`, with `a(1) = p`,
    /// the other allowed steps sharing `1 − p` (uniform when step 1 is not
    /// allowed or is alone) and other moves impossible. Returns per end state
    /// the smallest cost (`+inf` if no allowed sequence ends there).
    fn brute_force(
        d: &Array2<f32>,
        cols: std::ops::Range<usize>,
        lo: usize,
        hi: usize,
        p: f64,
    ) -> Vec<f64> {
        let n = d.nrows();
        let t = cols.len();
        let k = (hi - lo + 1) as f64;
        let a = |m: usize| -> f64 {
            if m < lo || m > hi {
                0.0
            } else if !(lo..=hi).contains(&1) || k == 1.0 {
                1.0 / k
            } else if m == 1 {
                p
            } else {
                (1.0 - p) / (k - 1.0)
            }
        };
        let a_max = (lo..=hi).map(a).fold(0.0, f64::max);
        let mut best = vec![f64::INFINITY; n];
        let mut s = vec![0usize; t];
        loop {
            let mut cost = 0.0;
            let mut ok = true;
            for j in 0..t {
                cost += d[[s[j], cols.start + j]] as f64;
                if j > 0 {
                    let ok_move = s[j] >= s[j - 1] && a(s[j] - s[j - 1]) > 0.0;
                    if !ok_move {
                        ok = false;
                        break;
                    }
                    cost += a_max.ln() - a(s[j] - s[j - 1]).ln();
                }
            }
            if ok && cost < best[s[t - 1]] {
                best[s[t - 1]] = cost;
            }
            // Next sequence in lexicographic order.
            let mut j = t;
            loop {
                if j == 0 {
                    return best;
                }
                j -= 1;
                s[j] += 1;
                if s[j] < n {
                    break;
                }
                s[j] = 0;
            }
        }
    }

    #[test]
    fn rejects_unbounded_or_impossible_steps_before_work() {
        // usize::MAX steps: the transition table overflowed (or aborted allocating).
        let err = HmmParams::new()
            .max_step(usize::MAX)
            .check()
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(&format!("max_step = {}", usize::MAX)) && err.contains("at most 1048576"),
            "{err}"
        );
        assert!(HmmParams::new().max_step(MAX_STEP).check().is_ok());
        // Every move longer than the reference: no path at all.
        let d = Array2::<f32>::from_elem((12, 20), 1.0);
        let h = HmmParams::new().min_step(12).max_step(14).check().unwrap();
        let err = h.match_difference(d.view()).unwrap_err().to_string();
        assert!(
            err.contains("min_step = 12") && err.contains("(12 places)"),
            "{err}"
        );
        let h = HmmParams::new().r_window(22).check().unwrap();
        let err = h.match_difference(d.view()).unwrap_err().to_string();
        assert!(err.contains("r_window = 22"), "{err}");
    }

    #[test]
    fn viterbi_equals_brute_force_enumeration_of_all_paths() {
        // 7 places × 5 frames: 7^5 = 16,807 sequences per configuration.
        let (n, t) = (7, 5);
        let d = Array2::from_shape_vec((n, t), lcg(7, n * t)).unwrap();
        let owned: Vec<Vec<f32>> = (0..t).map(|j| d.column(j).to_vec()).collect();
        let cols: Vec<&[f32]> = owned.iter().map(Vec::as_slice).collect();
        for (lo, hi, p) in [
            (0, 2, 0.5),
            (0, 2, 1.0 / 3.0),
            (0, 2, 0.9),
            (0, 2, 0.2),
            (0, 2, 1.0),
            (1, 3, 0.6),
            (0, 1, 0.7),
            (2, 3, 0.6),
            (1, 1, 0.5),
        ] {
            let hmm = HmmParams::new()
                .length(t)
                .min_step(lo)
                .max_step(hi)
                .p_advance(p)
                .contrast_enhancement(false)
                .check()
                .unwrap();
            let mut out = vec![0f32; n];
            hmm.viterbi(&cols, &mut Vec::new(), &mut out);
            let want = brute_force(&d, 0..t, lo, hi, p);
            for i in 0..n {
                let ctx = format!("steps {lo}..={hi}, p_advance {p}, end place {i}");
                if want[i].is_infinite() {
                    assert_eq!(out[i], f32::INFINITY, "{ctx}");
                } else {
                    assert!(
                        (out[i] as f64 - want[i]).abs() < 1e-4,
                        "{ctx}: {} vs {}",
                        out[i],
                        want[i]
                    );
                }
            }
        }
    }

    #[test]
    fn scores_and_confidence_follow_their_definitions() {
        // With E = DD (+ ln π_i with the place prior), the enhanced matrix DD and
        // π_i = mean_t softmax_i(−DD(·, t)): score of (i, N) = −(best path cost
        // over E ending at i) + T·min(E); confidence = 1 − (best − T·m)/(second −
        // T·m), second = best path cost outside ±r_window/2 of the best place.
        let (n, nq, t, r_window) = (40, 12, 4, 10);
        let mut d = Array2::from_shape_vec((n, nq), lcg(11, n * nq)).unwrap();
        for j in 0..nq {
            d[[10 + j, j]] *= 0.2; // a weak true path
        }
        // The enhanced matrix, column by column.
        let mut dd = d.clone();
        for j in 0..nq {
            let mut col = vec![0f32; n];
            crate::seqslam::enhance_column(&d.column(j).to_vec(), 5, &mut col);
            dd.column_mut(j).assign(&ndarray::ArrayView1::from(&col));
        }
        // The place prior, straight from its definition.
        let mut prior = vec![0f64; n];
        for j in 0..nq {
            let z: f64 = dd.column(j).iter().map(|&v| (-(v as f64)).exp()).sum();
            for (i, p) in prior.iter_mut().enumerate() {
                *p += (-(dd[[i, j]] as f64)).exp() / z / nq as f64;
            }
        }
        for with_prior in [false, true] {
            let hmm = HmmParams::new()
                .length(t)
                .r_window(r_window)
                .place_prior(with_prior)
                .check()
                .unwrap();
            let out = hmm.match_difference(d.view()).unwrap();
            let mut e = dd.clone();
            if with_prior {
                for ((i, _), v) in e.indexed_iter_mut() {
                    *v += prior[i].ln() as f32;
                }
            }
            let m = e.iter().fold(f32::INFINITY, |m, &v| m.min(v));
            let shift = t as f64 * m as f64;
            for q in t - 1..nq {
                let cost = brute_force(&e, q + 1 - t..q + 1, 0, 2, hmm.params.p_advance);
                for (i, c) in cost.iter().enumerate() {
                    let got = out.scores.scores[[i, q]] as f64;
                    assert!(
                        (got - (shift - c)).abs() < 1e-3,
                        "prior {with_prior}, score ({i}, {q}): {got} vs {}",
                        shift - c
                    );
                }
                let (bi, b) = cost
                    .iter()
                    .enumerate()
                    .fold(
                        (0, f64::INFINITY),
                        |acc, (i, &c)| if c < acc.1 { (i, c) } else { acc },
                    );
                let second = cost
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| i.abs_diff(bi) > r_window / 2)
                    .map(|(_, &c)| c)
                    .fold(f64::INFINITY, f64::min);
                let want = 1.0 - (b - shift) / (second - shift);
                let got = out.matches.best[q].unwrap();
                assert_eq!(got.reference, bi, "prior {with_prior}, query {q}");
                assert!(
                    (got.score as f64 - want).abs() < 1e-4,
                    "prior {with_prior}, confidence at {q}: {} vs {want}",
                    got.score
                );
            }
            for q in 0..t - 1 {
                assert!(out.matches.best[q].is_none());
            }
        }
    }

    /// Place 5 is slightly more alike to every query (0.45) than the true
    /// places are to theirs (0.5, noise 1…2 elsewhere), without contrast
    /// enhancement.
    fn with_hub() -> (Array2<f32>, Vec<usize>) {
        let n_q = 30;
        let path: Vec<usize> = (20..20 + n_q).collect();
        let mut d = with_path(60, &path);
        for j in 0..n_q {
            d[[path[j], j]] = 0.5;
            d[[5, j]] = 0.45;
        }
        (d, path)
    }

    fn best_refs(d: &Array2<f32>, p_advance: f64, prior: bool) -> Vec<usize> {
        let out = HmmParams::new()
            .p_advance(p_advance)
            .place_prior(prior)
            .contrast_enhancement(false)
            .check()
            .unwrap()
            .match_difference(d.view())
            .unwrap();
        out.matches.best[9..]
            .iter()
            .map(|m| m.unwrap().reference)
            .collect()
    }

    #[test]
    fn a_hub_place_captures_a_standing_path_only_with_free_stops() {
        // Equal transitions (the model before issue 16): standing on place 5
        // costs 10 × 0.45 < 10 × 0.5, so it wins every local sequence. With
        // stops less likely than advancing, the moving path wins.
        let (d, path) = with_hub();
        assert!(best_refs(&d, 1.0 / 3.0, false).iter().all(|&r| r == 5));
        for p in [0.5, HmmParams::new().p_advance] {
            assert_eq!(best_refs(&d, p, false), path[9..], "p_advance {p}");
        }
    }

    #[test]
    fn the_place_prior_removes_a_hub_even_with_free_stops() {
        // Place 5's posterior is high in every frame, so its prior is too, and
        // dividing by it takes away the advantage it had in every frame.
        let (d, path) = with_hub();
        assert_eq!(best_refs(&d, 1.0 / 3.0, true), path[9..]);
    }

    #[test]
    fn viterbi_follows_a_stop_and_go_path() {
        // The query stops at place 20 for five frames, then skips ahead two at a time.
        let mut path: Vec<usize> = (10..20).collect();
        path.extend([20; 5]);
        path.extend((22..50).step_by(2));
        path.extend(50..70);
        let d = with_path(90, &path);
        let hmm = HmmParams::new()
            .p_advance(0.5)
            .place_prior(false)
            .contrast_enhancement(false)
            .check()
            .unwrap();
        let out = hmm.match_difference(d.view()).unwrap();
        for (j, &want) in path.iter().enumerate().skip(9) {
            assert_eq!(out.matches.best[j].unwrap().reference, want, "query {j}");
            // The path's cells cost nothing; each stop or skip in the window
            // costs ln(a(1)/a(m)) = ln 2.
            let off_speed = path[j - 9..=j]
                .windows(2)
                .filter(|w| w[1] - w[0] != 1)
                .count();
            let want_score = -(off_speed as f32) * std::f32::consts::LN_2;
            let got = out.scores.scores[[want, j]];
            assert!(
                (got - want_score).abs() < 1e-5,
                "query {j}: {got} vs {want_score}"
            );
        }
        // SeqSLAM's straight lines (0.8…1.2) cannot follow the stop.
        let seq = SeqSlamParams::new()
            .contrast_enhancement(false)
            .check()
            .unwrap()
            .match_difference(d.view())
            .unwrap();
        let stop_end = 14;
        assert!(out.scores.scores[[20, stop_end]] > seq.scores.scores[[20, stop_end]]);
    }

    #[test]
    fn transitions_outside_the_velocity_bounds_are_impossible() {
        // A path that jumps back 5 places cannot be followed.
        let path: Vec<usize> = (20..30).chain(25..35).collect();
        let d = with_path(60, &path);
        let hmm = HmmParams::new()
            .contrast_enhancement(false)
            .check()
            .unwrap();
        let mut prev = Vec::new();
        let mut out = vec![0f32; 60];
        let owned: Vec<Vec<f32>> = (8..18).map(|j| d.column(j).to_vec()).collect();
        let cols: Vec<&[f32]> = owned.iter().map(Vec::as_slice).collect();
        hmm.viterbi(&cols, &mut prev, &mut out);
        assert!(out[path[17]] > 0.0, "the backward jump must cost something");
        assert!(out[path[17]].is_finite());
        // And min_step > 0 makes the first places unreachable at the end of a sequence.
        let hmm = HmmParams::new()
            .min_step(1)
            .max_step(1)
            .contrast_enhancement(false)
            .check()
            .unwrap();
        let o = hmm.match_difference(d.view()).unwrap();
        assert!(o
            .scores
            .scores
            .column(15)
            .iter()
            .take(9)
            .all(|v| *v == f32::NEG_INFINITY));
        assert!(o.scores.scores.column(15)[9].is_finite());
        assert!(o.scores.scores.column(8).iter().all(|v| v.is_nan()));
    }

    #[test]
    fn rejects_inverted_step_range() {
        let e = HmmParams::new()
            .min_step(3)
            .max_step(1)
            .check()
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("min_step = 3") && e.contains("max_step = 1"),
            "{e}"
        );
        assert!(HmmParams::new().length(0).check().is_err());
        for p in [0.0, -0.5, 1.5, f64::NAN] {
            let e = HmmParams::new()
                .p_advance(p)
                .check()
                .unwrap_err()
                .to_string();
            assert!(e.contains("p_advance") && e.contains("(0, 1]"), "{e}");
        }
        assert!(HmmParams::new().p_advance(1.0).check().is_ok());
    }
}
