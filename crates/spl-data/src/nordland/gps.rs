//! Nordland's per-second GPS logs (`nordland_gps/<season>.csv`): parsing with
//! the repair of corrupt rows, alignment of rows to 1-fps frames, DeepSeqSLAM's
//! standardisation, and seqNet's subset file. Re-exported from
//! [`super`], whose documentation describes the logs and their quirks; nothing
//! here knows about frame sets or image folders.

use crate::error::{Error, Result};
use crate::text::{self, LineEndings};
use crate::traversal::{PositionUnit, Positions, Repair, RepairKind};
use ndarray::Array2;
use std::path::{Path, PathBuf};

/// The GPS log's header.
pub const GPS_HEADER: [&str; 6] = ["tid", "lat", "lon", "speed", "course", "alt"];
/// Data rows of each season's GPS log (upstream, before any repair).
pub const GPS_ROWS: [(&str, usize); 4] = [
    ("summer", 33_974),
    ("fall", 32_376),
    ("winter", 33_506),
    ("spring", 32_695),
];
/// The 1-fps frame number of summer's first GPS row under the time-of-day
/// alignment that reproduces seqNet's positions.
pub const SUMMER_FIRST_ROW_FRAME: u32 = 163;
/// The seqNet-derived subset file of the mirror's `nordland_64x32`.
pub const SEQNET_SUBSET_FILE: &str = "gps_subset_from_seqnet.csv";

/// One row of a GPS log.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GpsRow {
    /// Time of day, `HHMMSScc`.
    pub tid: i64,
    /// Latitude, degrees × 10⁵.
    pub lat_e5: i64,
    /// Longitude, degrees × 10⁵.
    pub lon_e5: i64,
    /// Speed, as logged.
    pub speed: i64,
    /// Course, as logged.
    pub course: i64,
    /// Altitude, as logged.
    pub alt: i64,
}

impl GpsRow {
    /// Latitude in degrees.
    pub fn lat(&self) -> f64 {
        self.lat_e5 as f64 / 1e5
    }
    /// Longitude in degrees.
    pub fn lon(&self) -> f64 {
        self.lon_e5 as f64 / 1e5
    }
    /// `tid` as seconds since midnight.
    pub fn time_of_day_s(&self) -> f64 {
        let t = self.tid;
        (t / 1_000_000) as f64 * 3600.0
            + ((t / 10_000) % 100) as f64 * 60.0
            + ((t / 100) % 100) as f64
            + (t % 100) as f64 / 100.0
    }
}

/// A season's GPS log after parsing and repair.
#[derive(Clone, Debug)]
pub struct GpsLog {
    /// The file read.
    pub path: PathBuf,
    /// One entry per data row of the file (repaired rows hold the copy).
    pub rows: Vec<GpsRow>,
    /// Every repair made, one per corrupt row.
    pub repairs: Vec<Repair>,
    /// The line ends found.
    pub line_endings: LineEndings,
}

/// How GPS rows are matched to 1-fps frames.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum GpsAlignment {
    /// DeepSeqSLAM: frame `k` (0-based) takes row `k`; tail padded.
    #[default]
    Row,
    /// Frame `n` (1-based) takes the row nearest in `tid` to
    /// `tid₀ + (n − first_row_frame)` s.
    TimeOfDay {
        /// The frame number that row 0 belongs to (summer: 163).
        first_row_frame: u32,
    },
    /// As `TimeOfDay`, but a frame that falls in a gap of the log (its
    /// nearest row more than 1.5 s away) takes the position interpolated
    /// linearly in time between the rows either side of it, i.e. along the
    /// track at the train's mean speed over the gap, instead of the nearest
    /// row's. Frames with a row within 1.5 s are as `TimeOfDay` (so seqNet's
    /// positions are still reproduced); how many were interpolated is
    /// recorded.
    TimeOfDayInterpolated {
        /// The frame number that row 0 belongs to (summer: 163).
        first_row_frame: u32,
    },
}

fn parse_gps_row(line: &str) -> std::result::Result<GpsRow, String> {
    let fields: Vec<&str> = line.split(',').map(str::trim).collect();
    if fields.len() != 6 {
        return Err(format!("expected 6 fields, found {}", fields.len()));
    }
    let mut v = [0i64; 6];
    for (k, f) in fields.iter().enumerate() {
        v[k] = f.parse::<i64>().map_err(|_| {
            format!(
                "field {} ({}) `{f}` is not an integer",
                k + 1,
                GPS_HEADER[k]
            )
        })?;
    }
    if v[1].abs() > 90 * 100_000 || v[2].abs() > 180 * 100_000 {
        return Err(format!(
            "lat/lon {}, {} out of range for degrees × 1e5",
            v[1], v[2]
        ));
    }
    Ok(GpsRow {
        tid: v[0],
        lat_e5: v[1],
        lon_e5: v[2],
        speed: v[3],
        course: v[4],
        alt: v[5],
    })
}

/// Reads a Nordland GPS log, repairing rows that do not parse (see the
/// module documentation). Errors: unreadable file, wrong header, no data
/// rows, or a corrupt first data row (there is no row before it).
pub fn read_gps(path: &Path) -> Result<GpsLog> {
    let text = text::read_text(path)?;
    let (lines, line_endings) = text::split_lines(&text);
    let header: Vec<&str> = lines
        .first()
        .map(|l| l.split(',').map(str::trim).collect())
        .unwrap_or_default();
    if header != GPS_HEADER {
        return Err(Error::parse(
            path,
            1,
            format!(
                "expected header `{}`, found `{}`",
                GPS_HEADER.join(","),
                lines.first().copied().unwrap_or("")
            ),
        ));
    }
    // Trailing blank lines are not rows; a blank line inside is a corrupt row.
    let last = lines
        .iter()
        .rposition(|l| !l.trim().is_empty())
        .map_or(1, |k| k + 1);
    let mut rows: Vec<GpsRow> = Vec::with_capacity(last.saturating_sub(1));
    let mut repairs = Vec::new();
    for (i, line) in lines[1..last.max(1)].iter().enumerate() {
        let file_line = i + 2;
        match parse_gps_row(line) {
            Ok(r) => rows.push(r),
            Err(reason) => {
                let Some(prev) = rows.last().copied() else {
                    return Err(Error::parse(
                        path,
                        file_line,
                        format!("first data row does not parse ({reason}) and has no row before it to repair it with: `{line}`"),
                    ));
                };
                rows.push(prev);
                repairs.push(Repair {
                    kind: RepairKind::ReplacedByPrevious,
                    file: path.to_path_buf(),
                    line: Some(file_line),
                    message: format!(
                        "data row {i} `{line}` does not parse ({reason}); replaced by data row {}",
                        i - 1
                    ),
                });
            }
        }
    }
    if rows.is_empty() {
        return Err(Error::layout(path, "GPS log has a header but no data rows"));
    }
    Ok(GpsLog {
        path: path.to_path_buf(),
        rows,
        repairs,
        line_endings,
    })
}

impl GpsLog {
    /// Positions (degrees) of the 1-fps frames `1..=frames`, and the repairs
    /// this alignment made (padding, truncation, clamping).
    pub fn positions_1fps(
        &self,
        frames: usize,
        alignment: GpsAlignment,
    ) -> Result<(Positions, Vec<Repair>)> {
        self.aligned(frames, alignment).map(|(p, r, _)| (p, r))
    }

    /// [`Self::positions_1fps`], and for each frame whether it fell in a gap
    /// of the log (a time-of-day alignment's nearest row > 1.5 s away).
    pub(super) fn aligned(
        &self,
        frames: usize,
        alignment: GpsAlignment,
    ) -> Result<(Positions, Vec<Repair>, Vec<bool>)> {
        let mut in_gap = vec![false; frames];
        let mut data = Array2::zeros((frames, 2));
        let mut repairs = Vec::new();
        let n_rows = self.rows.len();
        match alignment {
            GpsAlignment::Row => {
                for k in 0..frames {
                    let r = &self.rows[k.min(n_rows - 1)];
                    data[[k, 0]] = r.lat();
                    data[[k, 1]] = r.lon();
                }
                if n_rows < frames {
                    repairs.push(Repair {
                        kind: RepairKind::TailPadded,
                        file: self.path.clone(),
                        line: None,
                        message: format!(
                            "{n_rows} GPS rows for {frames} frames: frames {}…{frames} ({} frames) take the last row's position (file line {})",
                            n_rows + 1,
                            frames - n_rows,
                            n_rows + 1
                        ),
                    });
                } else if n_rows > frames {
                    repairs.push(Repair {
                        kind: RepairKind::Truncated,
                        file: self.path.clone(),
                        line: None,
                        message: format!(
                            "{n_rows} GPS rows for {frames} frames: the last {} rows are not used",
                            n_rows - frames
                        ),
                    });
                }
            }
            GpsAlignment::TimeOfDay { first_row_frame }
            | GpsAlignment::TimeOfDayInterpolated { first_row_frame } => {
                let interpolate = matches!(alignment, GpsAlignment::TimeOfDayInterpolated { .. });
                let mut times: Vec<f64> = self.rows.iter().map(GpsRow::time_of_day_s).collect();
                // A clock that steps back (summer line 20521, by 1 s) is held
                // at the previous time so the search stays well defined.
                for k in 1..times.len() {
                    if times[k] < times[k - 1] {
                        repairs.push(Repair {
                            kind: RepairKind::Notice,
                            file: self.path.clone(),
                            line: Some(k + 2),
                            message: format!(
                                "tid {} is earlier than the row before ({}); held at the earlier row's time for the time-of-day search",
                                self.rows[k].tid,
                                self.rows[k - 1].tid
                            ),
                        });
                        times[k] = times[k - 1];
                    }
                }
                let t0 = times[0];
                let (mut before, mut after, mut max_dt) = (0usize, 0usize, 0f64);
                let (mut far, mut interpolated) = (0usize, 0usize);
                for k in 0..frames {
                    let n = k as f64 + 1.0;
                    let t = t0 + (n - first_row_frame as f64);
                    let i = times.partition_point(|&x| x < t);
                    let j = if i == 0 {
                        0
                    } else if i >= n_rows {
                        n_rows - 1
                    } else if (times[i] - t).abs() < (t - times[i - 1]).abs() {
                        i
                    } else {
                        i - 1
                    };
                    if t < times[0] - 0.5 {
                        before += 1;
                    } else if t > times[n_rows - 1] + 0.5 {
                        after += 1;
                    } else {
                        let dt = (times[j] - t).abs();
                        max_dt = max_dt.max(dt);
                        if dt > 1.5 {
                            far += 1;
                            in_gap[k] = true;
                            // Inside the log, so rows i − 1 and i bracket t.
                            if interpolate && i > 0 && i < n_rows && times[i] > times[i - 1] {
                                let (a, b) = (&self.rows[i - 1], &self.rows[i]);
                                let f = (t - times[i - 1]) / (times[i] - times[i - 1]);
                                data[[k, 0]] = a.lat() + f * (b.lat() - a.lat());
                                data[[k, 1]] = a.lon() + f * (b.lon() - a.lon());
                                interpolated += 1;
                                continue;
                            }
                        }
                    }
                    data[[k, 0]] = self.rows[j].lat();
                    data[[k, 1]] = self.rows[j].lon();
                }
                repairs.push(Repair {
                    kind: RepairKind::Synchronised,
                    file: self.path.clone(),
                    line: None,
                    message: format!(
                        "time-of-day alignment (row 0 = frame {first_row_frame}): for frames inside the log the nearest row is at most {max_dt:.2} s away; {far} of the {frames} 1-fps frames fall in gaps of the log (nearest row > 1.5 s away){}",
                        if interpolate {
                            format!(", {interpolated} of them interpolated linearly in time between the rows either side")
                        } else {
                            String::new()
                        }
                    ),
                });
                if before > 0 {
                    repairs.push(Repair {
                        kind: RepairKind::TailPadded,
                        file: self.path.clone(),
                        line: Some(2),
                        message: format!(
                            "frames 1…{before} precede the log and take its first row's position"
                        ),
                    });
                }
                if after > 0 {
                    repairs.push(Repair {
                        kind: RepairKind::TailPadded,
                        file: self.path.clone(),
                        line: Some(n_rows + 1),
                        message: format!(
                            "frames {}…{frames} ({after} frames) follow the log and take its last row's position",
                            frames - after + 1
                        ),
                    });
                }
            }
        }
        Ok((
            Positions::new(data, PositionUnit::Degrees)?,
            repairs,
            in_gap,
        ))
    }
}

/// DeepSeqSLAM's GPS standardisation, fitted on summer and applied to every
/// season.
#[derive(Clone, Debug, PartialEq)]
pub struct GpsStandardiser {
    /// Per column (lat, lon): minimum of the fitting data, degrees.
    pub min: [f64; 2],
    /// Per column: maximum of the fitting data, degrees.
    pub max: [f64; 2],
    /// Per column: mean of the min-max-scaled fitting data.
    pub mean: [f64; 2],
    /// Per column: population standard deviation of the scaled fitting data.
    pub std: [f64; 2],
}

impl GpsStandardiser {
    /// Fits on positions in degrees (summer's).
    pub fn fit(p: &Positions) -> Result<Self> {
        if p.unit != PositionUnit::Degrees || p.is_empty() {
            return Err(Error::param(
                "standardiser fit data",
                p.unit,
                "needs a non-empty matrix in degrees",
            ));
        }
        let mut s = GpsStandardiser {
            min: [f64::INFINITY; 2],
            max: [f64::NEG_INFINITY; 2],
            mean: [0.0; 2],
            std: [0.0; 2],
        };
        for c in 0..2 {
            let col = p.data.column(c);
            s.min[c] = col.iter().copied().fold(f64::INFINITY, f64::min);
            s.max[c] = col.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if s.max[c] <= s.min[c] {
                return Err(Error::param(
                    "standardiser fit data",
                    format!("column {c} constant at {}", s.min[c]),
                    "min-max scaling needs a range",
                ));
            }
            let scaled: Vec<f64> = col.iter().map(|&x| s.minmax(c, x)).collect();
            let n = scaled.len() as f64;
            s.mean[c] = scaled.iter().sum::<f64>() / n;
            s.std[c] = (scaled.iter().map(|v| (v - s.mean[c]).powi(2)).sum::<f64>() / n).sqrt();
            if s.std[c] == 0.0 {
                return Err(Error::param("standardiser fit data", c, "zero variance"));
            }
        }
        Ok(s)
    }

    fn minmax(&self, c: usize, x: f64) -> f64 {
        2.0 * (x - self.min[c]) / (self.max[c] - self.min[c]) - 1.0
    }

    /// Applies the transform to positions in degrees.
    pub fn apply(&self, p: &Positions) -> Result<Positions> {
        if p.unit != PositionUnit::Degrees {
            return Err(Error::param(
                "positions.unit",
                p.unit,
                "standardisation needs degrees",
            ));
        }
        let mut out = p.data.clone();
        for mut row in out.rows_mut() {
            for c in 0..2 {
                row[c] = (self.minmax(c, row[c]) - self.mean[c]) / self.std[c];
            }
        }
        Positions::new(out, PositionUnit::Standardised)
    }
}

/// One entry of seqNet's Nordland subset (`gps_subset_from_seqnet.csv`).
#[derive(Clone, Debug, PartialEq)]
pub struct SeqNetEntry {
    /// 1-based frame number from the image name.
    pub frame: u32,
    /// Latitude, degrees.
    pub lat: f64,
    /// Longitude, degrees.
    pub lon: f64,
}

/// Reads `gps_subset_from_seqnet.csv` (`image,lat,lon,...` with a header).
pub fn read_seqnet_subset(path: &Path) -> Result<Vec<SeqNetEntry>> {
    let text = text::read_text(path)?;
    let (lines, _) = text::split_lines(&text);
    if !lines
        .first()
        .is_some_and(|h| h.starts_with("image,lat,lon"))
    {
        return Err(Error::parse(
            path,
            1,
            "expected a header starting `image,lat,lon`",
        ));
    }
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        let bad = |r: &str| Error::parse(path, i + 1, format!("{r}: `{line}`"));
        if f.len() < 3 {
            return Err(bad("fewer than 3 fields"));
        }
        let frame = f[0]
            .strip_prefix("images-")
            .and_then(|s| s.split('.').next())
            .and_then(|s| s.parse::<u32>().ok())
            .ok_or_else(|| bad("image name is not images-NNNNN.png"))?;
        let lat = f[1]
            .parse::<f64>()
            .map_err(|_| bad("lat is not a number"))?;
        let lon = f[2]
            .parse::<f64>()
            .map_err(|_| bad("lon is not a number"))?;
        out.push(SeqNetEntry { frame, lat, lon });
    }
    Ok(out)
}
