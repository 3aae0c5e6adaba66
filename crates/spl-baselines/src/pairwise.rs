//! Single-frame pairwise matching (SPEC §4): the similarity of single
//! descriptors, best reference per query.
//!
//! Scores are the cosine similarity (`r̂·q̂`, in `[−1, 1]`) or the negative
//! Euclidean distance (`−‖r − q‖`), so higher = better for both. They are
//! computed by one matrix product per block of queries, blocks in parallel.

use crate::difference::{block_size, Gemm, Progress};
use crate::validate;
use ndarray::{Array2, ArrayView2, ShapeBuilder};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use spl_core::{MatchOutput, Matcher, Result, ScoreMatrix};

/// The single-frame similarity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Metric {
    /// Cosine similarity of the descriptors.
    Cosine,
    /// Negative Euclidean distance.
    L2,
}

/// Pairwise matching's one parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairwiseParams {
    pub(crate) metric: Metric,
}

impl Default for PairwiseParams {
    fn default() -> Self {
        PairwiseParams {
            metric: Metric::Cosine,
        }
    }
}

impl PairwiseParams {
    /// Cosine similarity (SPEC §4: "cosine (or L2) similarity of single descriptors").
    pub fn new() -> Self {
        Self::default()
    }

    /// The similarity. Default [`Metric::Cosine`] (SPEC §4), the usual choice for
    /// L2-normalised CNN descriptors such as NetVLAD.
    pub fn metric(mut self, m: Metric) -> Self {
        self.metric = m;
        self
    }

    /// Validates (nothing can be invalid here; kept for the common shape).
    pub fn check(&self) -> Result<Pairwise> {
        Ok(Pairwise {
            params: self.clone(),
            progress: None,
        })
    }
}

/// Validated pairwise matcher.
#[derive(Debug, Clone)]
pub struct Pairwise {
    params: PairwiseParams,
    progress: Option<Progress>,
}

impl Pairwise {
    /// Reports progress (query columns done) to `p` while matching.
    pub fn with_progress(mut self, p: Progress) -> Self {
        self.progress = Some(p);
        self
    }

    /// Pairwise matching on a precomputed matrix `[reference × query]`: the
    /// scores are `S` for a similarity matrix and `−D` for a difference matrix.
    pub fn match_matrix(&self, m: ArrayView2<f32>, is_similarity: bool) -> Result<MatchOutput> {
        validate::no_nan("matrix", m)?;
        let s = if is_similarity {
            m.to_owned()
        } else {
            m.mapv(|v| -v)
        };
        Ok(MatchOutput::from_scores(ScoreMatrix::new(s)))
    }
}

/// The cosine similarity matrix `[reference × query]` of a checked
/// descriptor pair: what the path-search matchers (OPR, ISM) search.
pub(crate) fn checked_cosine_similarity(
    reference: ArrayView2<f32>,
    query: ArrayView2<f32>,
) -> Result<Array2<f32>> {
    validate::cosine_pair(reference, query)?;
    Ok(similarity_scores(&Gemm::cosine(reference, query), None))
}

/// Similarity scores of every pair through `gemm`, blocks of queries in parallel.
/// The result is `[reference × query]`, column-major in memory.
pub(crate) fn similarity_scores(gemm: &Gemm, progress: Option<&Progress>) -> Array2<f32> {
    use crate::difference::DifferenceSource;
    let (n_ref, n_q) = (gemm.n_reference(), gemm.n_query());
    let block = block_size(n_q);
    if let Some(p) = progress {
        p.begin(n_q);
    }
    let mut out = vec![0f32; n_ref * n_q];
    out.par_chunks_mut(block * n_ref)
        .enumerate()
        .for_each(|(b, chunk)| {
            let q0 = b * block;
            let q1 = (q0 + block).min(n_q);
            gemm.fill_similarity(q0..q1, chunk);
            if let Some(p) = progress {
                p.add(q1 - q0);
            }
        });
    Array2::from_shape_vec((n_ref, n_q).f(), out).expect("n_ref × n_q values")
}

impl Matcher for Pairwise {
    fn name(&self) -> String {
        match self.params.metric {
            Metric::Cosine => "pairwise-cosine".into(),
            Metric::L2 => "pairwise-l2".into(),
        }
    }

    fn params(&self) -> serde_json::Value {
        serde_json::to_value(&self.params).expect("params serialise")
    }

    fn match_traversals(
        &self,
        reference: ArrayView2<f32>,
        query: ArrayView2<f32>,
    ) -> Result<MatchOutput> {
        let gemm = match self.params.metric {
            Metric::Cosine => {
                validate::cosine_pair(reference, query)?;
                Gemm::cosine(reference, query)
            }
            Metric::L2 => {
                validate::descriptor_pair(reference, query)?;
                Gemm::l2(reference, query)
            }
        };
        let s = similarity_scores(&gemm, self.progress.as_ref());
        Ok(MatchOutput::from_scores(ScoreMatrix::new(s)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn cosine_scores_and_best_match() {
        let r = array![[1.0f32, 0.0], [0.0, 1.0], [1.0, 1.0]];
        let q = array![[0.0f32, 5.0], [2.0, 2.1]];
        let out = PairwiseParams::new()
            .check()
            .unwrap()
            .match_traversals(r.view(), q.view())
            .unwrap();
        let s = &out.scores.scores;
        assert_eq!(s.dim(), (3, 2));
        assert!((s[[1, 0]] - 1.0).abs() < 1e-6 && s[[0, 0]].abs() < 1e-6);
        assert_eq!(out.matches.best[0].unwrap().reference, 1);
        assert_eq!(out.matches.best[1].unwrap().reference, 2);
        // The scores come from matrixmultiply's sgemm, whose kernel is chosen at
        // run time (FMA+AVX2 here and on AVX-512 Intel machines, as this build
        // has no `avx512` feature; plain AVX or SSE2 elsewhere), so they may
        // differ from the naive loop by a few ulps of the products' scale,
        // which is 1 for unit-normalised rows: 1e-6 is about 8 ulps at 1.
        let naive = crate::naive::cosine_similarity(r.view(), q.view());
        for (a, b) in s.iter().zip(naive.iter()) {
            assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        }
    }

    #[test]
    fn l2_scores_are_negative_distances() {
        let r = array![[0.0f32, 0.0], [3.0, 4.0]];
        let q = array![[3.0f32, 4.0]];
        let p = PairwiseParams::new().metric(Metric::L2).check().unwrap();
        let out = p.match_traversals(r.view(), q.view()).unwrap();
        assert!((out.scores.scores[[0, 0]] + 5.0).abs() < 1e-5);
        assert!(out.scores.scores[[1, 0]].abs() < 1e-3);
        assert_eq!(out.matches.best[0].unwrap().reference, 1);
        assert_eq!(p.name(), "pairwise-l2");
    }

    #[test]
    fn rejects_mismatched_dimensions() {
        let r = array![[0.0f32, 0.0]];
        let q = array![[0.0f32, 0.0, 1.0]];
        let err = PairwiseParams::new()
            .check()
            .unwrap()
            .match_traversals(r.view(), q.view())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("[frames, 2]") && err.contains("[1, 3]"),
            "{err}"
        );
    }
}
