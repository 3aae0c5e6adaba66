//! Recall@K from a score matrix, the Delta-style recall@1 curve, and AUC against tolerance.

use crate::error::{Error, Result};
use crate::ground_truth::{GroundTruth, Tolerance};
use crate::pr::{check_matches, pr_curve, Convention};
use crate::queries::QuerySet;
use serde::{Deserialize, Serialize};
use spl_core::{Matches, ScoreMatrix};

/// Recall@K for several K.
///
/// A query counts for K when one of its K highest-scoring reference places
/// is correct. NaN scores are "not scored": never a candidate. Ties are
/// ranked by reference index, lowest first (the order of
/// [`ScoreMatrix::best_matches`]), so recall@1 agrees with the column
/// arg-max. The denominator is the evaluated queries that have a true match
/// (as VPR_Tutorial's `recallAtK`).
///
/// Errors: a matrix whose shape is not the ground truth's, K = 0 or K larger
/// than the number of reference places, no query with a true match.
pub fn recall_at_k(
    label: &str,
    scores: &ScoreMatrix,
    gt: &GroundTruth,
    queries: &QuerySet,
    ks: &[usize],
) -> Result<Vec<(usize, f64)>> {
    check_scores(label, scores, gt)?;
    let n_ref = scores.n_reference();
    for &k in ks {
        if k == 0 || k > n_ref {
            return Err(Error::param(
                "K",
                k,
                format!("recall@K needs 1 ≤ K ≤ {n_ref} (the number of reference places)"),
            ));
        }
    }
    let s = &scores.scores;
    // Per evaluated query with a true match: its best correct reference (highest
    // score, lowest index among equals), or None when no correct place is scored.
    let targets: Vec<(usize, Option<(usize, f32)>)> = queries
        .indices
        .iter()
        .filter(|&&q| gt.has_true_match(q))
        .map(|&q| {
            let mut best: Option<(usize, f32)> = None;
            let mut consider = |r: usize| {
                let v = s[[r, q]];
                if !v.is_nan() && best.is_none_or(|(_, b)| v > b) {
                    best = Some((r, v));
                }
            };
            // Ranges in order of their start: of equal scores, the lowest row wins.
            match gt.correct_ranges(q) {
                Some(ranges) => ranges.into_iter().flatten().for_each(&mut consider),
                None => (0..n_ref)
                    .filter(|&r| gt.is_correct(q, r))
                    .for_each(&mut consider),
            }
            (q, best)
        })
        .collect();
    if targets.is_empty() {
        return Err(Error::NoPositives {
            n_queries: queries.len(),
            what: format!("a true match at tolerance {}", gt.tolerance()),
        });
    }
    // Rank of each target = places ranked before it, in one pass over the
    // matrix in its memory order: by rows for a row-major matrix (a score
    // file), by columns for a column-major one (the sequence methods').
    let before = |r: usize, v: f32, (c, sc): (usize, f32)| v > sc || (v == sc && r < c);
    let mut rank = vec![0usize; targets.len()];
    if !s.is_standard_layout() && s.t().is_standard_layout() {
        for (i, &(q, t)) in targets.iter().enumerate() {
            if let Some(t) = t {
                rank[i] = s
                    .column(q)
                    .iter()
                    .enumerate()
                    .filter(|&(r, &v)| before(r, v, t))
                    .count();
            }
        }
    } else {
        for (r, row) in s.rows().into_iter().enumerate() {
            for (i, &(q, t)) in targets.iter().enumerate() {
                if let Some(t) = t {
                    rank[i] += usize::from(before(r, row[q], t));
                }
            }
        }
    }
    let n = targets.len() as f64;
    Ok(ks
        .iter()
        .map(|&k| {
            let hits = targets
                .iter()
                .zip(&rank)
                .filter(|((_, t), &rk)| t.is_some() && rk < k)
                .count();
            (k, hits as f64 / n)
        })
        .collect())
}

/// Checks that a score matrix is `[n_reference × n_query]` of the ground truth.
pub fn check_scores(label: &str, scores: &ScoreMatrix, gt: &GroundTruth) -> Result<()> {
    let got = (scores.n_reference(), scores.n_query());
    if got != (gt.n_reference(), gt.n_query()) {
        return Err(Error::Shape {
            what: format!("{label}: score matrix"),
            expected: format!(
                "[{} × {}] (reference × query)",
                gt.n_reference(),
                gt.n_query()
            ),
            got: format!("[{} × {}]", got.0, got.1),
        });
    }
    Ok(())
}

/// Delta Descriptors' curve: for each tolerance, the fraction of evaluated
/// queries whose best match is correct at that tolerance. Every evaluated
/// query is in the denominator (as `getPAt100R` in Delta's `outFuncs.py`);
/// an unmatched query counts as a miss. SPEC §5 uses tolerances 0…49 frames.
pub fn recall_at_1_vs_tolerance(
    label: &str,
    matches: &Matches,
    gt: &GroundTruth,
    queries: &QuerySet,
    tolerances: &[Tolerance],
) -> Result<Vec<(Tolerance, f64)>> {
    check_matches(label, matches, gt)?;
    tolerances
        .iter()
        .map(|&t| {
            gt.with_tolerance(t)?;
            let hits = queries
                .indices
                .iter()
                .filter(|&&q| {
                    matches.best[q].is_some_and(|m| gt.is_correct_within(q, m.reference, t))
                })
                .count();
            Ok((t, hits as f64 / queries.len() as f64))
        })
        .collect()
}

/// One point of an AUC-against-tolerance sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SweepPoint {
    pub tolerance: Tolerance,
    pub auc: f64,
    pub recall_at_100_precision: f64,
    /// Recall's denominator at this tolerance.
    pub positives: usize,
}

/// AUC and recall at 100 % precision at each tolerance (the paper sweeps 1…50 frames).
pub fn auc_vs_tolerance(
    label: &str,
    matches: &Matches,
    gt: &GroundTruth,
    queries: &QuerySet,
    convention: Convention,
    tolerances: &[Tolerance],
) -> Result<Vec<SweepPoint>> {
    tolerances
        .iter()
        .map(|&t| {
            let c = pr_curve(label, matches, &gt.with_tolerance(t)?, queries, convention)?;
            Ok(SweepPoint {
                tolerance: t,
                auc: c.auc(),
                recall_at_100_precision: c.recall_at_100_precision(),
                positives: c.positives,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ground_truth::{Coordinates, QueryToReference};
    use crate::queries::QuerySelection;
    use ndarray::array;

    fn setup(s: ndarray::Array2<f32>, tol: usize) -> (ScoreMatrix, GroundTruth, QuerySet) {
        let sm = ScoreMatrix::new(s);
        let gt = GroundTruth::frames(
            sm.n_reference(),
            sm.n_query(),
            tol,
            QueryToReference::Identity,
        )
        .unwrap();
        let m = sm.best_matches();
        let qs = QuerySet::select(&QuerySelection::All, &[("m", &m)], sm.n_query()).unwrap();
        (sm, gt, qs)
    }

    /// A column-major matrix (how the sequence methods return theirs) is
    /// ranked by columns; the result is the row-major one's, ties included.
    #[test]
    fn recall_at_k_is_the_same_in_either_memory_order() {
        let s = ndarray::Array2::from_shape_fn((40, 30), |(r, q)| {
            // Ties on purpose: few distinct values, some NaN.
            match (r * 7 + q * 3) % 11 {
                0 => f32::NAN,
                v => (v % 4) as f32 + if r == q { 0.5 } else { 0.0 },
            }
        });
        let mut f = ndarray::Array2::<f32>::zeros(ndarray::ShapeBuilder::f((40, 30)));
        f.assign(&s);
        assert!(!f.is_standard_layout());
        let ks = [1, 2, 5, 10];
        let (sm, gt, qs) = setup(s, 1);
        let c = recall_at_k("m", &sm, &gt, &qs, &ks).unwrap();
        let (fm, _, _) = setup(f, 1);
        assert_eq!(recall_at_k("m", &fm, &gt, &qs, &ks).unwrap(), c);
        assert!(c.iter().any(|&(_, r)| r > 0.0 && r < 1.0), "{c:?}");
    }

    #[test]
    fn recall_at_k_counts_correct_place_among_top_k() {
        // Columns are queries. Query 0: correct (row 0) ranked 1st; query 1:
        // correct (row 1) ranked 2nd; query 2: correct (row 2) ranked 3rd.
        let s = array![[0.9f32, 0.8, 0.7], [0.1, 0.5, 0.8], [0.2, 0.1, 0.3]];
        let (sm, gt, qs) = setup(s, 0);
        let r = recall_at_k("m", &sm, &gt, &qs, &[1, 2, 3]).unwrap();
        assert_eq!(r, vec![(1, 1.0 / 3.0), (2, 2.0 / 3.0), (3, 1.0)]);
    }

    #[test]
    fn recall_at_k_ties_rank_lower_reference_first() {
        // Every score ties at 0.5: ties rank the lower reference first.
        let s = array![[0.5f32, 0.5], [0.5, 0.5]];
        let (sm, gt, qs) = setup(s, 0);
        let r = recall_at_k("m", &sm, &gt, &qs, &[1, 2]).unwrap();
        // Query 0's correct place (row 0) wins the tie; query 1's (row 1) loses it.
        assert_eq!(r, vec![(1, 0.5), (2, 1.0)]);
        let m = sm.best_matches();
        assert_eq!(
            m.best[1].unwrap().reference,
            0,
            "recall@1 agrees with the arg-max"
        );
    }

    #[test]
    fn recall_at_k_never_ranks_nan() {
        // Query 0: row 0 is NaN (not scored), row 1 (wrong) 0.1, correct row 0 unscored → miss.
        // Query 1: NaN in row 0 must not outrank the correct row 1.
        let s = array![[f32::NAN, f32::NAN], [0.1, 0.2]];
        let (sm, gt, qs) = setup(s, 0);
        assert_eq!(
            recall_at_k("m", &sm, &gt, &qs, &[1, 2]).unwrap(),
            vec![(1, 0.5), (2, 0.5)]
        );
    }

    #[test]
    fn recall_at_k_rejects_bad_k_and_shapes() {
        let (sm, gt, qs) = setup(array![[1.0f32, 0.0], [0.0, 1.0]], 0);
        assert!(recall_at_k("m", &sm, &gt, &qs, &[0]).is_err());
        let err = recall_at_k("m", &sm, &gt, &qs, &[3])
            .unwrap_err()
            .to_string();
        assert!(err.contains("1 ≤ K ≤ 2"), "{err}");
        let other = ScoreMatrix::new(array![[1.0f32, 0.0, 0.0]]);
        let err = recall_at_k("SPL", &other, &gt, &qs, &[1]).unwrap_err();
        assert!(matches!(err, Error::Shape { .. }) && err.to_string().contains("SPL"));
    }

    #[test]
    fn recall_at_k_with_positions() {
        let sm = ScoreMatrix::new(array![[0.9f32], [0.8], [0.1]]);
        let gt = GroundTruth::positions(
            array![[0.0, 0.0], [10.0, 0.0], [11.0, 0.0]],
            array![[10.5, 0.0]],
            1.0,
            Coordinates::PlanarMetres,
        )
        .unwrap();
        let m = sm.best_matches();
        let qs = QuerySet::select(&QuerySelection::All, &[("m", &m)], 1).unwrap();
        assert_eq!(
            recall_at_k("m", &sm, &gt, &qs, &[1, 2]).unwrap(),
            vec![(1, 0.0), (2, 1.0)]
        );
    }

    #[test]
    fn delta_curve_counts_every_query_in_the_denominator() {
        let m = Matches {
            best: vec![
                Some(spl_core::Match {
                    reference: 0,
                    score: 1.0,
                }),
                Some(spl_core::Match {
                    reference: 3,
                    score: 1.0,
                }),
                None,
                Some(spl_core::Match {
                    reference: 0,
                    score: 1.0,
                }),
            ],
        };
        let gt = GroundTruth::frames(4, 4, 0, QueryToReference::Identity).unwrap();
        let qs = QuerySet::select(&QuerySelection::All, &[("m", &m)], 4).unwrap();
        let c =
            recall_at_1_vs_tolerance("m", &m, &gt, &qs, &Tolerance::frames_range(0, 3)).unwrap();
        let v: Vec<f64> = c.iter().map(|x| x.1).collect();
        // Errors: 0, 2, (none), 3.
        assert_eq!(v, vec![0.25, 0.25, 0.5, 0.75]);
        assert!(recall_at_1_vs_tolerance("m", &m, &gt, &qs, &[Tolerance::Metres(1.0)]).is_err());
    }

    #[test]
    fn sweep_auc_grows_with_tolerance() {
        let s = array![[0.9f32, 0.1, 0.1], [0.1, 0.1, 0.8], [0.1, 0.9, 0.1]];
        let (sm, gt, qs) = setup(s, 0);
        let m = sm.best_matches();
        let sw = auc_vs_tolerance(
            "m",
            &m,
            &gt,
            &qs,
            Convention::SPEC,
            &Tolerance::frames_range(0, 1),
        )
        .unwrap();
        // Tolerance 0: only query 0 correct; tolerance 1: all three.
        assert!(sw[0].auc < sw[1].auc);
        assert_eq!(sw[1].auc, 1.0);
        assert_eq!(sw[1].recall_at_100_precision, 1.0);
    }
}
