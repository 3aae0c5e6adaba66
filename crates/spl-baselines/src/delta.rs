//! Delta Descriptors (Garg, Harwood & Milford, "Delta Descriptors: Change-Based
//! Place Representation for Robust Visual Localization", RA-L 2020;
//! `oravus/DeltaDescriptors`, `src/ops.py`, `opName == "delta"`).
//!
//! Per dimension, the descriptor sequence is convolved with the kernel
//! `[+2/L]·(L/2) ++ [−2/L]·(L/2)` as numpy's `convolve(x, v, "same")` does (it
//! flips the kernel), which gives (SPEC §4)
//!
//! ```text
//! delta[t] = mean(x[t … t+L/2−1]) − mean(x[t−L/2 … t−1])
//! ```
//!
//! with zeros outside the traversal (the means still divide by `L/2`). A row of
//! the result that sums to exactly zero falls back to the raw descriptor (the
//! reference code's "forced fix for zero-sum delta descs"). Reference and query
//! are transformed separately, then matched by cosine similarity (the reference
//! matches by cosine distance `1 − cos`; the order is the same). Every frame is
//! scored, the borders included, as in the reference code.
//!
//! The two window sums are computed directly (not by running sums) in `f64`,
//! so a constant window gives exactly zero; numpy sums the products `±x·2/L` one
//! by one, which for an `L/2` that is not a power of two may leave rounding
//! noise instead of zero and skip the fallback. Matching costs one matrix product
//! `N_r × N_q × dim`, by blocks of queries in parallel; memory is the output
//! plus the two delta matrices.

use crate::difference::{Gemm, Progress};
use crate::pairwise::similarity_scores;
use crate::validate;
use ndarray::{Array2, ArrayView2, Axis};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use spl_core::{MatchOutput, Matcher, Result, ScoreMatrix};

/// Delta Descriptors' parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeltaParams {
    pub(crate) l: usize,
}

impl Default for DeltaParams {
    fn default() -> Self {
        DeltaParams { l: 16 }
    }
}

impl DeltaParams {
    /// The frames each traversal needs: one difference window of `L` frames.
    pub fn min_frames(&self) -> crate::MinFrames {
        crate::MinFrames::both("l", self.l, self.l)
    }

    /// The reference default, `L = 16`.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sequence length `L` in frames; even and positive. Default 16 (SPEC §4).
    /// The command-line default of `oravus/DeltaDescriptors` `src/main.py` is
    /// `--seqLength 64`; pass that explicitly to reproduce its script.
    pub fn l(mut self, l: usize) -> Self {
        self.l = l;
        self
    }

    /// Validates; the error names the offending value.
    pub fn check(&self) -> Result<DeltaDescriptors> {
        validate::even_positive("l", self.l)?;
        Ok(DeltaDescriptors {
            params: self.clone(),
            progress: None,
        })
    }
}

/// Delta descriptors of one traversal `[frames × dim]` (see the module docs).
pub fn delta_descriptors(x: ArrayView2<f32>, l: usize) -> Array2<f32> {
    let (n, dim) = x.dim();
    let half = l / 2;
    let scale = 1.0 / half as f64;
    let x = x.as_standard_layout();
    let xs = x.as_slice().expect("standard layout");
    let row = |m: usize| &xs[m * dim..(m + 1) * dim];
    let mut out = Array2::<f32>::zeros((n, dim));
    out.axis_iter_mut(Axis(0))
        .into_par_iter()
        .enumerate()
        .for_each_init(
            || (vec![0f64; dim], vec![0f64; dim]),
            |(future, past), (t, mut o)| {
                future.fill(0.0);
                past.fill(0.0);
                for m in t..(t + half).min(n) {
                    for (f, &v) in future.iter_mut().zip(row(m)) {
                        *f += v as f64;
                    }
                }
                for m in t.saturating_sub(half)..t {
                    for (p, &v) in past.iter_mut().zip(row(m)) {
                        *p += v as f64;
                    }
                }
                let mut sum = 0f64;
                for (f, p) in future.iter_mut().zip(past.iter()) {
                    *f = (*f - p) * scale;
                    sum += *f;
                }
                let o = o
                    .as_slice_mut()
                    .expect("rows of a standard array are contiguous");
                if sum == 0.0 {
                    o.copy_from_slice(row(t));
                } else {
                    for (o, &d) in o.iter_mut().zip(future.iter()) {
                        *o = d as f32;
                    }
                }
            },
        );
    out
}

/// Validated Delta Descriptors matcher.
#[derive(Debug, Clone)]
pub struct DeltaDescriptors {
    params: DeltaParams,
    progress: Option<Progress>,
}

impl DeltaDescriptors {
    /// Reports progress (query columns done) to `p` while matching.
    pub fn with_progress(mut self, p: Progress) -> Self {
        self.progress = Some(p);
        self
    }

    /// The sequence length `L`.
    pub fn l(&self) -> usize {
        self.params.l
    }
}

impl Matcher for DeltaDescriptors {
    fn name(&self) -> String {
        "delta".into()
    }

    fn params(&self) -> serde_json::Value {
        serde_json::to_value(&self.params).expect("params serialise")
    }

    fn match_traversals(
        &self,
        reference: ArrayView2<f32>,
        query: ArrayView2<f32>,
    ) -> Result<MatchOutput> {
        validate::descriptor_pair(reference, query)?;
        let l = self.params.l;
        self.params
            .min_frames()
            .check(reference.nrows(), query.nrows())?;
        let r = delta_descriptors(reference, l);
        let q = delta_descriptors(query, l);
        // The deltas are what is compared by cosine: a raw row of zeros is a
        // frame like any other, but a delta row of zero norm (a zero-sum delta
        // whose raw row is zero, or one that cancels to subnormal values) has
        // no direction to compare.
        spl_core::matcher::check_row_norms("reference delta descriptors", r.view())?;
        spl_core::matcher::check_row_norms("query delta descriptors", q.view())?;
        let s = similarity_scores(&Gemm::cosine(r.view(), q.view()), self.progress.as_ref());
        Ok(MatchOutput::from_scores(ScoreMatrix::new(s)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn future_half_minus_past_half_with_zero_padding() {
        // One dimension, L = 4: delta[t] = mean(x[t], x[t+1]) − mean(x[t−2], x[t−1]).
        let x = array![[1.0f32], [2.0], [4.0], [8.0], [16.0]];
        let d = delta_descriptors(x.view(), 4);
        let want = [
            (1.0 + 2.0) / 2.0 - 0.0, // past is padding
            (2.0 + 4.0) / 2.0 - (0.0 + 1.0) / 2.0,
            (4.0 + 8.0) / 2.0 - (1.0 + 2.0) / 2.0,
            (8.0 + 16.0) / 2.0 - (2.0 + 4.0) / 2.0,
            (16.0 + 0.0) / 2.0 - (4.0 + 8.0) / 2.0, // future padded
        ];
        for (t, w) in want.iter().enumerate() {
            assert!(
                (d[[t, 0]] - *w as f32).abs() < 1e-6,
                "t = {t}: {}",
                d[[t, 0]]
            );
        }
        let naive = crate::naive::delta_descriptors(x.view(), 4);
        for (a, b) in d.iter().zip(naive.iter()) {
            assert!((*a as f64 - b).abs() < 1e-9);
        }
    }

    #[test]
    fn zero_sum_rows_fall_back_to_the_raw_descriptor() {
        // A constant sequence: interior deltas are exactly zero.
        let x = Array2::from_elem((8, 3), 0.5f32);
        let d = delta_descriptors(x.view(), 4);
        for t in 2..7 {
            assert_eq!(d.row(t), x.row(t), "t = {t}");
        }
        // At the borders the zero padding makes the delta non-zero:
        // d[0] = 0.5 − 0, d[1] = 0.5 − 0.25, d[7] = 0.25 − 0.5.
        let col: Vec<f32> = d.column(0).to_vec();
        assert_eq!(col, vec![0.5, 0.25, 0.5, 0.5, 0.5, 0.5, 0.5, -0.25]);
    }

    #[test]
    fn agrees_with_numpy_transcription_on_random_data() {
        let x = Array2::from_shape_fn((40, 5), |(i, j)| {
            ((i * 31 + j * 17) % 23) as f32 / 7.0 - 1.5
        });
        for l in [2, 4, 10, 16] {
            let d = delta_descriptors(x.view(), l);
            let n = crate::naive::delta_descriptors(x.view(), l);
            for (a, b) in d.iter().zip(n.iter()) {
                assert!((*a as f64 - b).abs() < 1e-5, "L = {l}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn rejects_odd_or_zero_length_and_short_traversals() {
        assert!(DeltaParams::new()
            .l(7)
            .check()
            .unwrap_err()
            .to_string()
            .contains("l = 7"));
        assert!(DeltaParams::new().l(0).check().is_err());
        let m = DeltaParams::new().check().unwrap();
        let r = Array2::<f32>::ones((20, 2));
        let q = Array2::<f32>::ones((10, 2));
        let err = m
            .match_traversals(r.view(), q.view())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("l = 16") && err.contains("query traversal (10 frames)"),
            "{err}"
        );
    }

    #[test]
    fn a_delta_row_of_zero_norm_is_refused_naming_its_side_and_row() {
        let m = DeltaParams::new().l(4).check().unwrap();
        let x = Array2::from_shape_fn((20, 3), |(t, k)| ((t * 3 + k) as f32 * 0.7).sin() + 1.5);
        // Zeros in a raw row are a frame like any other: its delta is not zero.
        let mut zero_frame = x.clone();
        zero_frame.row_mut(9).fill(0.0);
        m.match_traversals(zero_frame.view(), x.view()).unwrap();
        // A still stretch of zero frames: zero deltas fall back to the zero rows.
        let mut still = x.clone();
        for t in 6..14 {
            still.row_mut(t).fill(0.0);
        }
        let err = m
            .match_traversals(x.view(), still.view())
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("query delta descriptors: 5 of 20 row(s) have zero L2 norm")
                && err.contains("first row 8 (rows 8, 9, 10, 11, 12)"),
            "{err}"
        );
        // A step of one unit in the last place at the smallest normal value:
        // the deltas beside it cancel to subnormal values, with a non-zero sum.
        let a = f32::MIN_POSITIVE * 2.0;
        let b = f32::from_bits(a.to_bits() + 1);
        let step = Array2::from_shape_fn((20, 3), |(t, _)| if t < 10 { a } else { b });
        let err = m
            .match_traversals(step.view(), x.view())
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("reference delta descriptors: "), "{err}");
    }

    #[test]
    fn matches_a_shifted_copy() {
        let x = Array2::from_shape_fn((60, 4), |(i, j)| ((i * (j + 3)) as f32 * 0.37).sin());
        let m = DeltaParams::new().l(8).check().unwrap();
        let out = m.match_traversals(x.view(), x.view()).unwrap();
        for j in 4..56 {
            assert_eq!(out.matches.best[j].unwrap().reference, j);
        }
    }
}
