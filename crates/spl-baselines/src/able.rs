//! ABLE-M: matching of concatenated sequence descriptors, after Arroyo,
//! Alcantarilla, Bergasa & Romera, "Towards Life-Long Visual Localization using
//! an Efficient Matching of Binary Sequences from Images", ICRA 2015.
//!
//! ABLE's defining idea: the descriptor of place `i` is the *concatenation* of
//! the global binary descriptors of the `d` frames `i − d + 1 … i` (the current
//! frame and the ones before it), and two places are compared by the Hamming
//! distance of their concatenations — one cheap comparison instead of a
//! trajectory search. The Hamming distance of two concatenations is the sum of
//! the per-frame Hamming distances along the diagonal, which is how it is
//! computed here:
//!
//! ```text
//! S(i, j) = Σ_{k=0}^{d−1} H(b(r_{i−k}), b(q_{j−k}))      score = −S
//! ```
//!
//! The paper binarises the image with LDB; here ABLE runs on the shared
//! descriptors (SPEC §4: every method on the same front-end, as the SPL paper's
//! Table IV), binarised by thresholding each value at the mean of its own
//! descriptor ([`AbleDistance::Hamming`], the default). For real-valued matching
//! of the concatenation, [`AbleDistance::L2`] gives `‖concat r − concat q‖` and
//! [`AbleDistance::Cosine`] the cosine distance of the concatenated
//! L2-normalised descriptors (the mean of the per-frame cosine distances).
//!
//! Queries `j < d − 1` have no full sequence: NaN columns. Reference places
//! `i < d − 1` score `−inf`. The match is the best score of each query, with
//! that score (the negative distance) as its confidence.

use crate::difference::{
    descriptor_source, for_each_block, Difference, DifferenceSource, Progress,
};
use crate::validate;
use ndarray::{Array2, ArrayView2, ShapeBuilder};
use serde::{Deserialize, Serialize};
use spl_core::{MatchOutput, Matcher, Result, ScoreMatrix};
use std::ops::Range;

/// How ABLE compares the concatenated sequence descriptors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum AbleDistance {
    /// Hamming distance of descriptors binarised at their own mean (ABLE's binary matching).
    Hamming,
    /// Euclidean distance of the concatenations.
    L2,
    /// Cosine distance of the concatenated, L2-normalised descriptors.
    Cosine,
}

/// ABLE's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AbleParams {
    pub(crate) length: usize,
    pub(crate) distance: AbleDistance,
}

impl Default for AbleParams {
    fn default() -> Self {
        AbleParams {
            length: 10,
            distance: AbleDistance::Hamming,
        }
    }
}

impl AbleParams {
    /// The frames each traversal needs: one concatenated sequence.
    pub fn min_frames(&self) -> crate::MinFrames {
        crate::MinFrames::both("length", self.length, self.length)
    }

    /// The defaults below.
    pub fn new() -> Self {
        Self::default()
    }

    /// Frames concatenated, `d` (≥ 1). Default 10: the sequence length of the
    /// SPL paper's comparisons (SPEC §7, TW 10); the ABLE paper sweeps `d`.
    pub fn length(mut self, d: usize) -> Self {
        self.length = d;
        self
    }

    /// The comparison. Default [`AbleDistance::Hamming`] (ABLE's binary matching).
    pub fn distance(mut self, d: AbleDistance) -> Self {
        self.distance = d;
        self
    }

    /// Validates; the error names the offending value.
    pub fn check(&self) -> Result<Able> {
        if self.length == 0 {
            return Err(validate::param("length", 0, "must be positive"));
        }
        Ok(Able {
            params: self.clone(),
            progress: None,
        })
    }
}

/// Validated ABLE matcher.
#[derive(Debug, Clone)]
pub struct Able {
    params: AbleParams,
    progress: Option<Progress>,
}

/// Per-frame Hamming distances of descriptors binarised at their own mean.
struct Hamming {
    r: Vec<u64>,
    q: Vec<u64>,
    words: usize,
    n_ref: usize,
    n_q: usize,
}

fn binarise(d: ArrayView2<f32>, words: usize) -> Vec<u64> {
    let mut out = vec![0u64; d.nrows() * words];
    for (t, row) in d.outer_iter().enumerate() {
        let mean = row.iter().map(|&v| v as f64).sum::<f64>() / row.len() as f64;
        for (k, &v) in row.iter().enumerate() {
            if v as f64 > mean {
                out[t * words + k / 64] |= 1 << (k % 64);
            }
        }
    }
    out
}

impl Hamming {
    fn new(r: ArrayView2<f32>, q: ArrayView2<f32>) -> Self {
        let words = r.ncols().div_ceil(64);
        Hamming {
            r: binarise(r, words),
            q: binarise(q, words),
            words,
            n_ref: r.nrows(),
            n_q: q.nrows(),
        }
    }
}

impl DifferenceSource for Hamming {
    fn n_reference(&self) -> usize {
        self.n_ref
    }
    fn n_query(&self) -> usize {
        self.n_q
    }
    fn fill_columns(&self, cols: Range<usize>, out: &mut [f32]) {
        let w = self.words;
        for (k, c) in cols.enumerate() {
            let qc = &self.q[c * w..(c + 1) * w];
            for i in 0..self.n_ref {
                let ri = &self.r[i * w..(i + 1) * w];
                let h: u32 = ri.iter().zip(qc).map(|(a, b)| (a ^ b).count_ones()).sum();
                out[k * self.n_ref + i] = h as f32;
            }
        }
    }
}

impl Able {
    /// Reports progress (query columns done) to `p` while matching.
    pub fn with_progress(mut self, p: Progress) -> Self {
        self.progress = Some(p);
        self
    }

    /// Sums per-frame distances along diagonals: `combine` maps the per-frame
    /// distance before summing and the sum afterwards.
    fn run(
        &self,
        src: &dyn DifferenceSource,
        per_frame: fn(f32) -> f32,
        total: impl Fn(f32) -> f32 + Sync,
    ) -> Result<MatchOutput> {
        let d = self.params.length;
        let (n_ref, n_q) = (src.n_reference(), src.n_query());
        self.params.min_frames().check(n_ref, n_q)?;
        let mut out = vec![f32::NAN; n_ref * n_q];
        for_each_block(
            src,
            d - 1,
            0,
            &mut out,
            |qs| qs.end >= d,
            self.progress.as_ref(),
            |qs, band, out_cols| {
                let Some(mut band) = band else { return };
                for v in band.data.iter_mut() {
                    *v = per_frame(*v);
                }
                let len = n_ref + 1 - d;
                let mut acc = vec![0f32; len];
                for j in qs.clone().filter(|&j| j + 1 >= d) {
                    acc.fill(0.0);
                    for k in 0..d {
                        let col = band.col(j - k);
                        for (a, &x) in acc.iter_mut().zip(&col[d - 1 - k..d - 1 - k + len]) {
                            *a += x;
                        }
                    }
                    let o = &mut out_cols[(j - qs.start) * n_ref..(j - qs.start + 1) * n_ref];
                    o[..d - 1].fill(f32::NEG_INFINITY);
                    for (o, &a) in o[d - 1..].iter_mut().zip(&acc) {
                        *o = -total(a);
                    }
                }
            },
        );
        let scores = Array2::from_shape_vec((n_ref, n_q).f(), out).expect("n_ref × n_q values");
        Ok(MatchOutput::from_scores(ScoreMatrix::new(scores)))
    }

    /// ABLE on any per-frame difference source (the distances are summed
    /// along the diagonal as they are).
    pub fn match_source(&self, src: &dyn DifferenceSource) -> Result<MatchOutput> {
        self.run(src, |x| x, |s| s)
    }

    /// ABLE on a precomputed per-frame difference matrix `[reference × query]`.
    pub fn match_difference(&self, m: ArrayView2<f32>) -> Result<MatchOutput> {
        validate::no_nan("difference matrix", m)?;
        self.match_source(&crate::difference::Precomputed::difference(m))
    }
}

impl Matcher for Able {
    fn name(&self) -> String {
        "able".into()
    }

    fn params(&self) -> serde_json::Value {
        serde_json::to_value(&self.params).expect("params serialise")
    }

    fn match_traversals(
        &self,
        reference: ArrayView2<f32>,
        query: ArrayView2<f32>,
    ) -> Result<MatchOutput> {
        match self.params.distance {
            AbleDistance::Cosine => validate::cosine_pair(reference, query)?,
            AbleDistance::Hamming | AbleDistance::L2 => {
                validate::descriptor_pair(reference, query)?
            }
        }
        let d = self.params.length as f32;
        match self.params.distance {
            AbleDistance::Hamming => self.run(&Hamming::new(reference, query), |x| x, |s| s),
            AbleDistance::L2 => {
                let src = descriptor_source(Difference::L2, reference, query);
                self.run(src.as_ref(), |x| x * x, |s| s.max(0.0).sqrt())
            }
            AbleDistance::Cosine => {
                let src = descriptor_source(Difference::Cosine, reference, query);
                self.run(src.as_ref(), |x| x, move |s| s / d)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn hamming_of_concatenation_is_the_diagonal_sum() {
        // Binarised at their means: r = [1100], [0011], [1010]; q = [1100], [0110], [1010].
        let r = array![
            [1.0f32, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 1.0],
            [1.0, 0.0, 1.0, 0.0]
        ];
        let q = array![
            [1.0f32, 1.0, 0.0, 0.0],
            [0.0, 1.0, 1.0, 0.0],
            [1.0, 0.0, 1.0, 0.0]
        ];
        let out = AbleParams::new()
            .length(2)
            .check()
            .unwrap()
            .match_traversals(r.view(), q.view())
            .unwrap();
        let s = &out.scores.scores;
        assert!(s.column(0).iter().all(|v| v.is_nan()));
        assert_eq!(s[[0, 1]], f32::NEG_INFINITY);
        // S(1,1) = H(r1,q1) + H(r0,q0) = 2 + 0; S(2,1) = H(r2,q1) + H(r1,q0) = 2 + 4.
        assert_eq!((s[[1, 1]], s[[2, 1]]), (-2.0, -6.0));
        // S(2,2) = H(r2,q2) + H(r1,q1) = 0 + 2; S(1,2) = H(r1,q2) + H(r0,q1) = 2 + 2.
        assert_eq!((s[[1, 2]], s[[2, 2]]), (-4.0, -2.0));
        assert_eq!(out.matches.best[2].unwrap().reference, 2);
    }

    #[test]
    fn one_corrupted_frame_does_not_break_the_sequence() {
        let x = Array2::from_shape_fn((40, 64), |(i, j)| {
            ((((i + 1) * 2654435761usize) ^ (j * 40503)) >> 5) as f32 % 17.0
        });
        let mut q = x.clone();
        q.row_mut(20).fill(0.0);
        q[[20, 3]] = 1.0;
        let m = AbleParams::new().check().unwrap();
        let out = m.match_traversals(x.view(), q.view()).unwrap();
        for j in 20..29 {
            assert_eq!(out.matches.best[j].unwrap().reference, j, "query {j}");
        }
    }

    #[test]
    fn l2_and_cosine_of_concatenations() {
        let r = array![[1.0f32, 0.0], [0.0, 1.0]];
        let q = array![[1.0f32, 0.0], [1.0, 0.0]];
        let l2 = AbleParams::new()
            .length(2)
            .distance(AbleDistance::L2)
            .check()
            .unwrap();
        let s = l2
            .match_traversals(r.view(), q.view())
            .unwrap()
            .scores
            .scores;
        assert!((s[[1, 1]] + 2f32.sqrt()).abs() < 1e-5);
        let cos = AbleParams::new()
            .length(2)
            .distance(AbleDistance::Cosine)
            .check()
            .unwrap();
        let s = cos
            .match_traversals(r.view(), q.view())
            .unwrap()
            .scores
            .scores;
        assert!((s[[1, 1]] + 0.5).abs() < 1e-6);
    }
}
