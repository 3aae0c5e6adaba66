//! Nordland railway: four seasons of one ~10-hour train ride, the 1 fps and
//! 0.1 fps frame sets, and the per-second GPS logs with their quirks.
//!
//! # Frames
//!
//! The 1 fps extraction numbers its files from 1, `images-00001.png` …
//! `images-35768.png` (35,768 frames per season; ffmpeg's `images-%05d.png`).
//! The seasons are synchronised: the same number is the same place. Two
//! every-10th-frame sets exist and they are **not the same frames**:
//!
//! | [`FrameSet`] | files | count |
//! |---|---|---|
//! | `Fps1` | `images-00001` … `images-35768` | 35,768 |
//! | `Fps01` (the paper's 0.1 fps) | `images-00001, -00011, …, -35761` (1-fps index 0, 10, …, 35,760: Python's `[::10]`) | 3,577 |
//! | `Fps01Mirror` | `images-00010, -00020, …, -35760` (OpenSeqSLAM2's `nordland_trimmed`, the mirror's `nordland_64x32`) | 3,576 |
//!
//! The paper's "0.1 FPS, 3,577 frames" is `Fps01`; the offline mirror has
//! `Fps01Mirror`, 3,576 frames, shifted by 9 s (≈ 9 frames at 1 fps, < 1 frame
//! at 0.1 fps) from it.
//!
//! # GPS logs (`nordland_gps/<season>.csv`)
//!
//! Header `tid,lat,lon,speed,course,alt`; `tid` is the time of day `HHMMSScc`;
//! `lat`/`lon` are degrees × 10⁵ as integers. [`read_gps`]:
//!
//! - accepts LF, CRLF and CR line ends (the upstream files use CR);
//! - replaces every row that does not parse (wrong field count, a field that
//!   is not an integer, lat/lon out of range) by the row before it, as
//!   DeepSeqSLAM does, and records a [`Repair`] naming the line. On the real
//!   logs that is summer data row 7190 (file line 7192, `322.28,-0.36,1.41,0,,`)
//!   and fall data row 7122 (line 7124, `4401,1340,0,0.62,-3.65,0`). Rows are
//!   found by failing to parse, not by number. (Fall row 7121 parses but its
//!   `course`/`alt` are garbage, a merged line; its lat/lon are plausible and
//!   it is kept.)
//!
//! The logs are shorter than the videos (summer 33,974, fall 32,376, winter
//! 33,506, spring 32,695 rows) and are not exactly one row per second: `tid`
//! has gaps (a 155 s one in summer) and repeats. Two ways to give a frame a
//! position ([`GpsAlignment`]):
//!
//! - `Row` (default, DeepSeqSLAM): 1-fps frame `k` (0-based) takes row `k`;
//!   the tail is padded with the last row (recorded as a repair).
//! - `TimeOfDay { first_row_frame }`: frame `n` (1-based) takes the row whose
//!   `tid` is nearest to `tid₀ + (n − first_row_frame)` seconds. With
//!   `first_row_frame = 163` this reproduces, for summer, all 2,100 positions
//!   of seqNet's Nordland subset exactly (checked in the tests), i.e. the GPS
//!   log starts 162 s into the video and `Row` is off by 162 s at the start,
//!   growing to ~410 s by frame 11,910. Frames outside the log take its first
//!   or last row (recorded).
//!
//! Neither alignment makes the four seasons' GPS agree with each other frame
//! by frame (median disagreement with summer is kilometres), so **ground truth
//! on Nordland is by frame index**, as in the paper; GPS is only the
//! positional input of the learned models.
//!
//! # Standardisation
//!
//! [`GpsStandardiser`] is DeepSeqSLAM's: min-max scale lat and lon to (−1, 1)
//! with summer's range, then z-score with summer's mean and standard
//! deviation (population, as scikit-learn), and apply the same transform to
//! every season.

use crate::error::{Error, Result};
use crate::frames;
use crate::text::{self, LineEndings};
use crate::traversal::{PositionUnit, Positions, Repair, RepairKind, Traversal};
use ndarray::Array2;
use std::path::{Path, PathBuf};

/// Dataset name of the full-resolution frames (not in the mirror).
pub const NAME: &str = "nordland";
/// Dataset name of the mirror's 64×32 summer/winter subset.
pub const NAME_64X32: &str = "nordland_64x32";
/// Dataset name of the GPS logs.
pub const NAME_GPS: &str = "nordland_gps";
/// The four seasons, summer (the paper's training traversal) first.
pub const SEASONS: [&str; 4] = ["summer", "fall", "winter", "spring"];
/// The seasons of the 64×32 mirror subset.
pub const SEASONS_64X32: [&str; 2] = ["summer", "winter"];
/// Frames per season at 1 fps.
pub const FRAMES_1FPS: usize = 35_768;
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

/// Which frames of a season.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FrameSet {
    /// Every 1-fps frame: 35,768.
    Fps1,
    /// The paper's 0.1 fps: 1-fps frames 1, 11, …, 35,761 (3,577).
    Fps01,
    /// The mirror's every-10th set: frames 10, 20, …, 35,760 (3,576).
    #[default]
    Fps01Mirror,
}

impl FrameSet {
    /// The 1-based frame numbers of the set, ascending.
    pub fn frame_numbers(&self) -> Vec<u32> {
        let n = FRAMES_1FPS as u32;
        match self {
            FrameSet::Fps1 => (1..=n).collect(),
            FrameSet::Fps01 => (1..=n).step_by(10).collect(),
            FrameSet::Fps01Mirror => (10..=n).step_by(10).collect(),
        }
    }

    /// Number of frames in the set.
    pub fn len(&self) -> usize {
        match self {
            FrameSet::Fps1 => 35_768,
            FrameSet::Fps01 => 3_577,
            FrameSet::Fps01Mirror => 3_576,
        }
    }

    /// Always false (every set has frames).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Parses `1fps`, `0.1fps` (the paper's) or `0.1fps-mirror`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "1fps" | "fps1" => Ok(FrameSet::Fps1),
            "0.1fps" | "fps01" => Ok(FrameSet::Fps01),
            "0.1fps-mirror" | "fps01-mirror" | "mirror" => Ok(FrameSet::Fps01Mirror),
            _ => Err(Error::param(
                "frame set",
                s,
                "expected 1fps, 0.1fps (paper: 3,577 frames) or 0.1fps-mirror (3,576)",
            )),
        }
    }
}

/// The file stem of 1-based frame number `n`: `images-00010`.
pub fn frame_stem(n: u32) -> String {
    format!("images-{n:05}")
}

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
    fn aligned(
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

/// Loader options for a Nordland season.
#[derive(Clone, Debug, Default)]
pub struct NordlandOptions {
    /// Which frames.
    pub frame_set: FrameSet,
    /// How GPS rows become frame positions.
    pub alignment: GpsAlignment,
    /// Read the positions from this season's log instead of the traversal's
    /// own. The frames are synchronised across seasons (the same frame
    /// number is the same place), so one season's time-aligned positions are
    /// every season's: the paper's protocol, as on Gardens Point, and
    /// seqNet's (summer's log for every season). `None`: the own log.
    pub gps_season: Option<String>,
    /// Replace degrees by DeepSeqSLAM's standardised values, fitted on
    /// summer's positions over the same frame set and alignment.
    pub standardise: bool,
}

/// The images of `frame_set` in a season folder, in frame order.
///
/// With `exact`, the folder must hold exactly the set (the mirror's 64×32
/// folders); otherwise it may hold more (a full 1-fps folder serves every
/// set). A missing frame is an error that names it.
pub fn season_images(
    dir: &Path,
    frame_set: FrameSet,
    exact: bool,
) -> Result<(Vec<PathBuf>, Vec<String>)> {
    let stems: Vec<String> = frame_set
        .frame_numbers()
        .into_iter()
        .map(frame_stem)
        .collect();
    if exact {
        return Ok((frames::match_expected(dir, &stems)?, stems));
    }
    let found = spl_core::images::list_images(dir)?;
    let by_stem: std::collections::HashMap<String, PathBuf> = found
        .into_iter()
        .map(|p| (frames::file_stem(&p), p))
        .collect();
    let mut images = Vec::with_capacity(stems.len());
    let mut missing = Vec::new();
    for s in &stems {
        match by_stem.get(s) {
            Some(p) => images.push(p.clone()),
            None => missing.push(s.clone()),
        }
    }
    if !missing.is_empty() {
        return Err(Error::MissingFrames {
            dir: dir.to_path_buf(),
            expected: stems.len(),
            missing,
        });
    }
    Ok((images, stems))
}

/// Positions of `season` over `frame_set` from the GPS folder `gps_root`, and
/// every repair made (corrupt rows, padding, alignment, standardisation).
pub fn season_positions(
    gps_root: &Path,
    season: &str,
    opts: &NordlandOptions,
) -> Result<(Positions, Vec<Repair>)> {
    check_season(season, &SEASONS)?;
    let source = opts.gps_season.as_deref().unwrap_or(season);
    check_season(source, &SEASONS)?;
    let log = read_gps(&gps_root.join(format!("{source}.csv")))?;
    let (p1, extra, in_gap) = log.aligned(FRAMES_1FPS, opts.alignment)?;
    let rows: Vec<usize> = opts
        .frame_set
        .frame_numbers()
        .iter()
        .map(|&n| n as usize - 1)
        .collect();
    let mut p = p1.select(&rows);
    let mut repairs = log.repairs.clone();
    repairs.extend(extra);
    let gaps = rows.iter().filter(|&&k| in_gap[k]).count();
    if gaps > 0 {
        repairs.push(Repair {
            kind: RepairKind::Notice,
            file: log.path.clone(),
            line: None,
            message: format!(
                "{gaps} of these {} frames fall in gaps of the log{}",
                rows.len(),
                if matches!(opts.alignment, GpsAlignment::TimeOfDayInterpolated { .. }) {
                    ": positions interpolated linearly in time between the rows either side"
                } else {
                    ": each takes the nearest row's position"
                }
            ),
        });
    }
    if source != season {
        repairs.push(Repair {
            kind: RepairKind::Notice,
            file: log.path.clone(),
            line: None,
            message: format!(
                "{season}'s positions are {source}'s GPS log at the same frames (the seasons' frames are synchronised; {season}'s own log is not used)"
            ),
        });
    }
    if opts.standardise {
        let summer = if source == "summer" {
            p.clone()
        } else {
            let slog = read_gps(&gps_root.join("summer.csv"))?;
            slog.positions_1fps(FRAMES_1FPS, opts.alignment)?
                .0
                .select(&rows)
        };
        let st = GpsStandardiser::fit(&summer)?;
        p = st.apply(&p)?;
        repairs.push(Repair {
            kind: RepairKind::Notice,
            file: gps_root.join("summer.csv"),
            line: None,
            message: format!(
                "positions standardised with summer's fit over the same {} frames: min {:?}, max {:?}, mean {:?}, std {:?}",
                rows.len(),
                st.min,
                st.max,
                st.mean,
                st.std
            ),
        });
    }
    Ok((p, repairs))
}

fn check_season(season: &str, known: &[&str]) -> Result<()> {
    if known.contains(&season) {
        Ok(())
    } else {
        Err(Error::Unknown {
            kind: "Nordland season",
            name: season.to_string(),
            known: known.iter().map(|s| s.to_string()).collect(),
        })
    }
}

/// Loads one season.
///
/// - `images_root`: the dataset folder holding `<season>/images-NNNNN.png`
///   (`nordland_64x32` — exact set required — or the full `nordland`).
/// - `gps_root`: the `nordland_gps` folder, or `None` for no positions (a
///   notice says so).
/// - `exact`: require the folder to hold exactly the frame set.
pub fn load(
    dataset: &str,
    images_root: &Path,
    gps_root: Option<&Path>,
    season: &str,
    exact: bool,
    opts: &NordlandOptions,
) -> Result<Traversal> {
    check_season(
        season,
        if dataset == NAME_64X32 {
            &SEASONS_64X32
        } else {
            &SEASONS
        },
    )?;
    let (images, ids) = season_images(&images_root.join(season), opts.frame_set, exact)?;
    let (positions, repairs) = match gps_root {
        Some(g) => {
            let (p, r) = season_positions(g, season, opts)?;
            (Some(p), r)
        }
        None => (
            None,
            vec![Repair {
                kind: RepairKind::Notice,
                file: images_root.to_path_buf(),
                line: None,
                message: "no GPS logs found (dataset nordland_gps): loaded without positions"
                    .into(),
            }],
        ),
    };
    Traversal::new(dataset, season, images, ids, positions, repairs)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures;

    #[test]
    fn frame_sets_have_the_stated_sizes_and_members() {
        let p = FrameSet::Fps01.frame_numbers();
        assert_eq!(p.len(), 3_577);
        assert_eq!((p[0], p[1], *p.last().unwrap()), (1, 11, 35_761));
        let m = FrameSet::Fps01Mirror.frame_numbers();
        assert_eq!(m.len(), 3_576);
        assert_eq!((m[0], *m.last().unwrap()), (10, 35_760));
        assert_eq!(FrameSet::Fps1.frame_numbers().len(), FRAMES_1FPS);
        for s in [FrameSet::Fps1, FrameSet::Fps01, FrameSet::Fps01Mirror] {
            assert_eq!(s.len(), s.frame_numbers().len());
        }
        assert_eq!(frame_stem(10), "images-00010");
    }

    fn gps_text(rows: &[&str], eol: &str) -> String {
        let mut s = GPS_HEADER.join(",");
        for r in rows {
            s.push_str(eol);
            s.push_str(r);
        }
        s
    }

    #[test]
    fn parses_every_line_ending_the_same() {
        let rows = [
            "5380000,6343674,1040070,0,0,1050",
            "5380100,6343675,1040071,0,0,1050",
        ];
        let dir = tempfile::tempdir().unwrap();
        let mut seen = Vec::new();
        for (k, eol) in ["\n", "\r\n", "\r"].iter().enumerate() {
            let p = dir.path().join(format!("g{k}.csv"));
            std::fs::write(&p, gps_text(&rows, eol) + eol).unwrap();
            let log = read_gps(&p).unwrap();
            assert!(log.repairs.is_empty());
            seen.push(log.rows);
        }
        assert_eq!(seen[0], seen[1]);
        assert_eq!(seen[1], seen[2]);
        assert_eq!(seen[0].len(), 2);
        assert!((seen[0][0].lat() - 63.43674).abs() < 1e-12);
    }

    #[test]
    fn corrupt_rows_are_replaced_by_the_previous_and_reported() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("summer.csv");
        let rows = [
            "5380000,6343674,1040070,0,0,1050",
            "322.28,-0.36,1.41,0,,",
            "",
            "5380300,6343680,1040080,0,0,1050",
            "4401,1340,0,0.62,-3.65,0",
        ];
        std::fs::write(&p, gps_text(&rows, "\r")).unwrap();
        let log = read_gps(&p).unwrap();
        assert_eq!(log.rows.len(), 5);
        assert_eq!(log.rows[1], log.rows[0]);
        assert_eq!(log.rows[2], log.rows[0]);
        assert_eq!(log.rows[4], log.rows[3]);
        let lines: Vec<_> = log.repairs.iter().map(|r| r.line).collect();
        assert_eq!(lines, vec![Some(3), Some(4), Some(6)]);
        assert!(log.repairs[0].message.contains("322.28"));
        assert!(log
            .repairs
            .iter()
            .all(|r| r.kind == RepairKind::ReplacedByPrevious));
    }

    #[test]
    fn corrupt_first_row_is_an_error_naming_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("fall.csv");
        std::fs::write(
            &p,
            gps_text(&["x,1,2,3,4,5", "5380000,6343674,1040070,0,0,1050"], "\n"),
        )
        .unwrap();
        let e = read_gps(&p).unwrap_err();
        assert!(matches!(e, Error::Parse { line: 2, .. }), "{e}");
    }

    #[test]
    fn wrong_header_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.csv");
        std::fs::write(&p, "time,lat,lon\n1,2,3\n").unwrap();
        assert!(matches!(
            read_gps(&p).unwrap_err(),
            Error::Parse { line: 1, .. }
        ));
    }

    #[test]
    fn row_alignment_pads_the_tail_and_says_so() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.csv");
        std::fs::write(
            &p,
            gps_text(
                &["5380000,100000,200000,0,0,0", "5380100,100001,200001,0,0,0"],
                "\n",
            ),
        )
        .unwrap();
        let log = read_gps(&p).unwrap();
        let (pos, rep) = log.positions_1fps(5, GpsAlignment::Row).unwrap();
        assert_eq!(pos.len(), 5);
        assert_eq!(pos.data[[4, 0]], 1.00001);
        assert_eq!(rep.len(), 1);
        assert_eq!(rep[0].kind, RepairKind::TailPadded);
        assert!(
            rep[0].message.contains("frames 3…5 (3 frames)"),
            "{}",
            rep[0].message
        );
        let (_, rep) = log.positions_1fps(1, GpsAlignment::Row).unwrap();
        assert_eq!(rep[0].kind, RepairKind::Truncated);
    }

    #[test]
    fn time_of_day_alignment_uses_tid_and_skips_gaps() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.csv");
        // 05:38:00, :01, (gap) :03.
        std::fs::write(
            &p,
            gps_text(
                &[
                    "5380000,100000,0,0,0,0",
                    "5380100,100001,0,0,0,0",
                    "5380300,100003,0,0,0,0",
                ],
                "\n",
            ),
        )
        .unwrap();
        let log = read_gps(&p).unwrap();
        let (pos, rep) = log
            .positions_1fps(6, GpsAlignment::TimeOfDay { first_row_frame: 2 })
            .unwrap();
        let lat: Vec<f64> = pos.data.column(0).to_vec();
        // frame 1 precedes the log, frame 2 = row 0, 3 = row 1, 5 = row 2, 6 after.
        assert_eq!(lat[0], 1.0);
        assert_eq!(lat[1], 1.0);
        assert_eq!(lat[2], 1.00001);
        assert_eq!(lat[4], 1.00003);
        assert_eq!(lat[5], 1.00003);
        assert!(rep.iter().any(|r| r.message.contains("frames 1…1 precede")));
    }

    #[test]
    fn interpolated_time_of_day_fills_gaps_along_the_track() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.csv");
        // 05:38:00, :01, then a 4 s gap to :05.
        std::fs::write(
            &p,
            gps_text(
                &[
                    "5380000,100000,200000,0,0,0",
                    "5380100,100001,200010,0,0,0",
                    "5380500,100005,200050,0,0,0",
                ],
                "\n",
            ),
        )
        .unwrap();
        let log = read_gps(&p).unwrap();
        let aligned = |a| {
            let (pos, rep) = log.positions_1fps(7, a).unwrap();
            (
                pos.data.column(0).to_vec(),
                pos.data.column(1).to_vec(),
                rep,
            )
        };
        let (lat, _, _) = aligned(GpsAlignment::TimeOfDay { first_row_frame: 1 });
        // Frames 1, 2 = rows 0, 1; frame 3 (:02) nearest row 1, frame 4 (:03)
        // 2 s from either (the earlier wins), frame 5 (:04) row 2.
        assert_eq!(
            &lat[..6],
            &[1.0, 1.00001, 1.00001, 1.00001, 1.00005, 1.00005]
        );
        let (lat, lon, rep) = aligned(GpsAlignment::TimeOfDayInterpolated { first_row_frame: 1 });
        // Frame 4 (:03) is 2 s from both rows: halfway along the gap. Frames
        // 3 and 5 are 1 s from a row: as before. Frame 7 is past the log.
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(
            close(lat[3], 1.00003) && close(lon[3], 2.0003),
            "{lat:?} {lon:?}"
        );
        assert_eq!(lat[2], 1.00001);
        assert_eq!(lat[4], 1.00005);
        assert_eq!(lat[6], 1.00005);
        assert!(
            rep.iter().any(
                |r| r.message.contains("1 of the 7 1-fps frames fall in gaps")
                    && r.message.contains("1 of them interpolated")
            ),
            "{rep:?}"
        );
    }

    #[test]
    fn positions_from_another_seasons_log_are_said() {
        let dir = tempfile::tempdir().unwrap();
        for (season, lat) in [("summer", "100000"), ("winter", "200000")] {
            let rows: Vec<String> = (0..5).map(|k| format!("53800{k}0,{lat},0,0,0,0")).collect();
            let rows: Vec<&str> = rows.iter().map(String::as_str).collect();
            std::fs::write(
                dir.path().join(format!("{season}.csv")),
                gps_text(&rows, "\n"),
            )
            .unwrap();
        }
        let opts = NordlandOptions {
            frame_set: FrameSet::Fps1,
            alignment: GpsAlignment::Row,
            gps_season: Some("summer".into()),
            standardise: false,
        };
        let (p, rep) = season_positions(dir.path(), "winter", &opts).unwrap();
        assert_eq!(p.data[[0, 0]], 1.0);
        assert!(
            rep.iter().any(|r| r
                .message
                .contains("winter's positions are summer's GPS log")),
            "{rep:?}"
        );
        let own = NordlandOptions {
            gps_season: None,
            ..opts.clone()
        };
        assert_eq!(
            season_positions(dir.path(), "winter", &own).unwrap().0.data[[0, 0]],
            2.0
        );
        let bad = NordlandOptions {
            gps_season: Some("monsoon".into()),
            ..opts
        };
        assert!(season_positions(dir.path(), "winter", &bad)
            .unwrap_err()
            .to_string()
            .contains("monsoon"));
    }

    #[test]
    fn standardiser_matches_hand_computation() {
        let p = Positions::from_rows(
            &[[0.0, 10.0], [1.0, 20.0], [3.0, 40.0]],
            PositionUnit::Degrees,
        )
        .unwrap();
        let s = GpsStandardiser::fit(&p).unwrap();
        let z = s.apply(&p).unwrap();
        assert_eq!(z.unit, PositionUnit::Standardised);
        // lat scaled: -1, -1/3, 1 → mean -1/9.
        let scaled = [-1.0, -1.0 / 3.0, 1.0];
        let mean = scaled.iter().sum::<f64>() / 3.0;
        let std = (scaled.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / 3.0).sqrt();
        for (k, v) in scaled.iter().enumerate() {
            assert!((z.data[[k, 0]] - (v - mean) / std).abs() < 1e-12);
        }
        // The fitted data has zero mean and unit variance in each column.
        for c in 0..2 {
            let col = z.data.column(c);
            assert!(col.mean().unwrap().abs() < 1e-12);
            assert!((col.var(0.0) - 1.0).abs() < 1e-12);
        }
        // Another season uses summer's transform, not its own.
        let q = Positions::from_rows(&[[3.0, 40.0]], PositionUnit::Degrees).unwrap();
        assert!((s.apply(&q).unwrap().data[[0, 0]] - z.data[[2, 0]]).abs() < 1e-12);
    }

    #[test]
    fn mirror_layout_loads_and_every_gap_or_extra_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let root = fixtures::nordland_64x32(dir.path());
        let gps = fixtures::nordland_gps(dir.path(), 40);
        let opts = NordlandOptions::default();
        let t = load(NAME_64X32, &root, Some(&gps), "summer", true, &opts).unwrap();
        assert_eq!(t.len(), 3_576);
        assert_eq!(t.frame_ids[0], "images-00010");
        let p = t.positions.as_ref().unwrap();
        // 40 GPS rows: frame 10 is row 9, frame 40 row 39, later frames padded.
        assert!((p.data[[0, 0]] - fixtures::gps_lat(9)).abs() < 1e-12);
        assert!((p.data[[100, 0]] - fixtures::gps_lat(39)).abs() < 1e-12);
        assert!(t.repairs.iter().any(|r| r.kind == RepairKind::TailPadded));
        // The paper's set needs frames the mirror does not have.
        let paper = NordlandOptions {
            frame_set: FrameSet::Fps01,
            ..NordlandOptions::default()
        };
        let e = load(NAME_64X32, &root, Some(&gps), "summer", false, &paper).unwrap_err();
        assert!(e.to_string().contains("images-00001"), "{e}");
        // A missing frame, and an extra one, are errors naming the file.
        std::fs::remove_file(root.join("winter/images-01230.png")).unwrap();
        let e = load(NAME_64X32, &root, Some(&gps), "winter", true, &opts).unwrap_err();
        assert!(e.to_string().contains("images-01230"), "{e}");
        std::fs::write(
            root.join("summer/images-00011.png"),
            fixtures::png_bytes(64, 32),
        )
        .unwrap();
        let e = load(NAME_64X32, &root, Some(&gps), "summer", true, &opts).unwrap_err();
        assert!(matches!(e, Error::UnexpectedFrames { .. }), "{e}");
        let e = load(NAME_64X32, &root, Some(&gps), "fall", true, &opts).unwrap_err();
        assert!(e.to_string().contains("summer, winter"), "{e}");
    }

    #[test]
    fn loads_without_gps_with_a_notice() {
        let dir = tempfile::tempdir().unwrap();
        let root = fixtures::nordland_64x32(dir.path());
        let t = load(
            NAME_64X32,
            &root,
            None,
            "winter",
            true,
            &NordlandOptions::default(),
        )
        .unwrap();
        assert!(t.positions.is_none());
        assert_eq!(t.repairs[0].kind, RepairKind::Notice);
    }
}
