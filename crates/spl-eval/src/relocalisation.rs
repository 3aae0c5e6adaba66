//! Relocalisation after jumps: when a query starts mid-route or is put down
//! elsewhere (a cut query of `spl-perturb --pieces`, a robot carried or back
//! from a tunnel), how many frames a method needs before it matches right
//! again. Counted per jump: the frames from the jump to the first of `run`
//! consecutive query frames whose best match is correct at the ground
//! truth's tolerance, within the piece that jump starts (an unscored frame
//! is not correct).

use crate::error::{Error, Result};
use crate::ground_truth::GroundTruth;
use serde::{Deserialize, Serialize};
use spl_core::Matches;

/// Consecutive correct matches that count as relocalised when none is given.
pub const DEFAULT_RUN: usize = 10;

/// Where a query jumps, for [`relocalisation`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Jumps {
    /// Query columns where a piece starts, increasing; column 0 (the
    /// query's start, mid-route) is always one.
    pub at: Vec<usize>,
    /// Consecutive correct matches that count as relocalised.
    pub run: usize,
}

impl Jumps {
    /// Jumps at `at` (column 0 added), checked against `n_query` columns.
    pub fn new(mut at: Vec<usize>, run: usize, n_query: usize) -> Result<Self> {
        if run == 0 {
            return Err(Error::param(
                "relocalised-after",
                0,
                "must be at least 1 frame",
            ));
        }
        at.push(0);
        at.sort_unstable();
        at.dedup();
        if let Some(&last) = at.last().filter(|&&j| j >= n_query) {
            return Err(Error::param(
                "jumps",
                last,
                format!("is past the query's {n_query} frames"),
            ));
        }
        Ok(Jumps { at, run })
    }
}

/// A method's relocalisation after each jump.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Relocalisation {
    /// Frames from each jump (of [`Jumps::at`]) to the first of `run`
    /// consecutive correct matches; `None`: not within that piece, or the
    /// piece is shorter than `run` frames (counted in `short`).
    pub frames: Vec<Option<usize>>,
    /// Median over the jumps it relocalised after (`None`: none).
    pub median: Option<f64>,
    /// The most frames it took (`None`: it relocalised after no jump).
    pub worst: Option<usize>,
    /// Jumps after which it did not relocalise within a piece of at least
    /// `run` frames.
    pub lost: usize,
    /// Pieces shorter than `run` frames: no method can show `run`
    /// consecutive matches there, so they are neither relocalised nor lost.
    #[serde(default)]
    pub short: usize,
}

/// The relocalisation of one method's `matches` after each of `jumps`.
pub fn relocalisation(matches: &Matches, gt: &GroundTruth, jumps: &Jumps) -> Relocalisation {
    let n = matches.best.len();
    let correct: Vec<bool> = (0..n)
        .map(|q| matches.best[q].is_some_and(|m| gt.is_correct(q, m.reference)))
        .collect();
    let ends: Vec<usize> = jumps.at.iter().skip(1).copied().chain([n]).collect();
    let too_short = |(&start, &end): (&usize, &usize)| end - start < jumps.run;
    let short = jumps.at.iter().zip(&ends).filter(|p| too_short(*p)).count();
    let frames: Vec<Option<usize>> = jumps
        .at
        .iter()
        .zip(ends.iter().copied())
        .map(|(&start, end)| {
            let mut streak = 0;
            for q in start..end {
                streak = if correct[q] { streak + 1 } else { 0 };
                if streak == jumps.run {
                    return Some(q + 1 - jumps.run - start);
                }
            }
            None
        })
        .collect();
    let mut found: Vec<usize> = frames.iter().flatten().copied().collect();
    found.sort_unstable();
    let median = match found.len() {
        0 => None,
        k if k % 2 == 1 => Some(found[k / 2] as f64),
        k => Some((found[k / 2 - 1] + found[k / 2]) as f64 / 2.0),
    };
    Relocalisation {
        lost: frames.iter().filter(|f| f.is_none()).count() - short,
        short,
        worst: found.last().copied(),
        median,
        frames,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ground_truth::QueryToReference;
    use spl_core::Match;

    /// Aligned frames ±1: query q's true reference is q.
    fn gt(n: usize) -> GroundTruth {
        GroundTruth::frames(n, n, 1, QueryToReference::Identity).unwrap()
    }

    fn matches(refs: &[Option<usize>]) -> Matches {
        Matches {
            best: refs
                .iter()
                .map(|r| {
                    r.map(|reference| Match {
                        reference,
                        score: 1.0,
                    })
                })
                .collect(),
        }
    }

    #[test]
    fn frames_to_the_first_run_of_correct_matches_after_each_jump() {
        // 0..6 a piece, 6..12 another. Right from 2 on in the first (the
        // run of 3 starts at 2); in the second right only at 6 and 8..10:
        // the run of 3 starts at 8, two frames after its jump.
        let m = matches(&[
            Some(5),
            None,
            Some(2),
            Some(3),
            Some(4),
            Some(5),
            Some(6),
            Some(0),
            Some(8),
            Some(9),
            Some(10),
            Some(0),
        ]);
        let j = Jumps::new(vec![6], 3, 12).unwrap();
        assert_eq!(j.at, vec![0, 6]);
        let r = relocalisation(&m, &gt(12), &j);
        assert_eq!(r.frames, vec![Some(2), Some(2)]);
        assert_eq!((r.median, r.worst, r.lost), (Some(2.0), Some(2), 0));
    }

    #[test]
    fn a_method_lost_for_a_whole_piece_is_counted_lost_not_late() {
        // Correct in the second piece only, and a run may not cross a jump.
        let m = matches(&[Some(9), Some(1), Some(2), Some(3), Some(4), Some(5)]);
        let j = Jumps::new(vec![3], 3, 6).unwrap();
        let r = relocalisation(&m, &gt(6), &j);
        assert_eq!(r.frames, vec![None, Some(0)]);
        assert_eq!((r.median, r.worst, r.lost), (Some(0.0), Some(0), 1));
        let never = relocalisation(&matches(&[None; 6]), &gt(6), &j);
        assert_eq!((never.median, never.worst, never.lost), (None, None, 2));
    }

    /// A piece shorter than the run cannot show it: not lost, counted short.
    #[test]
    fn a_piece_shorter_than_the_run_is_short_not_lost() {
        // Pieces 0..5, 5..7 (two frames), 7..12; every match right.
        let m = matches(&(0..12).map(Some).collect::<Vec<_>>());
        let j = Jumps::new(vec![5, 7], 3, 12).unwrap();
        let r = relocalisation(&m, &gt(12), &j);
        assert_eq!(r.frames, vec![Some(0), None, Some(0)]);
        assert_eq!((r.lost, r.short, r.worst), (0, 1, Some(0)));
        let never = relocalisation(&matches(&[None; 12]), &gt(12), &j);
        assert_eq!((never.lost, never.short), (2, 1));
    }

    #[test]
    fn jumps_past_the_query_or_a_zero_run_are_refused_by_name() {
        let e = Jumps::new(vec![3, 9], 10, 8).unwrap_err().to_string();
        assert!(
            e.contains("jumps") && e.contains('9') && e.contains("8 frames"),
            "{e}"
        );
        let e = Jumps::new(vec![], 0, 8).unwrap_err().to_string();
        assert!(e.contains("relocalised-after"), "{e}");
    }
}
