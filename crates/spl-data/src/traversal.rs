//! A traversal: one pass along a route, as an ordered list of frames with
//! optional positions, and the record of every repair made while loading it.

use crate::error::{Error, Result};
use crate::geo::{self, LocalProjection};
use ndarray::{Array2, Axis};
use serde::Serialize;
use std::fmt;
use std::path::PathBuf;

/// What the two columns of a [`Positions`] matrix mean.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PositionUnit {
    /// Column 0 = latitude, column 1 = longitude, decimal degrees (WGS84).
    Degrees,
    /// Column 0 = easting `x`, column 1 = northing `y`, metres in a local
    /// projection (see [`crate::geo`]).
    Metres,
    /// Dimensionless positions with no geographic meaning (Gardens Point's
    /// hand-clicked route map coordinates, in `[0, 1]`).
    Synthetic,
    /// GPS after DeepSeqSLAM's standardisation (min-max to (−1, 1), then
    /// z-score), dimensionless; see [`crate::nordland::GpsStandardiser`].
    Standardised,
}

impl fmt::Display for PositionUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            PositionUnit::Degrees => "degrees (lat, lon)",
            PositionUnit::Metres => "metres (x east, y north)",
            PositionUnit::Synthetic => "synthetic (x, y)",
            PositionUnit::Standardised => "standardised (lat, lon z-scores)",
        })
    }
}

/// Positions of a traversal's frames: `[frames × 2]`, `f64`, with their unit.
#[derive(Clone, Debug, PartialEq)]
pub struct Positions {
    /// Row `t` is frame `t`.
    pub data: Array2<f64>,
    /// What the columns mean.
    pub unit: PositionUnit,
}

impl Positions {
    /// Wraps a `[frames × 2]` matrix, checking its shape and that every value
    /// is finite.
    pub fn new(data: Array2<f64>, unit: PositionUnit) -> Result<Self> {
        if data.ncols() != 2 {
            return Err(Error::param(
                "positions",
                format!("{:?}", data.shape()),
                "expected [frames × 2]",
            ));
        }
        if let Some((i, v)) = data.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::param(
                "positions",
                v,
                format!("non-finite value at row {}, column {}", i / 2, i % 2),
            ));
        }
        Ok(Positions { data, unit })
    }

    /// Builds positions from rows of `[a, b]`.
    pub fn from_rows(rows: &[[f64; 2]], unit: PositionUnit) -> Result<Self> {
        let mut data = Array2::zeros((rows.len(), 2));
        for (i, r) in rows.iter().enumerate() {
            data[[i, 0]] = r[0];
            data[[i, 1]] = r[1];
        }
        Positions::new(data, unit)
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.data.nrows()
    }

    /// True when there are no frames.
    pub fn is_empty(&self) -> bool {
        self.data.nrows() == 0
    }

    /// Rows picked by index, in the order given.
    pub fn select(&self, rows: &[usize]) -> Positions {
        Positions {
            data: self.data.select(Axis(0), rows),
            unit: self.unit,
        }
    }

    /// These positions in local metres with `projection`.
    ///
    /// Degrees are projected; metres are returned as they are; synthetic and
    /// standardised positions have no metric meaning and are an error.
    pub fn to_metres(&self, projection: &LocalProjection) -> Result<Positions> {
        match self.unit {
            PositionUnit::Metres => Ok(self.clone()),
            PositionUnit::Degrees => {
                let mut out = Array2::zeros(self.data.raw_dim());
                for (i, row) in self.data.rows().into_iter().enumerate() {
                    let (x, y) = projection.forward(row[0], row[1]);
                    out[[i, 0]] = x;
                    out[[i, 1]] = y;
                }
                Positions::new(out, PositionUnit::Metres)
            }
            u => Err(Error::param(
                "positions.unit",
                u,
                "has no metric meaning; only degrees or metres convert to metres",
            )),
        }
    }

    /// Distance in metres between row `i` of `self` and row `j` of `other`:
    /// great-circle (haversine) for degrees, Euclidean for metres.
    pub fn distance_m(&self, i: usize, other: &Positions, j: usize) -> Result<f64> {
        if self.unit != other.unit {
            return Err(Error::param(
                "positions.unit",
                format!("{} vs {}", self.unit, other.unit),
                "distances need the same unit on both sides",
            ));
        }
        let (a, b) = (self.data.row(i), other.data.row(j));
        match self.unit {
            PositionUnit::Degrees => Ok(geo::haversine_m(a[0], a[1], b[0], b[1])),
            PositionUnit::Metres => Ok(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()),
            u => Err(Error::param(
                "positions.unit",
                u,
                "has no metric meaning; distances need degrees or metres",
            )),
        }
    }
}

// Fitting a local frame to positions lives here, beside `Positions`, so that
// `geo` stays plain geodesy that knows nothing of traversals.
impl LocalProjection {
    /// A projection centred on the bounding box of every position given (in
    /// degrees). `None` when there are none, or when a matrix is not in
    /// degrees.
    pub fn fit(all: &[&Positions]) -> Option<Self> {
        let (mut lat_min, mut lat_max) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut lon_min, mut lon_max) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in all {
            if p.unit != PositionUnit::Degrees {
                return None;
            }
            for r in p.data.rows() {
                lat_min = lat_min.min(r[0]);
                lat_max = lat_max.max(r[0]);
                lon_min = lon_min.min(r[1]);
                lon_max = lon_max.max(r[1]);
            }
        }
        lat_min
            .is_finite()
            .then(|| LocalProjection::new((lat_min + lat_max) / 2.0, (lon_min + lon_max) / 2.0))
    }
}

/// What kind of repair or notice a [`Repair`] records.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RepairKind {
    /// A row that does not parse was replaced by the row before it
    /// (DeepSeqSLAM's rule for the Nordland GPS logs).
    ReplacedByPrevious,
    /// A position series shorter than the frames was padded with its last
    /// value (DeepSeqSLAM's rule for the Nordland GPS logs).
    TailPadded,
    /// A series longer than the frames was cut to the frames.
    Truncated,
    /// Latitudes stored without their sign were made negative (St Lucia).
    SignRestored,
    /// Frames listed by the dataset whose image file is absent were left out
    /// (Oxford RobotCar chunks that were not downloaded).
    SkippedFrames,
    /// Position samples that the dataset itself marks as bad were not used.
    DroppedSamples,
    /// Positions obtained by synchronising image and GPS/INS timestamps.
    Synchronised,
    /// Anything else worth telling the caller (no data changed).
    Notice,
}

/// One repair (or notice) made while loading a traversal. Loaders never
/// change data silently: every change is one of these.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Repair {
    /// What was done.
    pub kind: RepairKind,
    /// The file it concerns.
    pub file: PathBuf,
    /// The 1-based line in `file`, when it concerns one line.
    pub line: Option<usize>,
    /// A sentence saying what was found and what was done.
    pub message: String,
}

impl fmt::Display for Repair {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{}: {}", self.file.display(), l, self.message),
            None => write!(f, "{}: {}", self.file.display(), self.message),
        }
    }
}

/// One pass along a route: ordered frames, optional positions, repairs.
#[derive(Clone, Debug)]
pub struct Traversal {
    /// Dataset name (`gardens_point`, `nordland`, …).
    pub dataset: String,
    /// Traversal name (`day_left`, `summer`, `2014-12-09-13-21-02`, …).
    pub name: String,
    /// Image files in frame order.
    pub images: Vec<PathBuf>,
    /// One id per frame, in frame order: the file stem (`Image000`,
    /// `images-00010`), or the timestamp for Oxford RobotCar.
    pub frame_ids: Vec<String>,
    /// Positions `[frames × 2]`, when the dataset has them.
    pub positions: Option<Positions>,
    /// Every repair or notice made while loading, in the order made.
    pub repairs: Vec<Repair>,
}

impl Traversal {
    /// Builds a traversal, checking that images, ids and positions agree in
    /// length.
    pub fn new(
        dataset: impl Into<String>,
        name: impl Into<String>,
        images: Vec<PathBuf>,
        frame_ids: Vec<String>,
        positions: Option<Positions>,
        repairs: Vec<Repair>,
    ) -> Result<Self> {
        let t = Traversal {
            dataset: dataset.into(),
            name: name.into(),
            images,
            frame_ids,
            positions,
            repairs,
        };
        t.check()?;
        Ok(t)
    }

    /// Checks that images, ids and positions have one entry per frame.
    pub fn check(&self) -> Result<()> {
        let what = format!("{}/{}", self.dataset, self.name);
        if self.frame_ids.len() != self.images.len() {
            return Err(Error::LengthMismatch {
                what,
                left: "images".into(),
                left_len: self.images.len(),
                right: "frame ids".into(),
                right_len: self.frame_ids.len(),
            });
        }
        if let Some(p) = &self.positions {
            if p.len() != self.images.len() {
                return Err(Error::LengthMismatch {
                    what,
                    left: "images".into(),
                    left_len: self.images.len(),
                    right: "positions".into(),
                    right_len: p.len(),
                });
            }
        }
        Ok(())
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.images.len()
    }

    /// True when the traversal has no frames.
    pub fn is_empty(&self) -> bool {
        self.images.is_empty()
    }

    /// The frames at `rows`, in that order (positions follow).
    pub fn select(&self, rows: &[usize]) -> Result<Traversal> {
        if let Some(&bad) = rows.iter().find(|&&r| r >= self.len()) {
            return Err(Error::param(
                "frame index",
                bad,
                format!("{}/{} has {} frames", self.dataset, self.name, self.len()),
            ));
        }
        Traversal::new(
            self.dataset.clone(),
            self.name.clone(),
            rows.iter().map(|&r| self.images[r].clone()).collect(),
            rows.iter().map(|&r| self.frame_ids[r].clone()).collect(),
            self.positions.as_ref().map(|p| p.select(rows)),
            self.repairs.clone(),
        )
    }

    /// The first `n` frames; an error when there are fewer (never a silent
    /// shorter traversal).
    pub fn first(&self, n: usize) -> Result<Traversal> {
        if n > self.len() {
            return Err(Error::LengthMismatch {
                what: format!("{}/{}: first {n} frames requested", self.dataset, self.name),
                left: "request".into(),
                left_len: n,
                right: "traversal".into(),
                right_len: self.len(),
            });
        }
        self.select(&(0..n).collect::<Vec<_>>())
    }

    /// Checks that `self` and `other` correspond frame by frame: same length
    /// and the same frame ids at every index. For datasets whose traversals
    /// are aligned by name (Gardens Point, Nordland); an error names the first
    /// index that differs.
    pub fn check_aligned(&self, other: &Traversal) -> Result<()> {
        let what = format!(
            "{}/{} vs {}/{}",
            self.dataset, self.name, other.dataset, other.name
        );
        if self.len() != other.len() {
            return Err(Error::LengthMismatch {
                what,
                left: self.name.clone(),
                left_len: self.len(),
                right: other.name.clone(),
                right_len: other.len(),
            });
        }
        for (i, (a, b)) in self.frame_ids.iter().zip(&other.frame_ids).enumerate() {
            if a != b {
                return Err(Error::Misaligned {
                    what,
                    index: i,
                    left: a.clone(),
                    right: b.clone(),
                });
            }
        }
        Ok(())
    }

    /// Positions in local metres with `projection` (see
    /// [`Positions::to_metres`]); an error when the traversal has none.
    pub fn positions_m(&self, projection: &LocalProjection) -> Result<Positions> {
        self.positions
            .as_ref()
            .ok_or_else(|| {
                Error::param(
                    "positions",
                    format!("{}/{}", self.dataset, self.name),
                    "this traversal has no positions",
                )
            })?
            .to_metres(projection)
    }

    /// A short human-readable summary: frames, first/last ids, positions,
    /// repairs.
    pub fn summary(&self) -> String {
        let mut s = format!("{}/{}: {} frames", self.dataset, self.name, self.len());
        if let (Some(a), Some(b)) = (self.frame_ids.first(), self.frame_ids.last()) {
            s.push_str(&format!(" ({a} … {b})"));
        }
        match &self.positions {
            Some(p) => s.push_str(&format!("; positions: {} rows, {}", p.len(), p.unit)),
            None => s.push_str("; positions: none"),
        }
        s.push_str(&format!("; repairs/notices: {}", self.repairs.len()));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trav(ids: &[&str]) -> Traversal {
        Traversal::new(
            "t",
            "a",
            ids.iter()
                .map(|i| PathBuf::from(format!("{i}.png")))
                .collect(),
            ids.iter().map(|i| i.to_string()).collect(),
            None,
            vec![],
        )
        .unwrap()
    }

    #[test]
    fn rejects_positions_of_wrong_length() {
        let p = Positions::from_rows(&[[0.0, 0.0]], PositionUnit::Synthetic).unwrap();
        let e = Traversal::new(
            "t",
            "a",
            vec!["a.png".into(), "b.png".into()],
            vec!["a".into(), "b".into()],
            Some(p),
            vec![],
        )
        .unwrap_err();
        assert!(matches!(e, Error::LengthMismatch { .. }), "{e}");
    }

    #[test]
    fn rejects_non_finite_positions() {
        let e = Positions::from_rows(&[[0.0, f64::NAN]], PositionUnit::Degrees).unwrap_err();
        assert!(e.to_string().contains("row 0, column 1"), "{e}");
    }

    #[test]
    fn check_aligned_names_first_differing_frame() {
        let a = trav(&["x0", "x1", "x2"]);
        let b = trav(&["x0", "x2", "x3"]);
        let e = a.check_aligned(&b).unwrap_err();
        assert!(matches!(e, Error::Misaligned { index: 1, .. }), "{e}");
        let c = trav(&["x0", "x1"]);
        assert!(matches!(
            a.check_aligned(&c).unwrap_err(),
            Error::LengthMismatch { .. }
        ));
        a.check_aligned(&a.clone()).unwrap();
    }

    #[test]
    fn first_refuses_more_frames_than_present() {
        let a = trav(&["x0", "x1"]);
        assert_eq!(a.first(1).unwrap().frame_ids, vec!["x0"]);
        assert!(a.first(3).is_err());
    }

    #[test]
    fn synthetic_positions_do_not_convert_to_metres() {
        let p = Positions::from_rows(&[[0.5, 0.5]], PositionUnit::Synthetic).unwrap();
        let proj = LocalProjection::new(0.0, 0.0);
        assert!(p.to_metres(&proj).is_err());
    }
}
