//! Precision-recall curves from single best matches, AUC and recall at 100 % precision.
//!
//! The default [`Convention`] is SPEC §5's: each query contributes its single
//! best match and that match's confidence; a query is accepted when its
//! confidence is ≥ the threshold; precision = TP / (TP + FP); recall =
//! TP / (number of evaluated queries that have a true match); every distinct
//! confidence is a threshold (queries with equal confidence enter together,
//! as one step), and the curve starts at (recall 0, precision 1). AUC is the
//! trapezoid rule over that curve; recall at 100 % precision is the largest
//! recall of a point with no false positive (0 when the most confident
//! threshold already accepts one).
//!
//! Two other published conventions give different numbers and are only used
//! when asked for, by name: VPR_Tutorial samples 100 evenly spaced thresholds
//! (`np.linspace(max, min, 100)`), and VPR-Bench / Delta Descriptors divide
//! recall by the number of *correct best matches* rather than by the queries
//! that have a true match. [`Convention::name`] is written into every output.

use crate::error::{Error, Result};
use crate::ground_truth::GroundTruth;
use crate::queries::QuerySet;
use serde::{Deserialize, Serialize};
use spl_core::Matches;
use std::cmp::Ordering;

/// Which thresholds the PR curve is sampled at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Thresholds {
    /// Every distinct best-match confidence (the exact curve; SPEC §5).
    #[default]
    EveryDistinctScore,
    /// VPR_Tutorial's `np.linspace(max, min, 100)` over the best-match confidences.
    VprTutorialLinspace100,
}

/// What recall is divided by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RecallDenominator {
    /// Evaluated queries that have a true match (SPEC §5, VPR_Tutorial).
    #[default]
    QueriesWithTrueMatch,
    /// Evaluated queries whose best match is correct (VPR-Bench, Delta Descriptors).
    CorrectBestMatches,
}

/// A PR convention: thresholds and recall denominator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Convention {
    pub thresholds: Thresholds,
    pub recall: RecallDenominator,
}

impl Convention {
    /// SPEC §5: every distinct score, recall over queries with a true match.
    pub const SPEC: Convention = Convention {
        thresholds: Thresholds::EveryDistinctScore,
        recall: RecallDenominator::QueriesWithTrueMatch,
    };

    /// The name written into every output: `spec5-exact` for the default,
    /// otherwise `nonstandard(thresholds=…, recall=…)`.
    pub fn name(&self) -> String {
        if *self == Convention::SPEC {
            return "spec5-exact".into();
        }
        let t = match self.thresholds {
            Thresholds::EveryDistinctScore => "every-distinct-score",
            Thresholds::VprTutorialLinspace100 => "vpr-tutorial-linspace-100",
        };
        let r = match self.recall {
            RecallDenominator::QueriesWithTrueMatch => "queries-with-true-match",
            RecallDenominator::CorrectBestMatches => "vpr-bench-delta-correct-best-matches",
        };
        format!("nonstandard(thresholds={t}, recall={r})")
    }
}

/// One point of a PR curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PrPoint {
    /// Accept queries whose confidence ≥ this; `None` for the start point.
    pub threshold: Option<f64>,
    pub tp: usize,
    pub fp: usize,
    pub recall: f64,
    pub precision: f64,
}

/// A PR curve, starting at (recall 0, precision 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PrCurve {
    pub convention: Convention,
    /// Recall's denominator (see [`RecallDenominator`]).
    pub positives: usize,
    pub points: Vec<PrPoint>,
}

impl PrCurve {
    /// Area under the curve by the trapezoid rule over recall.
    pub fn auc(&self) -> f64 {
        self.points
            .windows(2)
            .map(|w| (w[1].recall - w[0].recall) * (w[1].precision + w[0].precision) / 2.0)
            .sum()
    }

    /// Largest recall among points with precision exactly 1 (no false positive).
    pub fn recall_at_100_precision(&self) -> f64 {
        self.points
            .iter()
            .filter(|p| p.fp == 0)
            .map(|p| p.recall)
            .fold(0.0, f64::max)
    }
}

/// Checks a method's matches against the ground truth: length, reference
/// range and NaN confidences (an error naming the query).
pub fn check_matches(label: &str, matches: &Matches, gt: &GroundTruth) -> Result<()> {
    if matches.len() != gt.n_query() {
        return Err(Error::Shape {
            what: format!("{label}: matches"),
            expected: format!("{} queries (the ground truth's)", gt.n_query()),
            got: format!("{} queries", matches.len()),
        });
    }
    for (q, m) in matches.best.iter().enumerate() {
        if let Some(m) = m {
            if m.reference >= gt.n_reference() {
                return Err(Error::ReferenceOutOfRange {
                    method: label.into(),
                    query: q,
                    reference: m.reference,
                    n_reference: gt.n_reference(),
                });
            }
            if m.score.is_nan() {
                return Err(Error::NanScore {
                    method: label.into(),
                    query: q,
                    reference: m.reference,
                });
            }
        }
    }
    Ok(())
}

/// `(confidence, correct)` of every evaluated query that has a best match.
pub(crate) fn scored(matches: &Matches, gt: &GroundTruth, queries: &QuerySet) -> Vec<(f32, bool)> {
    queries
        .indices
        .iter()
        .filter_map(|&q| matches.best[q].map(|m| (m.score, gt.is_correct(q, m.reference))))
        .collect()
}

/// The PR curve of `matches` on `queries` (see the module docs).
///
/// Errors: matches that fail [`check_matches`]; no positive for recall's
/// denominator; VPR_Tutorial thresholds over infinite confidences.
pub fn pr_curve(
    label: &str,
    matches: &Matches,
    gt: &GroundTruth,
    queries: &QuerySet,
    convention: Convention,
) -> Result<PrCurve> {
    check_matches(label, matches, gt)?;
    let items = scored(matches, gt, queries);
    let positives = match convention.recall {
        RecallDenominator::QueriesWithTrueMatch => queries
            .indices
            .iter()
            .filter(|&&q| gt.has_true_match(q))
            .count(),
        RecallDenominator::CorrectBestMatches => items.iter().filter(|i| i.1).count(),
    };
    if positives == 0 {
        return Err(Error::NoPositives {
            n_queries: queries.len(),
            what: match convention.recall {
                RecallDenominator::QueriesWithTrueMatch => {
                    format!("a true match at tolerance {}", gt.tolerance())
                }
                RecallDenominator::CorrectBestMatches => {
                    format!(
                        "a correct best match from {label} at tolerance {}",
                        gt.tolerance()
                    )
                }
            },
        });
    }
    let points = pr_points(items, positives, convention.thresholds)
        .map_err(|reason| Error::param("scores", label, reason))?;
    Ok(PrCurve {
        convention,
        positives,
        points,
    })
}

/// The curve of `(confidence, correct)` items (no NaN) for `positives`.
pub(crate) fn pr_points(
    mut items: Vec<(f32, bool)>,
    positives: usize,
    thresholds: Thresholds,
) -> std::result::Result<Vec<PrPoint>, String> {
    // Descending confidence; `partial_cmp` treats −0 and +0 as one value, as `>=` does.
    items.sort_unstable_by(|a, b| b.0.partial_cmp(&a.0).unwrap_or(Ordering::Equal));
    let point = |threshold: Option<f64>, tp: usize, fp: usize| PrPoint {
        threshold,
        tp,
        fp,
        recall: tp as f64 / positives as f64,
        precision: if tp + fp == 0 {
            1.0
        } else {
            tp as f64 / (tp + fp) as f64
        },
    };
    let mut points = vec![point(None, 0, 0)];
    match thresholds {
        Thresholds::EveryDistinctScore => {
            let (mut tp, mut fp) = (0, 0);
            let mut i = 0;
            while i < items.len() {
                let s = items[i].0;
                while i < items.len() && items[i].0 == s {
                    if items[i].1 {
                        tp += 1;
                    } else {
                        fp += 1;
                    }
                    i += 1;
                }
                points.push(point(Some(s as f64), tp, fp));
            }
        }
        Thresholds::VprTutorialLinspace100 => {
            if items.is_empty() {
                return Ok(points);
            }
            let hi = items[0].0 as f64;
            let lo = items[items.len() - 1].0 as f64;
            if !hi.is_finite() || !lo.is_finite() {
                return Err(format!(
                    "VPR_Tutorial's 100 evenly spaced thresholds need finite confidences (range {lo} … {hi})"
                ));
            }
            // Prefix counts of correct items in descending order.
            let mut tp_prefix = Vec::with_capacity(items.len() + 1);
            tp_prefix.push(0usize);
            for it in &items {
                tp_prefix.push(tp_prefix.last().unwrap() + it.1 as usize);
            }
            for t in linspace(hi, lo, 100) {
                // Items are sorted descending: count those with score ≥ t.
                let n = items.partition_point(|it| it.0 as f64 >= t);
                let tp = tp_prefix[n];
                points.push(point(Some(t), tp, n - tp));
            }
        }
    }
    Ok(points)
}

/// `np.linspace(start, stop, num)` (the last value is `stop` exactly).
pub(crate) fn linspace(start: f64, stop: f64, num: usize) -> Vec<f64> {
    if num == 1 {
        return vec![start];
    }
    let step = (stop - start) / (num - 1) as f64;
    let mut v: Vec<f64> = (0..num).map(|i| start + i as f64 * step).collect();
    v[num - 1] = stop;
    v
}

/// Recall@1 of the best matches: evaluated queries whose best match is
/// correct, over evaluated queries that have a true match.
pub fn recall_at_1(
    label: &str,
    matches: &Matches,
    gt: &GroundTruth,
    queries: &QuerySet,
) -> Result<f64> {
    check_matches(label, matches, gt)?;
    let positives = queries
        .indices
        .iter()
        .filter(|&&q| gt.has_true_match(q))
        .count();
    if positives == 0 {
        return Err(Error::NoPositives {
            n_queries: queries.len(),
            what: format!("a true match at tolerance {}", gt.tolerance()),
        });
    }
    let correct = scored(matches, gt, queries).iter().filter(|i| i.1).count();
    Ok(correct as f64 / positives as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ground_truth::QueryToReference;
    use crate::queries::QuerySelection;
    use spl_core::Match;

    /// Matches from `(reference, score)` per query (`None` = no match).
    fn matches(v: &[Option<(usize, f32)>]) -> Matches {
        Matches {
            best: v
                .iter()
                .map(|x| x.map(|(reference, score)| Match { reference, score }))
                .collect(),
        }
    }

    fn exact(gt_tol: usize, m: &Matches) -> PrCurve {
        let gt = GroundTruth::frames(m.len(), m.len(), gt_tol, QueryToReference::Identity).unwrap();
        let qs = QuerySet::select(&QuerySelection::All, &[("m", m)], m.len()).unwrap();
        pr_curve("m", m, &gt, &qs, Convention::SPEC).unwrap()
    }

    fn rp(c: &PrCurve) -> Vec<(f64, f64)> {
        c.points.iter().map(|p| (p.recall, p.precision)).collect()
    }

    #[test]
    fn perfect_matcher_gives_auc_one_and_full_recall_at_100p() {
        let m = matches(&[
            Some((0, 0.9)),
            Some((1, 0.5)),
            Some((2, 0.7)),
            Some((3, 0.1)),
        ]);
        let c = exact(0, &m);
        assert_eq!(c.auc(), 1.0);
        assert_eq!(c.recall_at_100_precision(), 1.0);
        assert_eq!(c.points.len(), 5, "start + one point per distinct score");
        assert_eq!(c.points[0].threshold, None);
    }

    #[test]
    fn only_error_with_the_highest_score_gives_zero_recall_at_100p() {
        // Query 0 is wrong and the most confident; the rest are correct.
        let m = matches(&[
            Some((3, 0.9)),
            Some((1, 0.5)),
            Some((2, 0.4)),
            Some((3, 0.3)),
        ]);
        let c = exact(0, &m);
        assert_eq!(c.recall_at_100_precision(), 0.0);
        // Four positives. Points: (0,1) → (0,0) → (1/4,1/2) → (2/4,2/3) → (3/4,3/4).
        let want = [
            (0.0, 1.0),
            (0.0, 0.0),
            (0.25, 0.5),
            (0.5, 2.0 / 3.0),
            (0.75, 0.75),
        ];
        assert_eq!(c.points.len(), want.len());
        for (g, w) in rp(&c).iter().zip(want) {
            assert!(
                (g.0 - w.0).abs() < 1e-12 && (g.1 - w.1).abs() < 1e-12,
                "{g:?} vs {w:?}"
            );
        }
        // Trapezoids: 0 (zero width), then (1/4)(0+1/2)/2 + (1/4)(1/2+2/3)/2 + (1/4)(2/3+3/4)/2.
        let want_auc = 0.25 * (0.5 / 2.0 + (0.5 + 2.0 / 3.0) / 2.0 + (2.0 / 3.0 + 0.75) / 2.0);
        assert!((c.auc() - want_auc).abs() < 1e-12);
    }

    #[test]
    fn only_error_with_the_lowest_score_keeps_the_rest_at_100p() {
        let m = matches(&[
            Some((0, 0.9)),
            Some((1, 0.8)),
            Some((2, 0.7)),
            Some((0, 0.1)),
        ]);
        let c = exact(0, &m);
        assert_eq!(c.recall_at_100_precision(), 0.75);
        // (0,1) → (.25,1) → (.5,1) → (.75,1) → (.75,.75): area 0.75.
        assert!((c.auc() - 0.75).abs() < 1e-12);
    }

    #[test]
    fn tied_scores_enter_as_one_step() {
        // A correct and a wrong match share the top score.
        let m = matches(&[Some((0, 0.9)), Some((0, 0.9)), Some((2, 0.5))]);
        let c = exact(0, &m);
        assert_eq!(
            rp(&c),
            vec![(0.0, 1.0), (1.0 / 3.0, 0.5), (2.0 / 3.0, 2.0 / 3.0)]
        );
        assert_eq!(c.recall_at_100_precision(), 0.0);
        assert_eq!(c.points[1].tp + c.points[1].fp, 2);
    }

    #[test]
    fn negative_and_positive_zero_are_one_threshold() {
        let m = matches(&[Some((0, 0.0)), Some((1, -0.0))]);
        let c = exact(0, &m);
        assert_eq!(c.points.len(), 2);
    }

    #[test]
    fn infinite_confidences_are_ordinary_thresholds() {
        let m = matches(&[Some((0, f32::INFINITY)), Some((0, f32::NEG_INFINITY))]);
        let c = exact(0, &m);
        assert_eq!(rp(&c), vec![(0.0, 1.0), (0.5, 1.0), (0.5, 0.5)]);
    }

    #[test]
    fn nan_confidence_is_an_error_naming_the_query() {
        let m = matches(&[Some((0, 0.5)), Some((1, f32::NAN))]);
        let gt = GroundTruth::frames(2, 2, 0, QueryToReference::Identity).unwrap();
        let qs = QuerySet::select(&QuerySelection::All, &[("m", &m)], 2).unwrap();
        let err = pr_curve("SPL", &m, &gt, &qs, Convention::SPEC).unwrap_err();
        assert!(matches!(err, Error::NanScore { query: 1, .. }), "{err}");
        assert!(err.to_string().contains("SPL"));
    }

    #[test]
    fn reference_out_of_range_is_an_error() {
        let m = matches(&[Some((5, 0.5))]);
        let gt = GroundTruth::frames(2, 1, 0, QueryToReference::Identity).unwrap();
        let qs = QuerySet::select(&QuerySelection::All, &[("m", &m)], 1).unwrap();
        assert!(matches!(
            pr_curve("m", &m, &gt, &qs, Convention::SPEC),
            Err(Error::ReferenceOutOfRange { reference: 5, .. })
        ));
    }

    #[test]
    fn unmatched_query_lowers_recall_not_precision() {
        // Explicit set includes query 2, which the method leaves unmatched.
        let m = matches(&[Some((0, 0.9)), Some((1, 0.8)), None]);
        let gt = GroundTruth::frames(3, 3, 0, QueryToReference::Identity).unwrap();
        let qs = QuerySet::select(&QuerySelection::All, &[("m", &m)], 3).unwrap();
        let c = pr_curve("m", &m, &gt, &qs, Convention::SPEC).unwrap();
        assert_eq!(c.positives, 3);
        assert_eq!(c.recall_at_100_precision(), 2.0 / 3.0);
        assert!((c.auc() - 2.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn query_without_ground_truth_is_a_false_positive_and_not_a_positive() {
        // Query 1 has no true reference: its match can only be wrong.
        let m = matches(&[Some((0, 0.5)), Some((1, 0.9)), Some((2, 0.4))]);
        let gt = GroundTruth::frames(
            3,
            3,
            0,
            QueryToReference::Map(vec![vec![0], vec![], vec![2]]),
        )
        .unwrap();
        let qs = QuerySet::select(&QuerySelection::All, &[("m", &m)], 3).unwrap();
        let c = pr_curve("m", &m, &gt, &qs, Convention::SPEC).unwrap();
        assert_eq!(c.positives, 2);
        assert_eq!(
            rp(&c),
            vec![(0.0, 1.0), (0.0, 0.0), (0.5, 0.5), (1.0, 2.0 / 3.0)]
        );
    }

    #[test]
    fn no_positive_is_an_error() {
        let m = matches(&[Some((0, 0.5))]);
        let gt = GroundTruth::frames(1, 1, 0, QueryToReference::Map(vec![vec![]])).unwrap();
        let qs = QuerySet::select(&QuerySelection::All, &[("m", &m)], 1).unwrap();
        assert!(matches!(
            pr_curve("m", &m, &gt, &qs, Convention::SPEC),
            Err(Error::NoPositives { .. })
        ));
    }

    #[test]
    fn no_match_at_all_gives_the_start_point_only() {
        let m = matches(&[None, None]);
        let gt = GroundTruth::frames(2, 2, 0, QueryToReference::Identity).unwrap();
        let qs = QuerySet::select(&QuerySelection::All, &[("m", &m)], 2).unwrap();
        let c = pr_curve("m", &m, &gt, &qs, Convention::SPEC).unwrap();
        assert_eq!(c.points.len(), 1);
        assert_eq!((c.auc(), c.recall_at_100_precision()), (0.0, 0.0));
    }

    #[test]
    fn recall_over_correct_best_matches_reaches_one() {
        let m = matches(&[
            Some((0, 0.9)),
            Some((0, 0.8)),
            Some((2, 0.7)),
            Some((0, 0.6)),
        ]);
        let gt = GroundTruth::frames(4, 4, 0, QueryToReference::Identity).unwrap();
        let qs = QuerySet::select(&QuerySelection::All, &[("m", &m)], 4).unwrap();
        let conv = Convention {
            thresholds: Thresholds::EveryDistinctScore,
            recall: RecallDenominator::CorrectBestMatches,
        };
        let c = pr_curve("m", &m, &gt, &qs, conv).unwrap();
        assert_eq!(c.positives, 2);
        assert_eq!(c.points.last().unwrap().recall, 1.0);
        assert_eq!(c.recall_at_100_precision(), 0.5);
        assert!(conv.name().contains("vpr-bench-delta-correct-best-matches"));
        let spec = pr_curve("m", &m, &gt, &qs, Convention::SPEC).unwrap();
        assert_eq!(spec.points.last().unwrap().recall, 0.5);
    }

    #[test]
    fn linspace_thresholds_match_numpy() {
        assert_eq!(linspace(1.0, 0.0, 5), vec![1.0, 0.75, 0.5, 0.25, 0.0]);
        let v = linspace(0.3, 0.1, 100);
        assert_eq!((v.len(), v[0], v[99]), (100, 0.3, 0.1));
    }

    #[test]
    fn vpr_tutorial_thresholds_sample_one_hundred_points() {
        let m = matches(&[Some((0, 1.0)), Some((0, 0.5)), Some((2, 0.0))]);
        let gt = GroundTruth::frames(3, 3, 0, QueryToReference::Identity).unwrap();
        let qs = QuerySet::select(&QuerySelection::All, &[("m", &m)], 3).unwrap();
        let conv = Convention {
            thresholds: Thresholds::VprTutorialLinspace100,
            recall: RecallDenominator::QueriesWithTrueMatch,
        };
        let c = pr_curve("m", &m, &gt, &qs, conv).unwrap();
        assert_eq!(c.points.len(), 101);
        // Thresholds 1 … 0.5 accept query 0 only (correct); below 0.5 query 1
        // (wrong) too; the last threshold 0 accepts all three.
        let at = |t: f64| c.points.iter().find(|p| p.threshold == Some(t)).unwrap();
        assert_eq!((at(1.0).tp, at(1.0).fp), (1, 0));
        assert_eq!((at(0.0).tp, at(0.0).fp), (2, 1));
        assert_eq!(c.recall_at_100_precision(), 1.0 / 3.0);
        assert!(conv.name().contains("vpr-tutorial-linspace-100"));
        let inf = matches(&[Some((0, f32::INFINITY)), Some((0, 0.5)), Some((2, 0.0))]);
        let err = pr_curve("m", &inf, &gt, &qs, conv).unwrap_err().to_string();
        assert!(err.contains("finite"), "{err}");
    }

    #[test]
    fn recall_at_1_counts_correct_best_matches_over_true_matches() {
        let m = matches(&[Some((0, 0.9)), Some((0, 0.8)), Some((1, 0.7)), None]);
        let gt = GroundTruth::frames(4, 4, 1, QueryToReference::Identity).unwrap();
        let qs = QuerySet::select(&QuerySelection::All, &[("m", &m)], 4).unwrap();
        assert_eq!(recall_at_1("m", &m, &gt, &qs).unwrap(), 0.75);
    }

    #[test]
    fn spec_name_is_stable() {
        assert_eq!(Convention::default().name(), "spec5-exact");
    }
}
