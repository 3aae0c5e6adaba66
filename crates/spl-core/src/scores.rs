//! Score matrices and best matches: the common output of every method.
//!
//! A [`ScoreMatrix`] is `[reference places × query frames]`, higher = better.
//! A query column that a method cannot score (for example the first TW−1
//! frames for a sequence method) is all NaN. [`Matches`] holds the single best
//! match per query with its confidence (higher = more confident), or none.
//! The CSV form is `query,reference,score`, with the last two fields empty for
//! a query that has no match.

use crate::atomic::write_atomic;
use crate::error::{Error, Result};
use ndarray::{Array2, ArrayView2};
use std::path::Path;

/// Scores `[reference × query]`, higher = better; NaN marks "not scored".
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreMatrix {
    pub scores: Array2<f32>,
}

/// The best match of one query: reference index and confidence (higher = better).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Match {
    pub reference: usize,
    pub score: f32,
}

/// The best match per query frame, in query order; `None` where a method gives no match.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Matches {
    pub best: Vec<Option<Match>>,
}

impl ScoreMatrix {
    /// Wraps a `[reference × query]` matrix.
    pub fn new(scores: Array2<f32>) -> Self {
        ScoreMatrix { scores }
    }

    /// Number of reference places (rows).
    pub fn n_reference(&self) -> usize {
        self.scores.nrows()
    }

    /// Number of query frames (columns).
    pub fn n_query(&self) -> usize {
        self.scores.ncols()
    }

    /// Best reference per query: the arg-max of each column, skipping NaN;
    /// ties go to the lowest reference index. An all-NaN column gives `None`.
    pub fn best_matches(&self) -> Matches {
        best_per_column(self.scores.view())
    }

    /// Reads a score matrix from `.npy` (`float32` or `float64`, 2-D).
    pub fn read_npy(path: &Path) -> Result<Self> {
        Ok(ScoreMatrix::new(crate::npy::read_f32_2d(path)?))
    }

    /// [`ScoreMatrix::read_npy`] of a file's bytes, `path` naming it in errors.
    pub fn parse_npy(path: &Path, bytes: &[u8]) -> Result<Self> {
        let a = crate::npy::parse_f32(path, bytes)?;
        let got = format!("{:?}", a.shape());
        let a = a.into_dimensionality().map_err(|_| Error::Shape {
            what: path.display().to_string(),
            expected: "2-D [rows, columns]".into(),
            got,
        })?;
        Ok(ScoreMatrix::new(a))
    }

    /// Writes the matrix as `float32` `.npy`, atomically.
    pub fn write_npy(&self, path: &Path) -> Result<()> {
        crate::npy::write_f32(path, &self.scores)
    }
}

/// Arg-max of each column, skipping NaN (ties to the lowest row).
pub fn best_per_column(s: ArrayView2<f32>) -> Matches {
    let best = s
        .columns()
        .into_iter()
        .map(|col| {
            let mut out: Option<Match> = None;
            for (r, &v) in col.iter().enumerate() {
                if v.is_nan() {
                    continue;
                }
                if out.is_none_or(|m| v > m.score) {
                    out = Some(Match {
                        reference: r,
                        score: v,
                    });
                }
            }
            out
        })
        .collect();
    Matches { best }
}

impl Matches {
    /// Number of queries (matched or not).
    pub fn len(&self) -> usize {
        self.best.len()
    }

    /// True when there are no queries at all.
    pub fn is_empty(&self) -> bool {
        self.best.is_empty()
    }

    /// Writes `query,reference,score` rows with a header, atomically.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        write_atomic(path, |w| {
            writeln!(w, "query,reference,score")?;
            for (q, m) in self.best.iter().enumerate() {
                match m {
                    Some(m) => writeln!(w, "{q},{},{}", m.reference, m.score)?,
                    None => writeln!(w, "{q},,")?,
                }
            }
            Ok(())
        })
    }

    /// Reads the CSV that [`Matches::write_csv`] writes. Queries must be
    /// listed in order 0, 1, 2, … with no gaps.
    pub fn read_csv(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Matches::parse_csv(path, &text)
    }

    /// [`Matches::read_csv`] of a file's text, `path` naming it in errors.
    pub fn parse_csv(path: &Path, text: &str) -> Result<Self> {
        let csv_err = |line: usize, reason: String| Error::Csv {
            path: path.to_path_buf(),
            line,
            reason,
        };
        // The line rules of every reader of outside text (`crate::text`): a
        // byte-order mark dropped, `\r\n` or a lone `\r` one line end.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut lines = crate::text::lines(text).into_iter().enumerate();
        match lines.next() {
            Some((_, h)) if h.trim() == "query,reference,score" => {}
            Some((_, h)) => {
                return Err(csv_err(
                    1,
                    format!("expected header query,reference,score, got {h:?}"),
                ))
            }
            None => return Err(csv_err(1, "empty file".into())),
        }
        let mut best = Vec::new();
        for (i, line) in lines {
            let ln = i + 1;
            if line.trim().is_empty() {
                continue;
            }
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            if f.len() != 3 {
                return Err(csv_err(ln, format!("expected 3 fields, got {}", f.len())));
            }
            let q: usize = f[0]
                .parse()
                .map_err(|_| csv_err(ln, format!("bad query index {:?}", f[0])))?;
            if q != best.len() {
                return Err(csv_err(
                    ln,
                    format!("query {q} out of order, expected {}", best.len()),
                ));
            }
            if f[1].is_empty() && f[2].is_empty() {
                best.push(None);
                continue;
            }
            let reference = f[1]
                .parse()
                .map_err(|_| csv_err(ln, format!("bad reference index {:?}", f[1])))?;
            let score: f32 = f[2]
                .parse()
                .map_err(|_| csv_err(ln, format!("bad score {:?}", f[2])))?;
            best.push(Some(Match { reference, score }));
        }
        Ok(Matches { best })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn best_match_skips_nan_and_breaks_ties_low() {
        let s = ScoreMatrix::new(array![
            [f32::NAN, 0.5, f32::NAN],
            [f32::NAN, 0.9, f32::NAN],
            [f32::NAN, 0.9, f32::NAN]
        ]);
        let m = s.best_matches();
        assert_eq!(m.best[0], None);
        assert_eq!(
            m.best[1],
            Some(Match {
                reference: 1,
                score: 0.9
            })
        );
        assert_eq!(m.best[2], None);
    }

    #[test]
    fn csv_round_trip_keeps_missing_matches() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.csv");
        let m = Matches {
            best: vec![
                None,
                Some(Match {
                    reference: 7,
                    score: -0.25,
                }),
            ],
        };
        m.write_csv(&p).unwrap();
        assert_eq!(Matches::read_csv(&p).unwrap(), m);
    }

    #[test]
    fn csv_with_gap_names_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("gap.csv");
        std::fs::write(&p, "query,reference,score\n0,1,0.5\n2,3,0.1\n").unwrap();
        let err = Matches::read_csv(&p).unwrap_err().to_string();
        assert!(
            err.contains("line 3") && err.contains("out of order"),
            "{err}"
        );
    }

    /// A matches file saved by an editor (a byte-order mark, CRLF or lone CR
    /// line ends) reads as the plain one, and errors name the line an editor
    /// shows (issue 29).
    #[test]
    fn csv_with_a_bom_and_other_line_ends_reads_and_names_lines_as_an_editor() {
        let path = Path::new("m.csv");
        let plain = Matches::parse_csv(path, "query,reference,score\n0,1,0.5\n1,,\n").unwrap();
        for text in [
            "\u{feff}query,reference,score\r\n0,1,0.5\r\n1,,\r\n",
            "query,reference,score\r0,1,0.5\r1,,\r",
        ] {
            assert_eq!(Matches::parse_csv(path, text).unwrap(), plain, "{text:?}");
        }
        let err = Matches::parse_csv(path, "query,reference,score\r\n0,1,0.5\r\n2,3,0.1\r\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("line 3") && err.contains("out of order"),
            "{err}"
        );
    }
}
