//! St Lucia Multiple Times of Day: ten drives around the St Lucia suburb
//! (Brisbane), 640×480 webcam at 15 fps with one GPS fix per video frame.
//!
//! Not in the offline mirror. The public release (QUT) ships per traversal a
//! video `webcam_video.avi` and `fGPS.txt` (`lat,lon` per video frame,
//! latitude written without its minus sign). Frames must be extracted first,
//! e.g. `ffmpeg -i webcam_video.avi -frames:v 4000 frames/%05d.png`, into this
//! layout under the dataset folder (e.g. `data/cache/st_lucia/`):
//!
//! ```text
//! <traversal>/frames/00001.png …     one image per video frame, numbered consecutively
//! <traversal>/fGPS.txt               `lat,lon` per video frame
//! ```
//!
//! The paper uses the first 4,000 frames of each traversal, reference
//! `190809_0845`, and a 20 m tolerance (the traversals differ in speed, so
//! ground truth is by position, not by frame index).

use crate::error::{Error, Result};
use crate::frames;
use crate::text;
use crate::traversal::{PositionUnit, Positions, Repair, RepairKind, Traversal};
use std::path::Path;

/// Dataset name.
pub const NAME: &str = "st_lucia";
/// The ten traversals (`DDMMYY_HHMM`).
pub const TRAVERSALS: [&str; 10] = [
    "100909_0845",
    "100909_1000",
    "100909_1210",
    "100909_1410",
    "110909_1545",
    "180809_1545",
    "190809_0845",
    "190809_1410",
    "210809_1000",
    "210809_1210",
];
/// The reference traversal of the paper.
pub const REFERENCE: &str = "190809_0845";
/// The paper's eight query traversals (its St Lucia table).
pub const QUERIES: [&str; 8] = [
    "100909_1000",
    "100909_1210",
    "100909_1410",
    "110909_1545",
    "180809_1545",
    "190809_1410",
    "210809_1000",
    "210809_1210",
];
/// Frames used per traversal.
pub const FRAMES: usize = 4_000;
/// Ground-truth tolerance, metres.
pub const TOLERANCE_M: f64 = 20.0;
/// Video frame rate.
pub const FPS: f64 = 15.0;
/// The GPS file of a traversal.
pub const GPS_FILE: &str = "fGPS.txt";
/// The extracted frames' folder of a traversal.
pub const FRAMES_DIR: &str = "frames";

/// Reads `fGPS.txt`: `lat,lon` per line, any line ending. Positive latitudes
/// are made negative (St Lucia is at 27.5° S; the file omits the sign) and a
/// repair says so; a file mixing signs is an error naming the first line
/// that differs.
pub fn read_fgps(path: &Path) -> Result<(Vec<[f64; 2]>, Vec<Repair>)> {
    let text = text::read_text(path)?;
    let (lines, _) = text::split_lines(&text);
    let last = lines
        .iter()
        .rposition(|l| !l.trim().is_empty())
        .map_or(0, |k| k + 1);
    let mut rows = Vec::with_capacity(last);
    let mut first_sign: Option<bool> = None;
    for (i, line) in lines[..last].iter().enumerate() {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != 2 {
            return Err(Error::parse(
                path,
                i + 1,
                format!("expected `lat,lon`, found `{line}`"),
            ));
        }
        let num = |s: &str, what: &str| {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| Error::parse(path, i + 1, format!("{what} `{s}` is not a number")))
        };
        let (lat, lon) = (num(f[0], "latitude")?, num(f[1], "longitude")?);
        if lat.abs() > 90.0 || lon.abs() > 180.0 {
            return Err(Error::parse(
                path,
                i + 1,
                format!("lat/lon {lat}, {lon} out of range"),
            ));
        }
        let positive = lat > 0.0;
        match first_sign {
            None => first_sign = Some(positive),
            Some(s) if s != positive => {
                return Err(Error::parse(
                    path,
                    i + 1,
                    format!("latitude {lat} has a different sign from the lines before it"),
                ))
            }
            _ => {}
        }
        rows.push([lat, lon]);
    }
    if rows.is_empty() {
        return Err(Error::layout(path, "no GPS rows"));
    }
    let mut repairs = Vec::new();
    if first_sign == Some(true) {
        for r in &mut rows {
            r[0] = -r[0];
        }
        repairs.push(Repair {
            kind: RepairKind::SignRestored,
            file: path.to_path_buf(),
            line: None,
            message: format!(
                "all {} latitudes were positive; made negative (southern hemisphere)",
                rows.len()
            ),
        });
    }
    Ok((rows, repairs))
}

/// Loads the first `frames` frames (the paper: [`FRAMES`]) of a traversal
/// from the dataset folder `root`.
///
/// The frame folder must be numbered without gaps from its first file (a gap
/// is [`Error::MissingFrames`]); it and `fGPS.txt` must both have at least
/// `frames` entries; frame `k` takes GPS line `k`.
pub fn load(root: &Path, traversal: &str, frames: usize) -> Result<Traversal> {
    if !TRAVERSALS.contains(&traversal) && !root.join(traversal).is_dir() {
        return Err(Error::Unknown {
            kind: "St Lucia traversal",
            name: traversal.to_string(),
            known: TRAVERSALS.iter().map(|s| s.to_string()).collect(),
        });
    }
    let dir = root.join(traversal);
    let img_dir = dir.join(FRAMES_DIR);
    let images = spl_core::images::list_images(&img_dir)?;
    let stems: Vec<String> = images.iter().map(|p| frames::file_stem(p)).collect();
    let gaps = frames::numbering_gaps(&stems);
    if !gaps.is_empty() {
        return Err(Error::MissingFrames {
            dir: img_dir,
            expected: stems.len() + gaps.len(),
            missing: gaps,
        });
    }
    if images.len() < frames {
        return Err(Error::LengthMismatch {
            what: format!("{NAME}/{traversal}: first {frames} frames"),
            left: "requested".into(),
            left_len: frames,
            right: img_dir.display().to_string(),
            right_len: images.len(),
        });
    }
    let gps_path = dir.join(GPS_FILE);
    let (rows, repairs) = read_fgps(&gps_path)?;
    if rows.len() < frames {
        return Err(Error::LengthMismatch {
            what: format!("{NAME}/{traversal}: first {frames} frames"),
            left: "requested".into(),
            left_len: frames,
            right: gps_path.display().to_string(),
            right_len: rows.len(),
        });
    }
    let mut repairs = repairs;
    if rows.len() != images.len() {
        repairs.push(Repair {
            kind: RepairKind::Notice,
            file: gps_path.clone(),
            line: None,
            message: format!(
                "{} GPS rows for {} extracted frames; the first {frames} of each are used, frame k with row k",
                rows.len(),
                images.len()
            ),
        });
    }
    Traversal::new(
        NAME,
        traversal,
        images[..frames].to_vec(),
        stems[..frames].to_vec(),
        Some(Positions::from_rows(
            &rows[..frames],
            PositionUnit::Degrees,
        )?),
        repairs,
    )
}

#[cfg(test)]
mod tests;
