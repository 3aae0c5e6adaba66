//! Parameter and input checks shared by the matchers; every error names the value.

use crate::difference::Difference;
use ndarray::ArrayView2;
use spl_core::matcher::check_row_norms;
use spl_core::{check_descriptors, Error, Result};

/// An invalid-parameter error naming `name = value`.
pub(crate) fn param(name: &str, value: impl std::fmt::Display, reason: impl Into<String>) -> Error {
    Error::Param {
        name: name.into(),
        value: value.to_string(),
        reason: reason.into(),
    }
}

/// A sequence length that must be even and positive (OpenSeqSLAM's `ds`, Delta's `L`).
pub(crate) fn even_positive(name: &str, v: usize) -> Result<()> {
    if v == 0 {
        return Err(param(name, v, "must be positive"));
    }
    if v % 2 == 1 {
        return Err(param(
            name,
            v,
            "must be even (the window is split in two halves of equal length)",
        ));
    }
    Ok(())
}

/// A number for a message: as Rust writes it, or in exponent form from 1e15
/// on (`1e300`, not three hundred digits).
pub(crate) fn num(v: f64) -> String {
    if v.abs() >= 1e15 {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// A finite floating-point parameter.
pub(crate) fn finite(name: &str, v: f64) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(param(name, v, "must be a finite number"))
    }
}

/// Checks a reference/query descriptor pair: non-empty, finite, same dimension.
pub(crate) fn descriptor_pair(reference: ArrayView2<f32>, query: ArrayView2<f32>) -> Result<()> {
    check_descriptors("reference descriptors", reference, None)?;
    check_descriptors("query descriptors", query, Some(reference.ncols()))
}

/// Checks a descriptor pair for a method that compares rows by cosine (or
/// projects them, as MCN's hashing does): as [`descriptor_pair`], and no row
/// of either side with a zero norm ([`spl_core::matcher::check_row_norms`]).
/// The pixel front-end's images and the SAD and L2 differences have no such
/// restriction: a uniform image is a legitimate frame there.
pub(crate) fn cosine_pair(reference: ArrayView2<f32>, query: ArrayView2<f32>) -> Result<()> {
    descriptor_pair(reference, query)?;
    check_row_norms("reference descriptors", reference)?;
    check_row_norms("query descriptors", query)
}

/// [`descriptor_pair`], or [`cosine_pair`] when `difference` is the cosine distance.
pub(crate) fn pair_for(
    difference: Difference,
    reference: ArrayView2<f32>,
    query: ArrayView2<f32>,
) -> Result<()> {
    match difference {
        Difference::Cosine => cosine_pair(reference, query),
        Difference::Sad | Difference::L2 => descriptor_pair(reference, query),
    }
}

/// Checks that a traversal of `frames` frames holds a sequence of `needed` frames.
pub(crate) fn long_enough(
    name: &str,
    value: usize,
    needed: usize,
    what: &str,
    frames: usize,
) -> Result<()> {
    if frames < needed {
        return Err(param(
            name,
            value,
            format!(
                "a sequence of {needed} frames is longer than the {what} traversal ({frames} frames)"
            ),
        ));
    }
    Ok(())
}

/// Checks that OpenSeqSLAM's ratio test can find a second best among `n_ref`
/// places: an excluded window of ±`r_window`/2 that covers the whole reference
/// would leave none, and every confidence would be 1.
pub(crate) fn ratio_window(r_window: usize, n_ref: usize) -> Result<()> {
    if r_window / 2 >= n_ref.saturating_sub(1) {
        return Err(param(
            "r_window",
            r_window,
            format!(
                "the window of ±{} places excluded around the best match covers the whole \
                 reference traversal ({n_ref} places), so the ratio test never finds a second \
                 best and every confidence would be 1",
                r_window / 2
            ),
        ));
    }
    Ok(())
}

/// Checks that a matrix holds no NaN (infinities are allowed: they mean "impossible").
pub(crate) fn no_nan(what: &str, d: ArrayView2<f32>) -> Result<()> {
    if d.nrows() == 0 || d.ncols() == 0 {
        return Err(Error::Shape {
            what: what.into(),
            expected: "at least one row and one column".into(),
            got: format!("{:?}", d.shape()),
        });
    }
    for ((row, col), &value) in d.indexed_iter() {
        if value.is_nan() {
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

#[cfg(test)]
mod tests {
    use crate::*;
    use ndarray::Array2;
    use spl_core::Matcher;

    /// 40 frames of 16-d descriptors without structure (hashed values in 0.5…1.5).
    fn frames(salt: u64) -> Array2<f32> {
        Array2::from_shape_fn((40, 16), |(t, k)| {
            let x = ((t * 16 + k) as u64 ^ salt).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            0.5 + (x >> 40) as f32 / (1u64 << 24) as f32
        })
    }

    /// Every method that compares descriptors by cosine (or hashes them; the
    /// fusion filter with descriptors only),
    /// with parameters small enough for 40 frames.
    fn cosine_matchers() -> Vec<Box<dyn Matcher>> {
        vec![
            Box::new(PairwiseParams::new().check().unwrap()),
            Box::new(
                SeqSlamParams::new()
                    .difference(Difference::Cosine)
                    .check()
                    .unwrap(),
            ),
            Box::new(
                HmmParams::new()
                    .difference(Difference::Cosine)
                    .check()
                    .unwrap(),
            ),
            Box::new(
                AbleParams::new()
                    .distance(AbleDistance::Cosine)
                    .check()
                    .unwrap(),
            ),
            Box::new(OprParams::new().check().unwrap()),
            Box::new(IsmParams::new().check().unwrap()),
            Box::new(VprParams::new().check().unwrap()),
            Box::new(FusionParams::new().check().unwrap()),
            Box::new(
                McnParams::new()
                    .projection_dim(64)
                    .columns_per_pattern(4)
                    .max_active_columns(8)
                    .check()
                    .unwrap(),
            ),
        ]
    }

    #[test]
    fn every_cosine_matcher_refuses_zero_rows_naming_side_row_and_count() {
        for m in cosine_matchers() {
            let (r, q) = (frames(1), frames(2));
            m.match_traversals(r.view(), q.view())
                .unwrap_or_else(|e| panic!("{}: {e}", m.name()));
            let mut zr = r.clone();
            zr.row_mut(7).fill(0.0);
            zr.row_mut(30).fill(0.0);
            let err = m
                .match_traversals(zr.view(), q.view())
                .unwrap_err()
                .to_string();
            assert!(
                err.starts_with("reference descriptors: 2 of 40 row(s) have zero L2 norm")
                    && err.contains("first row 7 (rows 7, 30)"),
                "{}: {err}",
                m.name()
            );
            let mut zq = q.clone();
            // Near zero: every value subnormal.
            zq.row_mut(39).fill(1e-42);
            let err = m
                .match_traversals(r.view(), zq.view())
                .unwrap_err()
                .to_string();
            assert!(
                err.starts_with("query descriptors: 1 of 40 row(s)")
                    && err.contains("first row 39"),
                "{}: {err}",
                m.name()
            );
        }
    }

    #[test]
    fn differences_that_are_not_cosine_accept_zero_rows() {
        let (mut r, mut q) = (frames(1), frames(2));
        r.row_mut(3).fill(0.0);
        q.row_mut(12).fill(0.0);
        let ms: Vec<Box<dyn Matcher>> = vec![
            Box::new(PairwiseParams::new().metric(Metric::L2).check().unwrap()),
            Box::new(SeqSlamParams::new().check().unwrap()),
            Box::new(HmmParams::new().difference(Difference::L2).check().unwrap()),
            Box::new(AbleParams::new().check().unwrap()),
        ];
        for m in ms {
            let out = m
                .match_traversals(r.view(), q.view())
                .unwrap_or_else(|e| panic!("{}: {e}", m.name()));
            assert!(out.matches.best.iter().any(|b| b.is_some()), "{}", m.name());
        }
    }

    #[test]
    fn huge_descriptor_values_are_compared_as_directions() {
        // Squares of 1e30 overflow f32: before, such rows normalised to zero
        // and every cosine was 0. Scaled copies of the same frames must match
        // as the frames themselves do.
        let r = frames(1);
        let q = frames(2);
        let pairwise = PairwiseParams::new().check().unwrap();
        let plain = pairwise.match_traversals(r.view(), q.view()).unwrap();
        let huge = pairwise
            .match_traversals(r.mapv(|v| v * 1e30).view(), q.mapv(|v| v * 1e-30).view())
            .unwrap();
        for (a, b) in plain.scores.scores.iter().zip(huge.scores.scores.iter()) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
        let places = |o: &spl_core::MatchOutput| -> Vec<Option<usize>> {
            o.matches
                .best
                .iter()
                .map(|m| m.map(|m| m.reference))
                .collect()
        };
        assert_eq!(places(&plain), places(&huge));
    }
}
