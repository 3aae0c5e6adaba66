//! The trait every place-recognition method implements, and descriptor checks.

use crate::error::{Error, Result};
use crate::scores::{Matches, ScoreMatrix};
use ndarray::{Array2, ArrayView2, Axis};

/// What a method returns for a reference and a query traversal.
#[derive(Debug, Clone)]
pub struct MatchOutput {
    /// `[reference × query]`, higher = better; NaN columns for unscored queries.
    pub scores: ScoreMatrix,
    /// Best match and confidence per query (higher = more confident). For most
    /// methods this is the column arg-max of `scores`; a method with its own
    /// confidence (such as SeqSLAM's ratio test) fills it itself.
    pub matches: Matches,
}

impl MatchOutput {
    /// Output whose matches are the column arg-max of the scores.
    pub fn from_scores(scores: ScoreMatrix) -> Self {
        let matches = scores.best_matches();
        MatchOutput { scores, matches }.mark_unscored()
    }

    /// Applies the output convention for what a method could not score: a
    /// column that holds no finite score (every entry NaN or ±∞) becomes
    /// all NaN, and a match whose confidence is not finite (the arg-max of
    /// such a column, a path node of infinite cost) is dropped, so that no
    /// query is listed as matched with confidence −∞. A method whose own
    /// match has a finite confidence keeps it (OPR's and VPR's path through a
    /// frame of infinite cost, whose accumulated costs are then infinite).
    pub fn mark_unscored(mut self) -> Self {
        for mut col in self.scores.scores.columns_mut() {
            if !col.iter().any(|v| v.is_finite()) {
                col.fill(f32::NAN);
            }
        }
        for m in self.matches.best.iter_mut() {
            if m.is_some_and(|m| !m.score.is_finite()) {
                *m = None;
            }
        }
        self
    }
}

/// A place-recognition method: reference and query descriptors in, scores out.
///
/// Descriptors are `[frames × dim]`, row `t` being frame `t` of its traversal.
pub trait Matcher {
    /// Short method name used in file names and reports (`pairwise-cosine`, `seqslam`, …).
    fn name(&self) -> String;
    /// The method's parameters, recorded in every output's JSON sidecar.
    fn params(&self) -> serde_json::Value;
    /// Scores every query frame against every reference place.
    fn match_traversals(
        &self,
        reference: ArrayView2<f32>,
        query: ArrayView2<f32>,
    ) -> Result<MatchOutput>;
}

/// Checks that a descriptor matrix is non-empty, has `dim` columns (when
/// given) and holds only finite values; the error names `what`.
pub fn check_descriptors(what: &str, d: ArrayView2<f32>, dim: Option<usize>) -> Result<()> {
    if d.nrows() == 0 || d.ncols() == 0 {
        return Err(Error::Shape {
            what: what.into(),
            expected: "at least one frame and one dimension".into(),
            got: format!("{:?}", d.shape()),
        });
    }
    if let Some(dim) = dim {
        if d.ncols() != dim {
            return Err(Error::Shape {
                what: what.into(),
                expected: format!("[frames, {dim}]"),
                got: format!("{:?}", d.shape()),
            });
        }
    }
    for ((row, col), &value) in d.indexed_iter() {
        if !value.is_finite() {
            return Err(Error::NonFinite {
                what: what.into(),
                row,
                col,
                value,
            });
        }
    }
    Ok(())
}

/// The smallest L2 norm a descriptor row may have where a method compares rows
/// by cosine ([`check_row_norms`]): the smallest normal `f32`, about 1.2e-38.
/// Below it every value of the row is zero or subnormal.
pub const MIN_ROW_NORM: f32 = f32::MIN_POSITIVE;

/// The L2 norm of a row, accumulated in `f64` (no overflow or underflow for
/// any finite `f32` values).
fn row_norm<'a>(row: impl IntoIterator<Item = &'a f32>) -> f64 {
    row.into_iter()
        .map(|&x| (x as f64) * (x as f64))
        .sum::<f64>()
        .sqrt()
}

/// Checks that no row of `d` has an L2 norm below [`MIN_ROW_NORM`] (an
/// all-zero descriptor, for which cosine similarity is undefined); the error
/// names `what`, the first such row and how many there are. Meant for methods
/// that compare descriptors by cosine, after [`check_descriptors`].
pub fn check_row_norms(what: &str, d: ArrayView2<f32>) -> Result<()> {
    const LISTED: usize = 8;
    let bad: Vec<usize> = d
        .outer_iter()
        .enumerate()
        .filter(|(_, row)| {
            let n = row_norm(row);
            n.is_nan() || n < MIN_ROW_NORM as f64
        })
        .map(|(t, _)| t)
        .collect();
    let Some(&first) = bad.first() else {
        return Ok(());
    };
    let rows = if bad.len() == 1 {
        String::new()
    } else {
        let shown: Vec<String> = bad.iter().take(LISTED).map(|t| t.to_string()).collect();
        let more = if bad.len() > LISTED { ", …" } else { "" };
        format!(" (rows {}{more})", shown.join(", "))
    };
    Err(Error::ZeroNorm {
        what: what.into(),
        first,
        count: bad.len(),
        total: d.nrows(),
        rows,
        min_norm: MIN_ROW_NORM,
    })
}

/// Returns a copy with every row scaled to unit L2 norm (zero rows stay zero).
///
/// The norm is summed in `f32`, except for a row whose `f32` sum of squares
/// overflows or is so small that subnormal squares would distort it: that row
/// is normalised in `f64`, so that values such as 1e30 or 1e-30 still give a
/// unit row rather than a zero or non-finite one.
pub fn l2_normalize_rows(d: ArrayView2<f32>) -> Array2<f32> {
    let mut out = d.to_owned();
    for mut row in out.axis_iter_mut(Axis(0)) {
        let ss = row.iter().map(|x| x * x).sum::<f32>();
        if ss.is_finite() && ss >= 1e-20 {
            let n = ss.sqrt();
            row.mapv_inplace(|x| x / n);
        } else {
            let n = row_norm(row.iter());
            if n > 0.0 {
                row.mapv_inplace(|x| (x as f64 / n) as f32);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn check_names_the_non_finite_cell() {
        let d = array![[1.0f32, 2.0], [f32::NAN, 0.0]];
        let err = check_descriptors("query.npy", d.view(), None)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("query.npy") && err.contains("row 1") && err.contains("column 0"),
            "{err}"
        );
    }

    #[test]
    fn check_rejects_wrong_dimension() {
        let d = array![[1.0f32, 2.0]];
        assert!(check_descriptors("r", d.view(), Some(3)).is_err());
        assert!(check_descriptors("r", d.view(), Some(2)).is_ok());
    }

    #[test]
    fn zero_and_subnormal_rows_are_named_with_their_count() {
        let mut d = Array2::<f32>::from_elem((12, 3), 0.5);
        for t in [2, 5, 6, 7, 8, 9, 10, 11] {
            d.row_mut(t).fill(0.0);
        }
        d.row_mut(4).fill(1e-44); // subnormal: a norm below MIN_ROW_NORM
        let err = check_row_norms("query descriptors", d.view())
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("query descriptors: 9 of 12 row(s) have zero L2 norm")
                && err.contains("first row 2 (rows 2, 4, 5, 6, 7, 8, 9, 10, …)")
                && err.contains("cosine similarity is undefined"),
            "{err}"
        );
        let one = array![[1.0f32, 0.0], [0.0, 0.0]];
        let err = check_row_norms("reference descriptors", one.view())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("1 of 2 row(s)") && err.contains("first row 1;"),
            "{err}"
        );
        // Tiny but normal values, and huge ones, are fine.
        let ok = array![[1e-30f32, 0.0], [3e38, -3e38], [f32::MIN_POSITIVE, 0.0]];
        check_row_norms("r", ok.view()).unwrap();
    }

    #[test]
    fn normalize_handles_rows_whose_f32_squares_overflow_or_underflow() {
        let d = array![[3e30f32, 4e30], [3e-30, -4e-30], [1e-40, 0.0]];
        let n = l2_normalize_rows(d.view());
        for t in 0..3 {
            let norm = n.row(t).iter().map(|x| x * x).sum::<f32>().sqrt();
            assert!((norm - 1.0).abs() < 1e-6, "row {t}: {:?}", n.row(t));
        }
        assert!((n[[0, 0]] - 0.6).abs() < 1e-6 && (n[[1, 1]] + 0.8).abs() < 1e-6);
    }

    #[test]
    fn unscored_queries_get_nan_columns_and_no_match() {
        let ninf = f32::NEG_INFINITY;
        let s = array![[ninf, 0.5, ninf], [ninf, ninf, f32::NAN]];
        let out = MatchOutput::from_scores(ScoreMatrix::new(s));
        assert!(out.scores.scores.column(0).iter().all(|v| v.is_nan()));
        assert!(out.scores.scores.column(2).iter().all(|v| v.is_nan()));
        assert_eq!(out.scores.scores[[1, 1]], ninf);
        assert_eq!(
            out.matches
                .best
                .iter()
                .map(|m| m.map(|m| m.reference))
                .collect::<Vec<_>>(),
            vec![None, Some(0), None]
        );
        // A method's own match with a non-finite confidence is dropped.
        let own = MatchOutput {
            scores: ScoreMatrix::new(array![[1.0f32], [2.0]]),
            matches: crate::Matches {
                best: vec![Some(crate::Match {
                    reference: 0,
                    score: ninf,
                })],
            },
        }
        .mark_unscored();
        assert_eq!(own.matches.best, vec![None]);
        assert_eq!(own.scores.scores[[1, 0]], 2.0);
    }

    #[test]
    fn normalize_gives_unit_rows_and_keeps_zero_rows() {
        let d = array![[3.0f32, 4.0], [0.0, 0.0]];
        let n = l2_normalize_rows(d.view());
        assert!((n[[0, 0]] - 0.6).abs() < 1e-6 && (n[[0, 1]] - 0.8).abs() < 1e-6);
        assert_eq!(n.row(1).sum(), 0.0);
    }
}
