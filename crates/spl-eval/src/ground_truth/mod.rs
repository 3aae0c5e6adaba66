//! Ground truth: which reference places count as a correct match for a query.
//!
//! Two kinds (SPEC §5):
//! - **frame alignment** — query `j` shows the same place as reference `r*(j)`
//!   (`r*(j) = j` for aligned traversals such as Gardens Point or Nordland,
//!   `j + offset`), or one of a set of places (an explicit table such as a
//!   `query,reference` CSV with several rows per query, or VPR-Bench's
//!   `ground_truth_new.npy`); a predicted reference `r` is correct when
//!   `|r − r*| ≤ tolerance` frames for one of the query's true places `r*`;
//! - **positions** — reference and query positions as `[frames × 2]` arrays
//!   (planar metres, or latitude/longitude in degrees); `r` is correct when it
//!   lies within `tolerance` metres of the query.
//!
//! Rows and frames: a method's score matrix has one row per reference
//! descriptor and one column per query descriptor. When `spl-extract
//! --skip-bad` left unreadable images out, row `r` is not frame `r`; the
//! method's `run.json` then lists each row's original frame
//! ([`spl_core::RunFrames`]), and [`GroundTruth::with_row_frames`] makes every
//! ground truth speak of original frames: reference row `r` is frame `rf(r)`,
//! query column `q` is frame `qf(q)`. Frame alignment compares `rf(r)` with
//! `r*(qf(q))` (a `--query-map` is keyed by original query frames and names
//! original reference frames); positions files have one row per original
//! frame, so row `r` is at `reference[rf(r)]` and column `q` at `query[qf(q)]`.
//! Every public method below takes rows and columns.
//!
//! A query *has a true match* when at least one reference place is correct
//! for it. Queries without one (a mapping entry of `None`, an offset that
//! points past the traversal, a query far from every reference position)
//! stay in the evaluated set: any match accepted for them is a false
//! positive, and they are left out of recall's denominator.

use crate::error::{Error, Result};
use ndarray::Array2;
use serde::{Deserialize, Serialize};
use spl_core::RunFrames;
use std::sync::{Arc, OnceLock};

/// A localisation tolerance, in frames (frame alignment) or metres (positions).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Tolerance {
    /// At most this many frames from the true reference.
    Frames(usize),
    /// At most this many metres from the query position.
    Metres(f64),
}

impl Tolerance {
    /// The tolerance as a number (frames or metres).
    pub fn value(self) -> f64 {
        match self {
            Tolerance::Frames(f) => f as f64,
            Tolerance::Metres(m) => m,
        }
    }

    /// `frames` or `m`.
    pub fn unit(self) -> &'static str {
        match self {
            Tolerance::Frames(_) => "frames",
            Tolerance::Metres(_) => "m",
        }
    }

    /// The frame tolerances `lo..=hi`.
    pub fn frames_range(lo: usize, hi: usize) -> Vec<Tolerance> {
        (lo..=hi).map(Tolerance::Frames).collect()
    }
}

impl std::fmt::Display for Tolerance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Tolerance::Frames(n) => write!(f, "{n} frames"),
            Tolerance::Metres(m) => write!(f, "{m} m"),
        }
    }
}

/// How query frame indices map to reference frame indices.
#[derive(Debug, Clone, PartialEq)]
pub enum QueryToReference {
    /// `r*(j) = j` (aligned traversals).
    Identity,
    /// `r*(j) = j + offset`; a negative result means "no true reference".
    Offset(i64),
    /// The true references of query `j` are `map[j]` (empty: none); a
    /// query past the table's end has none. Each list sorted, deduplicated.
    Map(Vec<Vec<usize>>),
}

/// The coordinate system of position arrays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Coordinates {
    /// Planar coordinates in metres (UTM, a local metric frame): Euclidean distance.
    PlanarMetres,
    /// Column 0 latitude, column 1 longitude, in degrees: haversine distance
    /// on a sphere of radius 6,371,008.8 m (the IUGG mean Earth radius).
    LatLonDegrees,
}

/// Mean Earth radius (IUGG), metres.
const EARTH_RADIUS_M: f64 = 6_371_008.8;

#[derive(Debug)]
enum Alignment {
    Frames {
        n_reference: usize,
        n_query: usize,
        mapping: QueryToReference,
    },
    Positions {
        reference: Array2<f64>,
        query: Array2<f64>,
        coords: Coordinates,
        /// Nearest reference place and its distance, per query (computed once).
        nearest: OnceLock<Vec<(usize, f64)>>,
    },
}

/// Ground truth for one reference/query pair at one tolerance.
///
/// Cheap to clone; [`GroundTruth::with_tolerance`] shares the alignment.
#[derive(Debug, Clone)]
pub struct GroundTruth {
    alignment: Arc<Alignment>,
    /// Original frame of each reference row / query column (`None`: rows are frames).
    frames: Arc<RunFrames>,
    tolerance: Tolerance,
}

/// Original frames that have no row, per side (`spl-extract --skip-bad`).
///
/// Only gaps before a side's last row can be seen from the rows' frames;
/// frames skipped after the last row leave no trace there.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SkippedFrames {
    /// Reference frames without a row, below the last row's frame.
    pub reference: Vec<usize>,
    /// Query frames without a column, below the last column's frame.
    pub query: Vec<usize>,
}

impl SkippedFrames {
    fn of(frames: &RunFrames) -> Option<Self> {
        let gaps = |f: &Option<Vec<usize>>| -> Vec<usize> {
            let Some(f) = f else { return vec![] };
            let mut out = Vec::new();
            let mut next = 0;
            for &x in f {
                out.extend(next..x);
                next = x + 1;
            }
            out
        };
        let s = SkippedFrames {
            reference: gaps(&frames.reference),
            query: gaps(&frames.query),
        };
        (!(s.reference.is_empty() && s.query.is_empty())).then_some(s)
    }

    /// E.g. `reference none, query 1 (frame 4)`.
    pub fn describe(&self) -> String {
        let side = |v: &[usize]| match v.len() {
            0 => "none".to_string(),
            n => {
                let shown: Vec<String> = v.iter().take(20).map(usize::to_string).collect();
                format!(
                    "{n} (frame{} {}{})",
                    if n == 1 { "" } else { "s" },
                    shown.join(", "),
                    if n > 20 { ", …" } else { "" }
                )
            }
        };
        format!(
            "reference {}, query {}",
            side(&self.reference),
            side(&self.query)
        )
    }
}

/// `frames` with an identity list on a side made `None`, after checking each
/// list against its number of rows.
fn normalise_frames(frames: RunFrames, n_reference: usize, n_query: usize) -> Result<RunFrames> {
    let side = |f: Option<Vec<usize>>, rows: usize, what: &str| -> Result<Option<Vec<usize>>> {
        match f {
            None => Ok(None),
            Some(f) => {
                spl_core::frames::check_frames(&f, rows).map_err(|reason| {
                    Error::param(
                        &format!("{what} frames (run.json)"),
                        format!("{} indices", f.len()),
                        reason,
                    )
                })?;
                Ok((!spl_core::frames::is_identity(&f)).then_some(f))
            }
        }
    };
    Ok(RunFrames {
        reference: side(frames.reference, n_reference, "reference")?,
        query: side(frames.query, n_query, "query")?,
    })
}

/// What a report records about the ground truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundTruthInfo {
    /// `frame-alignment` or `positions`.
    pub kind: String,
    /// The tolerance of the headline metrics.
    pub tolerance: Tolerance,
    /// The mapping (identity, offset, table) or the coordinate system.
    pub detail: String,
    /// Reference rows (places a method can name).
    pub n_reference: usize,
    /// Query columns.
    pub n_query: usize,
    /// Frames the inputs left out (`spl-extract --skip-bad`); absent when
    /// every row is its own frame. Ground truth is then by original frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skipped_frames: Option<SkippedFrames>,
}

impl GroundTruth {
    /// Frame-alignment ground truth.
    ///
    /// Errors: zero-sized traversals, or a `Map` whose length is not `n_query`.
    pub fn frames(
        n_reference: usize,
        n_query: usize,
        tolerance: usize,
        mapping: QueryToReference,
    ) -> Result<Self> {
        Self::frames_of_rows(
            n_reference,
            n_query,
            tolerance,
            mapping,
            RunFrames::default(),
        )
    }

    /// Frame-alignment ground truth for inputs whose rows are not all their
    /// frames: `n_reference` rows and `n_query` columns, `frames` the
    /// original frame of each (see the module docs). The mapping speaks of
    /// original frames: a `Map` is then indexed by original query frame
    /// (frames past its end have no true reference) and names original
    /// reference frames.
    ///
    /// Errors: as [`GroundTruth::frames`]; frame lists that do not fit the
    /// rows (not as many, not strictly increasing).
    pub fn frames_of_rows(
        n_reference: usize,
        n_query: usize,
        tolerance: usize,
        mapping: QueryToReference,
        frames: RunFrames,
    ) -> Result<Self> {
        if n_reference == 0 || n_query == 0 {
            return Err(Error::Empty(format!(
                "frame ground truth needs at least one reference and one query frame (got {n_reference} and {n_query})"
            )));
        }
        let frames = normalise_frames(frames, n_reference, n_query)?;
        if let (QueryToReference::Map(m), None) = (&mapping, &frames.query) {
            if m.len() != n_query {
                return Err(Error::Shape {
                    what: "query→reference map".into(),
                    expected: format!("{n_query} entries (one per query)"),
                    got: format!("{} entries", m.len()),
                });
            }
        }
        Ok(GroundTruth {
            alignment: Arc::new(Alignment::Frames {
                n_reference,
                n_query,
                mapping,
            }),
            frames: Arc::new(frames),
            tolerance: Tolerance::Frames(tolerance),
        })
    }

    /// Position ground truth: `reference` `[n_reference × 2]`, `query` `[n_query × 2]`.
    ///
    /// Errors: wrong shapes, empty arrays, non-finite values, latitudes
    /// outside ±90°, or a negative / non-finite tolerance.
    pub fn positions(
        reference: Array2<f64>,
        query: Array2<f64>,
        metres: f64,
        coords: Coordinates,
    ) -> Result<Self> {
        for (what, a) in [
            ("reference positions", &reference),
            ("query positions", &query),
        ] {
            if a.ncols() != 2 {
                return Err(Error::Shape {
                    what: what.into(),
                    expected: "[frames × 2]".into(),
                    got: format!("{:?}", a.shape()),
                });
            }
            if a.nrows() == 0 {
                return Err(Error::Empty(format!("{what}: no rows")));
            }
            if let Some(((r, c), v)) = a.indexed_iter().find(|(_, v)| !v.is_finite()) {
                return Err(Error::param(
                    what,
                    v,
                    format!("non-finite value at row {r}, column {c}"),
                ));
            }
            if coords == Coordinates::LatLonDegrees {
                if let Some((r, v)) = a.column(0).iter().enumerate().find(|(_, v)| v.abs() > 90.0) {
                    return Err(Error::param(
                        what,
                        v,
                        format!("latitude out of range at row {r} (is the file in degrees, latitude first?)"),
                    ));
                }
            }
        }
        check_metres(metres)?;
        Ok(GroundTruth {
            alignment: Arc::new(Alignment::Positions {
                reference,
                query,
                coords,
                nearest: OnceLock::new(),
            }),
            frames: Arc::new(RunFrames::default()),
            tolerance: Tolerance::Metres(metres),
        })
    }

    /// Position ground truth for inputs whose rows are not all their frames:
    /// `reference` and `query` hold one position per *original* frame, and
    /// `frames` names the frame of each reference row / query column (`None`
    /// on a side: the side has one row per position).
    ///
    /// Errors: as [`GroundTruth::positions`]; a frame list that is not
    /// strictly increasing or names a frame past the positions.
    pub fn positions_of_rows(
        reference: Array2<f64>,
        query: Array2<f64>,
        metres: f64,
        coords: Coordinates,
        frames: RunFrames,
    ) -> Result<Self> {
        let (nr, nq) = (reference.nrows(), query.nrows());
        // A list is kept unless it is every position's frame in order: an
        // identity list shorter than the positions (frames skipped after the
        // last row) still says how many rows there are.
        let side = |f: Option<Vec<usize>>, n: usize, what: &str| -> Result<Option<Vec<usize>>> {
            let Some(f) = f else { return Ok(None) };
            spl_core::frames::check_frames(&f, f.len()).map_err(|reason| {
                Error::param(
                    &format!("{what} frames (run.json)"),
                    format!("{} indices", f.len()),
                    reason,
                )
            })?;
            match f.last() {
                None => Err(Error::Empty(format!("{what} frames: no row"))),
                Some(&last) if last >= n => Err(Error::Shape {
                    what: format!("{what} positions"),
                    expected: format!(
                        "one row per original frame, at least {} (the {what}'s last row is frame {last})",
                        last + 1
                    ),
                    got: format!("{n} rows"),
                }),
                Some(_) => Ok((!(f.len() == n && spl_core::frames::is_identity(&f))).then_some(f)),
            }
        };
        let frames = RunFrames {
            reference: side(frames.reference, nr, "reference")?,
            query: side(frames.query, nq, "query")?,
        };
        let mut gt = GroundTruth::positions(reference, query, metres, coords)?;
        gt.frames = Arc::new(frames);
        Ok(gt)
    }

    /// The original frame of each reference row and query column.
    pub fn row_frames(&self) -> &RunFrames {
        &self.frames
    }

    /// Original frame of reference row `r`.
    pub fn reference_frame(&self, r: usize) -> usize {
        self.frames.reference_frame(r)
    }

    /// Original frame of query column `q`.
    pub fn query_frame(&self, q: usize) -> usize {
        self.frames.query_frame(q)
    }

    /// The query columns of original query frames `frames` (an explicit
    /// query set is given in frames). Errors: a frame without a column.
    pub fn query_columns(&self, frames: &[usize]) -> Result<Vec<usize>> {
        frames
            .iter()
            .map(|&f| {
                let col = match &self.frames.query {
                    None => (f < self.n_query()).then_some(f),
                    Some(v) => v.binary_search(&f).ok(),
                };
                col.ok_or_else(|| {
                    Error::param(
                        "query frame",
                        f,
                        match &self.frames.query {
                            Some(v) if v.last().is_some_and(|&l| f < l) => {
                                "has no descriptor row: it was skipped at extraction \
                                 (spl-extract --skip-bad, see run.json \"frames\"); leave it out"
                                    .to_string()
                            }
                            _ => format!(
                                "out of range: the query's last row is frame {}",
                                self.query_frame(self.n_query() - 1)
                            ),
                        },
                    )
                })
            })
            .collect()
    }

    /// Reference rows whose original frames lie in `lo..=hi` (contiguous:
    /// the frames increase with the rows).
    fn rows_with_frames_in(&self, lo: i64, hi: i64) -> std::ops::Range<usize> {
        let n = self.n_reference();
        if hi < lo {
            return 0..0;
        }
        match &self.frames.reference {
            None => {
                let a = lo.clamp(0, n as i64) as usize;
                let b = (hi + 1).clamp(0, n as i64) as usize;
                a..b.max(a)
            }
            Some(f) => {
                let a = f.partition_point(|&x| (x as i64) < lo);
                let b = f.partition_point(|&x| (x as i64) <= hi);
                a..b.max(a)
            }
        }
    }

    /// Number of reference places (rows).
    pub fn n_reference(&self) -> usize {
        if let Some(f) = &self.frames.reference {
            return f.len();
        }
        match &*self.alignment {
            Alignment::Frames { n_reference, .. } => *n_reference,
            Alignment::Positions { reference, .. } => reference.nrows(),
        }
    }

    /// Number of queries (columns).
    pub fn n_query(&self) -> usize {
        if let Some(f) = &self.frames.query {
            return f.len();
        }
        match &*self.alignment {
            Alignment::Frames { n_query, .. } => *n_query,
            Alignment::Positions { query, .. } => query.nrows(),
        }
    }

    /// The tolerance in force.
    pub fn tolerance(&self) -> Tolerance {
        self.tolerance
    }

    /// The same alignment at another tolerance (of the same unit).
    pub fn with_tolerance(&self, tolerance: Tolerance) -> Result<Self> {
        match (&*self.alignment, tolerance) {
            (Alignment::Frames { .. }, Tolerance::Frames(_)) => {}
            (Alignment::Positions { .. }, Tolerance::Metres(m)) => check_metres(m)?,
            (_, t) => {
                return Err(Error::param(
                    "tolerance",
                    t,
                    format!(
                        "this ground truth takes tolerances in {}",
                        self.tolerance.unit()
                    ),
                ))
            }
        }
        Ok(GroundTruth {
            alignment: Arc::clone(&self.alignment),
            frames: Arc::clone(&self.frames),
            tolerance,
        })
    }

    /// Frame alignment: the true reference frames `r*` of column `q` (may
    /// lie outside the traversal), sorted; empty for positions or a query
    /// without one.
    fn expected(&self, q: usize) -> Vec<i64> {
        let q = self.query_frame(q);
        match &*self.alignment {
            Alignment::Frames { mapping, .. } => match mapping {
                QueryToReference::Identity => vec![q as i64],
                QueryToReference::Offset(o) => vec![q as i64 + o],
                QueryToReference::Map(m) => m
                    .get(q)
                    .map(|v| v.iter().map(|&r| r as i64).collect())
                    .unwrap_or_default(),
            },
            Alignment::Positions { .. } => vec![],
        }
    }

    fn nearest(&self) -> Option<&[(usize, f64)]> {
        match &*self.alignment {
            Alignment::Positions {
                reference,
                query,
                coords,
                nearest,
            } => Some(nearest.get_or_init(|| {
                (0..self.n_query())
                    .map(|q| {
                        let qp = query.row(self.query_frame(q));
                        let mut best = (0usize, f64::INFINITY);
                        for r in 0..self.n_reference() {
                            let rp = reference.row(self.reference_frame(r));
                            let d = distance(*coords, [rp[0], rp[1]], [qp[0], qp[1]]);
                            if d < best.1 {
                                best = (r, d);
                            }
                        }
                        best
                    })
                    .collect()
            })),
            Alignment::Frames { .. } => None,
        }
    }

    /// The distance between query column `q` and reference row `r`: frames
    /// (`|rf(r) − r*(qf(q))|`) or metres. `None` where the query has no true
    /// reference.
    pub fn error(&self, q: usize, r: usize) -> Option<f64> {
        let rf = self.reference_frame(r);
        match &*self.alignment {
            Alignment::Frames { .. } => self
                .expected(q)
                .iter()
                .map(|e| (rf as i64 - e).unsigned_abs())
                .min()
                .map(|d| d as f64),
            Alignment::Positions {
                reference,
                query,
                coords,
                ..
            } => {
                let qf = self.query_frame(q);
                Some(distance(
                    *coords,
                    [reference[[rf, 0]], reference[[rf, 1]]],
                    [query[[qf, 0]], query[[qf, 1]]],
                ))
            }
        }
    }

    /// Whether reference `r` is a correct match for query `q` at `tolerance`.
    pub fn is_correct_within(&self, q: usize, r: usize, tolerance: Tolerance) -> bool {
        match (self.error(q, r), tolerance) {
            (Some(e), Tolerance::Frames(t)) => e <= t as f64,
            (Some(e), Tolerance::Metres(m)) => e <= m,
            (None, _) => false,
        }
    }

    /// Whether reference `r` is a correct match for query `q`.
    pub fn is_correct(&self, q: usize, r: usize) -> bool {
        self.is_correct_within(q, r, self.tolerance)
    }

    /// Whether any reference row is correct for query `q`.
    pub fn has_true_match(&self, q: usize) -> bool {
        match self.tolerance {
            Tolerance::Frames(_) => self
                .correct_ranges(q)
                .is_some_and(|rs| rs.iter().any(|r| !r.is_empty())),
            Tolerance::Metres(m) => self.nearest().is_some_and(|n| n[q].1 <= m),
        }
    }

    /// The reference rows correct for query `q`, as contiguous ranges (one
    /// per true place, possibly overlapping) when the ground truth is a
    /// frame alignment (`None` for positions: test each).
    pub(crate) fn correct_ranges(&self, q: usize) -> Option<Vec<std::ops::Range<usize>>> {
        let Tolerance::Frames(t) = self.tolerance else {
            return None;
        };
        Some(
            self.expected(q)
                .into_iter()
                .map(|e| self.rows_with_frames_in(e - t as i64, e + t as i64))
                .collect(),
        )
    }

    /// The reference row that shows query `q`'s place: the row of frame
    /// `r*(qf(q))` when the reference has it (frames; of several true
    /// places, the middle one of those with a row), or the row of the
    /// nearest reference position.
    pub fn true_place(&self, q: usize) -> Option<usize> {
        match self.nearest() {
            Some(n) => Some(n[q].0),
            None => {
                let rows: Vec<usize> = self
                    .expected(q)
                    .into_iter()
                    .map(|e| self.rows_with_frames_in(e, e))
                    .filter(|r| !r.is_empty())
                    .map(|r| r.start)
                    .collect();
                rows.get(rows.len() / 2).copied()
            }
        }
    }

    /// A description for reports.
    pub fn info(&self) -> GroundTruthInfo {
        let (kind, detail) = match &*self.alignment {
            Alignment::Frames { mapping, .. } => (
                "frame-alignment",
                match mapping {
                    QueryToReference::Identity => "query j ↔ reference j".to_string(),
                    QueryToReference::Offset(o) => format!("query j ↔ reference j{o:+}"),
                    QueryToReference::Map(m) => {
                        let mapped = m.iter().filter(|x| !x.is_empty()).count();
                        let refs: usize = m.iter().map(Vec::len).sum();
                        format!(
                            "explicit query→reference table ({mapped} of {} queries with a true reference, {refs} true references in all)",
                            m.len()
                        )
                    }
                },
            ),
            Alignment::Positions { coords, .. } => (
                "positions",
                match coords {
                    Coordinates::PlanarMetres => {
                        "planar positions in metres, Euclidean distance".to_string()
                    }
                    Coordinates::LatLonDegrees => {
                        "latitude/longitude in degrees, haversine distance (R = 6371008.8 m)"
                            .to_string()
                    }
                },
            ),
        };
        GroundTruthInfo {
            kind: kind.into(),
            tolerance: self.tolerance,
            detail,
            n_reference: self.n_reference(),
            n_query: self.n_query(),
            skipped_frames: SkippedFrames::of(&self.frames),
        }
    }
}

fn check_metres(m: f64) -> Result<()> {
    if !(m.is_finite() && m >= 0.0) {
        return Err(Error::param(
            "tolerance",
            format!("{m} m"),
            "must be finite and non-negative",
        ));
    }
    Ok(())
}

fn distance(coords: Coordinates, a: [f64; 2], b: [f64; 2]) -> f64 {
    match coords {
        Coordinates::PlanarMetres => ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt(),
        Coordinates::LatLonDegrees => {
            let (la1, lo1) = (a[0].to_radians(), a[1].to_radians());
            let (la2, lo2) = (b[0].to_radians(), b[1].to_radians());
            let h = ((la2 - la1) / 2.0).sin().powi(2)
                + la1.cos() * la2.cos() * ((lo2 - lo1) / 2.0).sin().powi(2);
            2.0 * EARTH_RADIUS_M * h.sqrt().min(1.0).asin()
        }
    }
}

#[cfg(test)]
mod tests;
