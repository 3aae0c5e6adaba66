//! One evaluation of several methods on the same ground truth and query set.

use crate::error::{Error, Result};
use crate::ground_truth::{GroundTruth, GroundTruthInfo, Tolerance};
use crate::pr::{check_matches, pr_curve, recall_at_1, Convention, PrCurve};
use crate::queries::{QuerySelection, QuerySet};
use crate::recall::{
    auc_vs_tolerance, check_scores, recall_at_1_vs_tolerance, recall_at_k, SweepPoint,
};
use serde::{Deserialize, Serialize};
use spl_core::{Matches, RunFrames, ScoreMatrix};
use std::sync::Arc;

/// One method's output: a score matrix, best matches, or both.
#[derive(Debug, Clone)]
pub struct MethodInput {
    pub label: String,
    /// `[reference × query]`, needed for recall@K; shared, so that a
    /// caller holding the matrix (the Python package) evaluates it without
    /// a copy.
    pub scores: Option<Arc<ScoreMatrix>>,
    /// Best match per query with confidence: the PR curve's input.
    pub matches: Matches,
    /// The original frame of each reference row and query column, as the
    /// method's `run.json` records it (default: rows are frames).
    pub frames: RunFrames,
}

impl MethodInput {
    /// From a score matrix and/or best matches. Without matches they are the
    /// column arg-max of the scores ([`ScoreMatrix::best_matches`]); a method
    /// with its own confidence (SeqSLAM's ratio) should give its matches.
    pub fn new(label: &str, scores: Option<ScoreMatrix>, matches: Option<Matches>) -> Result<Self> {
        Self::shared(label, scores.map(Arc::new), matches)
    }

    /// [`MethodInput::new`] with a score matrix the caller keeps too.
    pub fn shared(
        label: &str,
        scores: Option<Arc<ScoreMatrix>>,
        matches: Option<Matches>,
    ) -> Result<Self> {
        if label.trim().is_empty() {
            return Err(Error::param("method label", "\"\"", "must not be empty"));
        }
        let matches = match (&scores, matches) {
            (_, Some(m)) => m,
            (Some(s), None) => s.best_matches(),
            (None, None) => {
                return Err(Error::Empty(format!(
                    "{label}: give a score matrix or best matches"
                )))
            }
        };
        Ok(MethodInput {
            label: label.into(),
            scores,
            matches,
            frames: RunFrames::default(),
        })
    }

    /// With the original frames of its rows ([`RunFrames::from_run_json`]).
    pub fn with_frames(mut self, frames: RunFrames) -> Self {
        self.frames = frames;
        self
    }
}

/// A side's frame list with an identity list taken as "rows are frames".
fn side_frames(f: &Option<Vec<usize>>) -> Option<&[usize]> {
    f.as_deref().filter(|f| !spl_core::frames::is_identity(f))
}

/// The frames every method was run on: methods compared on one ground
/// truth must agree on which original frame each row and column is, or the
/// same column would be judged against two different places.
///
/// Errors: two methods that disagree on a side, naming both.
pub fn common_frames(methods: &[MethodInput]) -> Result<RunFrames> {
    let Some(first) = methods.first() else {
        return Err(Error::Empty("no method to evaluate".into()));
    };
    let describe = |f: Option<&[usize]>| match f {
        None => "every row is its own frame".to_string(),
        Some(f) => format!(
            "{} rows for frames 0..={}, {} skipped at extraction",
            f.len(),
            f.last().copied().unwrap_or(0),
            f.last().map_or(0, |&l| l + 1 - f.len())
        ),
    };
    for m in &methods[1..] {
        for (side, a, b) in [
            ("reference", &first.frames.reference, &m.frames.reference),
            ("query", &first.frames.query, &m.frames.query),
        ] {
            let (a, b) = (side_frames(a), side_frames(b));
            if a != b {
                return Err(Error::param(
                    "run.json frames",
                    format!("{} vs {}", first.label, m.label),
                    format!(
                        "{} and {} were run on different {side} frames ({}: {}; {}: {}); \
                         compare methods run on the same descriptor files",
                        first.label,
                        m.label,
                        first.label,
                        describe(a),
                        m.label,
                        describe(b)
                    ),
                ));
            }
        }
    }
    Ok(RunFrames {
        reference: side_frames(&first.frames.reference).map(<[usize]>::to_vec),
        query: side_frames(&first.frames.query).map(<[usize]>::to_vec),
    })
}

/// What to compute besides the headline metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalSettings {
    pub convention: Convention,
    /// K values for recall@K (methods with a score matrix only).
    pub recall_ks: Vec<usize>,
    /// Tolerances reported in the paper-shaped tables (2/10/50 frames).
    pub table_tolerances: Vec<Tolerance>,
    /// AUC against tolerance (the paper: 1…50 frames).
    pub sweep_tolerances: Vec<Tolerance>,
    /// Delta-style recall@1 against tolerance (SPEC §5: 0…49 frames).
    pub delta_tolerances: Vec<Tolerance>,
    /// Where the query jumps, for the frames each method needs to
    /// relocalise (none: the query runs in order).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub jumps: Option<crate::relocalisation::Jumps>,
}

impl EvalSettings {
    /// The paper's settings for `gt`'s unit: tables at 2/10/50 frames, sweep
    /// 1…50, Delta curve 0…49, recall@1/5/10/20 (frames); for metres the
    /// same numbers in metres, tables at the ground truth's tolerance.
    pub fn paper(gt: &GroundTruth) -> Self {
        let (table, sweep, delta) = match gt.tolerance() {
            Tolerance::Frames(_) => (
                [2, 10, 50].map(Tolerance::Frames).to_vec(),
                Tolerance::frames_range(1, 50),
                Tolerance::frames_range(0, 49),
            ),
            Tolerance::Metres(m) => (
                vec![Tolerance::Metres(m)],
                (1..=50).map(|x| Tolerance::Metres(x as f64)).collect(),
                (0..=49).map(|x| Tolerance::Metres(x as f64)).collect(),
            ),
        };
        EvalSettings {
            convention: Convention::SPEC,
            recall_ks: vec![1, 5, 10, 20],
            table_tolerances: table,
            sweep_tolerances: sweep,
            delta_tolerances: delta,
            jumps: None,
        }
    }
}

/// Every metric of one method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodResult {
    pub label: String,
    /// Queries of the whole traversal that the method matched.
    pub matched_in_traversal: usize,
    /// Evaluated queries that the method matched.
    pub matched_in_set: usize,
    /// At the ground truth's tolerance.
    pub auc: f64,
    pub recall_at_100_precision: f64,
    /// Best-match recall@1 (over queries with a true match).
    pub recall_at_1: f64,
    /// From the score matrix; `None` when only best matches were given.
    pub recall_at_k: Option<Vec<(usize, f64)>>,
    pub pr: PrCurve,
    pub table: Vec<SweepPoint>,
    pub sweep: Vec<SweepPoint>,
    pub delta: Vec<(Tolerance, f64)>,
    /// Frames to relocalise after each jump ([`EvalSettings::jumps`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relocalisation: Option<crate::relocalisation::Relocalisation>,
}

/// The result of [`evaluate`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// [`Convention::name`]; also inside each curve.
    pub convention: String,
    pub ground_truth: GroundTruthInfo,
    pub queries: QuerySet,
    /// Queries of the set that have a true match at the ground truth's tolerance.
    pub queries_with_true_match: usize,
    pub settings: EvalSettings,
    pub methods: Vec<MethodResult>,
}

/// Evaluates every method on one query set (chosen by `selection` over all methods).
///
/// The methods must have been run on the same frames ([`common_frames`]) and
/// `gt` built for them; query indices (of `selection` and the result) are
/// columns, and the result's [`QuerySet::frames`] names their frames.
///
/// Errors: no method, a repeated label, shapes that disagree with the ground
/// truth, methods run on different frames, NaN confidences, an empty query
/// set, no positive.
pub fn evaluate(
    methods: &[MethodInput],
    gt: &GroundTruth,
    selection: &QuerySelection,
    settings: &EvalSettings,
) -> Result<Evaluation> {
    if methods.is_empty() {
        return Err(Error::Empty("no method to evaluate".into()));
    }
    for (i, m) in methods.iter().enumerate() {
        if methods[..i].iter().any(|o| o.label == m.label) {
            return Err(Error::param("method label", &m.label, "given twice"));
        }
        check_matches(&m.label, &m.matches, gt)?;
        if let Some(s) = &m.scores {
            check_scores(&m.label, s, gt)?;
        }
    }
    let frames = common_frames(methods)?;
    let g = gt.row_frames();
    if side_frames(&g.reference) != frames.reference.as_deref()
        || side_frames(&g.query) != frames.query.as_deref()
    {
        return Err(Error::param(
            "run.json frames",
            &methods[0].label,
            "the ground truth was built for other frames than the methods were run on; \
             build it with the methods' frames (GroundTruth::frames_of_rows / positions_of_rows)",
        ));
    }
    let pairs: Vec<(&str, &Matches)> = methods
        .iter()
        .map(|m| (m.label.as_str(), &m.matches))
        .collect();
    let queries = QuerySet::select(selection, &pairs, gt.n_query())?
        .with_query_frames(frames.query.as_deref());
    let conv = settings.convention;
    let results = methods
        .iter()
        .map(|m| {
            let l = m.label.as_str();
            let pr = pr_curve(l, &m.matches, gt, &queries, conv)?;
            let recall_at_k = match &m.scores {
                Some(s) => {
                    let ks: Vec<usize> = settings
                        .recall_ks
                        .iter()
                        .copied()
                        .filter(|&k| k <= gt.n_reference())
                        .collect();
                    Some(recall_at_k(l, s, gt, &queries, &ks)?)
                }
                None => None,
            };
            Ok(MethodResult {
                label: m.label.clone(),
                matched_in_traversal: m.matches.best.iter().filter(|b| b.is_some()).count(),
                matched_in_set: queries
                    .indices
                    .iter()
                    .filter(|&&q| m.matches.best[q].is_some())
                    .count(),
                auc: pr.auc(),
                recall_at_100_precision: pr.recall_at_100_precision(),
                recall_at_1: recall_at_1(l, &m.matches, gt, &queries)?,
                recall_at_k,
                table: auc_vs_tolerance(
                    l,
                    &m.matches,
                    gt,
                    &queries,
                    conv,
                    &settings.table_tolerances,
                )?,
                sweep: auc_vs_tolerance(
                    l,
                    &m.matches,
                    gt,
                    &queries,
                    conv,
                    &settings.sweep_tolerances,
                )?,
                delta: recall_at_1_vs_tolerance(
                    l,
                    &m.matches,
                    gt,
                    &queries,
                    &settings.delta_tolerances,
                )?,
                relocalisation: settings
                    .jumps
                    .as_ref()
                    .map(|j| crate::relocalisation::relocalisation(&m.matches, gt, j)),
                pr,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(Evaluation {
        convention: conv.name(),
        ground_truth: gt.info(),
        queries_with_true_match: queries
            .indices
            .iter()
            .filter(|&&q| gt.has_true_match(q))
            .count(),
        queries,
        settings: settings.clone(),
        methods: results,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ground_truth::QueryToReference;
    use ndarray::Array2;

    #[test]
    fn common_set_excludes_the_sequence_methods_warm_up() {
        let n = 20;
        let eye = Array2::from_shape_fn((n, n), |(r, q)| if r == q { 1.0f32 } else { 0.0 });
        let mut seq = eye.clone();
        for q in 0..4 {
            seq.column_mut(q).fill(f32::NAN);
        }
        let gt = GroundTruth::frames(n, n, 2, QueryToReference::Identity).unwrap();
        let methods = [
            MethodInput::new("pairwise", Some(ScoreMatrix::new(eye)), None).unwrap(),
            MethodInput::new("seq", Some(ScoreMatrix::new(seq)), None).unwrap(),
        ];
        let ev = evaluate(
            &methods,
            &gt,
            &QuerySelection::Common,
            &EvalSettings::paper(&gt),
        )
        .unwrap();
        assert_eq!(ev.queries.indices, (4..n).collect::<Vec<_>>());
        for m in &ev.methods {
            assert_eq!(
                (m.auc, m.recall_at_100_precision, m.recall_at_1),
                (1.0, 1.0, 1.0)
            );
            assert_eq!(m.sweep.len(), 50);
            assert_eq!(m.delta.len(), 50);
            assert_eq!(m.recall_at_k.as_ref().unwrap().len(), 4);
        }
        assert_eq!(ev.methods[1].matched_in_traversal, 16);
        assert_eq!(ev.convention, "spec5-exact");
    }

    #[test]
    fn rejects_repeated_labels_and_empty_input() {
        let gt = GroundTruth::frames(2, 2, 0, QueryToReference::Identity).unwrap();
        let s = ScoreMatrix::new(Array2::eye(2));
        let a = MethodInput::new("a", Some(s), None).unwrap();
        let set = EvalSettings::paper(&gt);
        assert!(evaluate(&[], &gt, &QuerySelection::All, &set).is_err());
        let err = evaluate(&[a.clone(), a], &gt, &QuerySelection::All, &set).unwrap_err();
        assert!(err.to_string().contains("given twice"), "{err}");
        assert!(MethodInput::new("x", None, None).is_err());
        assert!(MethodInput::new(" ", Some(ScoreMatrix::new(Array2::eye(2))), None).is_err());
    }

    /// Issue 13 (`spl-extract --skip-bad`): a reference of 10 frames and a
    /// query whose frame 4 was unreadable, so its 9 columns are frames
    /// 0, 1, 2, 3, 5, 6, 7, 8, 9. Each column's best score is on its true
    /// frame's reference row.
    fn skipped_query_frame_4() -> (MethodInput, RunFrames) {
        let qf = vec![0, 1, 2, 3, 5, 6, 7, 8, 9];
        let s = Array2::from_shape_fn((10, 9), |(r, q)| if r == qf[q] { 0.9f32 } else { 0.1 });
        let frames = RunFrames {
            reference: None,
            query: Some(qf),
        };
        let m = MethodInput::new("pairwise", Some(ScoreMatrix::new(s)), None)
            .unwrap()
            .with_frames(frames.clone());
        (m, frames)
    }

    #[test]
    fn a_skipped_query_frame_shifts_no_ground_truth() {
        let (m, frames) = skipped_query_frame_4();
        let gt = GroundTruth::frames_of_rows(10, 9, 0, QueryToReference::Identity, frames).unwrap();
        let ev = evaluate(
            std::slice::from_ref(&m),
            &gt,
            &QuerySelection::All,
            &EvalSettings::paper(&gt),
        )
        .unwrap();
        let r = &ev.methods[0];
        assert_eq!(
            (r.recall_at_1, r.auc, r.recall_at_100_precision),
            (1.0, 1.0, 1.0)
        );
        assert_eq!(r.recall_at_k.as_ref().unwrap()[0], (1, 1.0));
        assert_eq!(ev.queries_with_true_match, 9);
        // The report names the skipped frame and the evaluated frames.
        let sk = ev.ground_truth.skipped_frames.as_ref().unwrap();
        assert_eq!(
            (sk.reference.as_slice(), sk.query.as_slice()),
            (&[][..], &[4][..])
        );
        assert_eq!(
            ev.queries.frames.as_deref(),
            Some(&[0, 1, 2, 3, 5, 6, 7, 8, 9][..])
        );
        assert!(
            ev.queries.summary().ends_with("0..=3, 5..=9"),
            "{}",
            ev.queries.summary()
        );

        // Rows taken as frames (the old behaviour): columns 4..=8 are judged
        // against references 4..=8 and all five are wrong at tolerance 0.
        let plain = MethodInput {
            frames: RunFrames::default(),
            ..m
        };
        let gt0 = GroundTruth::frames(10, 9, 0, QueryToReference::Identity).unwrap();
        let ev0 = evaluate(
            &[plain],
            &gt0,
            &QuerySelection::All,
            &EvalSettings::paper(&gt0),
        )
        .unwrap();
        assert_eq!(ev0.methods[0].recall_at_1, 4.0 / 9.0);
    }

    #[test]
    fn methods_run_on_other_frames_are_an_error_naming_both() {
        let (m, frames) = skipped_query_frame_4();
        let other = MethodInput {
            label: "seqslam".into(),
            frames: RunFrames::default(),
            ..m.clone()
        };
        let err = common_frames(&[m.clone(), other.clone()])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("pairwise and seqslam were run on different query frames")
                && err.contains("9 rows for frames 0..=9, 1 skipped")
                && err.contains("every row is its own frame"),
            "{err}"
        );
        // And evaluate refuses a ground truth built for other frames.
        let gt = GroundTruth::frames_of_rows(10, 9, 0, QueryToReference::Identity, frames).unwrap();
        let set = EvalSettings::paper(&gt);
        assert!(evaluate(&[m.clone(), other], &gt, &QuerySelection::All, &set).is_err());
        let gt0 = GroundTruth::frames(10, 9, 0, QueryToReference::Identity).unwrap();
        let err = evaluate(&[m], &gt0, &QuerySelection::All, &set).unwrap_err();
        assert!(err.to_string().contains("other frames"), "{err}");
    }

    #[test]
    fn rejects_score_matrix_of_other_shape() {
        let gt = GroundTruth::frames(3, 2, 0, QueryToReference::Identity).unwrap();
        let a = MethodInput::new("a", Some(ScoreMatrix::new(Array2::eye(2))), None).unwrap();
        let err = evaluate(&[a], &gt, &QuerySelection::All, &EvalSettings::paper(&gt)).unwrap_err();
        assert!(matches!(err, Error::Shape { .. }), "{err}");
    }
}
