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

mod gps;

pub use gps::{
    read_gps, read_seqnet_subset, GpsAlignment, GpsLog, GpsRow, GpsStandardiser, SeqNetEntry,
    GPS_HEADER, GPS_ROWS, SEQNET_SUBSET_FILE, SUMMER_FIRST_ROW_FRAME,
};

use crate::error::{Error, Result};
use crate::frames;
use crate::traversal::{Positions, Repair, RepairKind, Traversal};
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

#[cfg(test)]
mod tests;
