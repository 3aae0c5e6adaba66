//! Oxford RobotCar: the paper's three traversals, centre Bumblebee XB3
//! images with positions from GPS/INS synchronised by timestamp.
//!
//! Not in the offline mirror. Layout of one run, as the RobotCar download
//! and SDK (`ori-mrg/robotcar-dataset-sdk`) lay it out, under the dataset
//! folder (e.g. `data/cache/oxford_robotcar/`):
//!
//! ```text
//! <run>/stereo.timestamps          `<timestamp µs> <chunk>` per line (also accepted: <run>/stereo/stereo.timestamps)
//! <run>/stereo/centre/<timestamp>.png   1280×960 raw Bayer (GBRG), not undistorted
//! <run>/gps/ins.csv                 timestamp,ins_status,latitude,longitude,altitude,northing,easting,down,utm_zone,…
//! <run>/gps/gps.csv                 timestamp,number_satellites,latitude,longitude,altitude,…
//! ```
//!
//! Timestamps are UNIX microseconds. Images of chunks that were not
//! downloaded are left out and reported (the SDK's `play_images.py` skips them
//! the same way). Positions: INS (50 Hz) when present, else GPS; each image
//! takes the nearest sample or the linear interpolation between the two
//! bracketing samples ([`PoseSync`]); an interior gap wider than
//! `max_gap_s` is an error, frames before the first or after the last sample
//! are left out and reported. INS rows whose `ins_status` is not
//! `INS_SOLUTION_GOOD` are not used (reported).
//!
//! The paper uses "1,000 temporally synchronized frames" of each run but does
//! not say which. [`Selection::Distance`] samples the reference run at a fixed
//! spacing along its track, and [`synchronise`] picks, for every reference
//! frame, the query frame nearest in position, so that frame `i` is the same
//! place in all three runs and frame tolerances apply as on the other
//! datasets. The default spacing (2 m, so 1,000 frames cover ≈ 2 km) is our
//! choice, not the paper's.
//!
//! The camera images are raw Bayer PNGs: demosaic (GBRG) before feature
//! extraction; that is the encoder's job, not this loader's.

use crate::error::{Error, Result};
use crate::geo::LocalProjection;
use crate::text;
use crate::traversal::{PositionUnit, Positions, Repair, RepairKind, Traversal};
use std::path::{Path, PathBuf};

/// Dataset name.
pub const NAME: &str = "oxford_robotcar";
/// The paper's runs with their condition names: (run, alias).
pub const RUNS: [(&str, &str); 3] = [
    ("2014-12-09-13-21-02", "overcast"),
    ("2015-05-19-14-06-38", "sunlight"),
    ("2014-12-10-18-10-50", "night"),
];
/// The training (reference) run: overcast.
pub const REFERENCE: &str = "2014-12-09-13-21-02";
/// Frames per run in the paper.
pub const FRAMES: usize = 1_000;

/// The run folder name for a run name or alias (`overcast`, `sunlight`,
/// `night`).
pub fn run_name(name: &str) -> Result<&'static str> {
    RUNS.iter()
        .find(|(r, a)| *r == name || *a == name)
        .map(|(r, _)| *r)
        .ok_or_else(|| Error::Unknown {
            kind: "Oxford RobotCar run",
            name: name.to_string(),
            known: RUNS.iter().map(|(r, a)| format!("{r} ({a})")).collect(),
        })
}

/// One line of `stereo.timestamps`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ImageStamp {
    /// UNIX time, µs; also the image's file stem.
    pub timestamp_us: i64,
    /// The download chunk the image is in.
    pub chunk: u32,
}

/// Reads a camera timestamps file (`<timestamp> <chunk>` per line, any line
/// ending). Timestamps must be strictly increasing.
pub fn read_timestamps(path: &Path) -> Result<Vec<ImageStamp>> {
    let text = text::read_text(path)?;
    let (lines, _) = text::split_lines(&text);
    let mut out: Vec<ImageStamp> = Vec::with_capacity(lines.len());
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let mut f = line.split_whitespace();
        let (Some(ts), Some(ch), None) = (f.next(), f.next(), f.next()) else {
            return Err(Error::parse(
                path,
                i + 1,
                format!("expected `<timestamp> <chunk>`, found `{line}`"),
            ));
        };
        let timestamp_us = ts.parse::<i64>().map_err(|_| {
            Error::parse(path, i + 1, format!("timestamp `{ts}` is not an integer"))
        })?;
        let chunk = ch
            .parse::<u32>()
            .map_err(|_| Error::parse(path, i + 1, format!("chunk `{ch}` is not an integer")))?;
        if let Some(prev) = out.last() {
            if timestamp_us <= prev.timestamp_us {
                return Err(Error::parse(
                    path,
                    i + 1,
                    format!(
                        "timestamp {timestamp_us} is not after the previous one ({})",
                        prev.timestamp_us
                    ),
                ));
            }
        }
        out.push(ImageStamp {
            timestamp_us,
            chunk,
        });
    }
    if out.is_empty() {
        return Err(Error::layout(path, "no timestamps"));
    }
    Ok(out)
}

/// One GPS/INS position sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseSample {
    /// UNIX time, µs.
    pub timestamp_us: i64,
    /// Latitude, degrees.
    pub lat: f64,
    /// Longitude, degrees.
    pub lon: f64,
}

/// Reads `gps.csv` or `ins.csv` by its header (`timestamp`, `latitude`,
/// `longitude` columns required; `ins_status` used when present). Rows that
/// do not parse are errors naming the line; INS rows not
/// `INS_SOLUTION_GOOD` are dropped and reported; timestamps must increase.
pub fn read_poses(path: &Path) -> Result<(Vec<PoseSample>, Vec<Repair>)> {
    let text = text::read_text(path)?;
    let (lines, _) = text::split_lines(&text);
    let header: Vec<&str> = lines
        .first()
        .ok_or_else(|| Error::layout(path, "empty file"))?
        .split(',')
        .map(str::trim)
        .collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let (Some(ct), Some(clat), Some(clon)) = (col("timestamp"), col("latitude"), col("longitude"))
    else {
        return Err(Error::parse(
            path,
            1,
            format!(
                "header must name timestamp, latitude and longitude; found `{}`",
                lines[0]
            ),
        ));
    };
    let cstatus = col("ins_status");
    let mut out: Vec<PoseSample> = Vec::with_capacity(lines.len());
    let mut dropped = Vec::new();
    for (i, line) in lines.iter().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != header.len() {
            return Err(Error::parse(
                path,
                i + 1,
                format!(
                    "expected {} fields, found {}: `{line}`",
                    header.len(),
                    f.len()
                ),
            ));
        }
        if let Some(cs) = cstatus {
            if f[cs] != "INS_SOLUTION_GOOD" {
                dropped.push(i + 1);
                continue;
            }
        }
        let t = f[ct].parse::<i64>().map_err(|_| {
            Error::parse(
                path,
                i + 1,
                format!("timestamp `{}` is not an integer", f[ct]),
            )
        })?;
        let num = |c: usize, what: &str| {
            f[c].parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    Error::parse(path, i + 1, format!("{what} `{}` is not a number", f[c]))
                })
        };
        let (lat, lon) = (num(clat, "latitude")?, num(clon, "longitude")?);
        if lat.abs() > 90.0 || lon.abs() > 180.0 {
            return Err(Error::parse(
                path,
                i + 1,
                format!("latitude/longitude {lat}, {lon} out of range"),
            ));
        }
        if let Some(prev) = out.last() {
            if t <= prev.timestamp_us {
                return Err(Error::parse(
                    path,
                    i + 1,
                    format!("timestamp {t} is not after the previous one"),
                ));
            }
        }
        out.push(PoseSample {
            timestamp_us: t,
            lat,
            lon,
        });
    }
    let mut repairs = Vec::new();
    if !dropped.is_empty() {
        repairs.push(Repair {
            kind: RepairKind::DroppedSamples,
            file: path.to_path_buf(),
            line: dropped.first().copied(),
            message: format!(
                "{} INS rows are not INS_SOLUTION_GOOD and were not used (first at line {}, last at line {})",
                dropped.len(),
                dropped[0],
                dropped[dropped.len() - 1]
            ),
        });
    }
    if out.is_empty() {
        return Err(Error::layout(path, "no usable position samples"));
    }
    Ok((out, repairs))
}

/// How an image timestamp gets a position.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PoseSync {
    /// The sample nearest in time.
    Nearest,
    /// Linear interpolation between the two bracketing samples.
    #[default]
    Interpolate,
}

/// Which pose file to read.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PoseSource {
    /// `ins.csv` when present, else `gps.csv`.
    #[default]
    Auto,
    /// `gps/ins.csv`.
    Ins,
    /// `gps/gps.csv`.
    Gps,
}

/// Which frames of a run to keep.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Selection {
    /// Every frame with an image and a position.
    #[default]
    All,
    /// The first `n`.
    First(usize),
    /// From the first frame on, one frame each time the vehicle has moved
    /// `spacing_m` from the last frame kept, until `count` frames.
    Distance {
        /// Metres between kept frames.
        spacing_m: f64,
        /// Frames to keep.
        count: usize,
    },
}

/// Options of [`load`].
#[derive(Clone, Debug)]
pub struct OxfordOptions {
    /// Pose file.
    pub source: PoseSource,
    /// Timestamp synchronisation.
    pub sync: PoseSync,
    /// Largest time from an image to its pose sample (nearest) or between the
    /// bracketing samples (interpolate), seconds.
    pub max_gap_s: f64,
    /// Frames to keep.
    pub selection: Selection,
}

impl Default for OxfordOptions {
    fn default() -> Self {
        OxfordOptions {
            source: PoseSource::Auto,
            sync: PoseSync::Interpolate,
            max_gap_s: 1.0,
            selection: Selection::All,
        }
    }
}

impl OxfordOptions {
    /// Our reading of the paper's setting for the reference run: 1,000 frames
    /// 2 m apart (the paper does not give the spacing).
    pub fn paper_reference() -> Self {
        OxfordOptions {
            selection: Selection::Distance {
                spacing_m: 2.0,
                count: FRAMES,
            },
            ..OxfordOptions::default()
        }
    }
}

fn timestamps_path(run_dir: &Path) -> Result<PathBuf> {
    for p in [
        run_dir.join("stereo.timestamps"),
        run_dir.join("stereo").join("stereo.timestamps"),
    ] {
        if p.is_file() {
            return Ok(p);
        }
    }
    Err(Error::layout(
        run_dir,
        "no stereo.timestamps (expected <run>/stereo.timestamps or <run>/stereo/stereo.timestamps)",
    ))
}

/// Positions of `times` from `samples`; `None` where a time is before the
/// first or after the last sample. An interior gap wider than `max_gap_us` is
/// an error naming the time.
fn sync_poses(
    samples: &[PoseSample],
    times: &[i64],
    sync: PoseSync,
    max_gap_us: i64,
    pose_path: &Path,
) -> Result<(Vec<Option<[f64; 2]>>, i64)> {
    let mut out = Vec::with_capacity(times.len());
    let mut worst = 0i64;
    let (first, last) = (
        samples[0].timestamp_us,
        samples[samples.len() - 1].timestamp_us,
    );
    for &t in times {
        if t < first || t > last {
            out.push(None);
            continue;
        }
        let i = samples.partition_point(|s| s.timestamp_us < t);
        if samples[i].timestamp_us == t {
            out.push(Some([samples[i].lat, samples[i].lon]));
            continue;
        }
        let (a, b) = (&samples[i - 1], &samples[i]);
        let gap = match sync {
            PoseSync::Nearest => (t - a.timestamp_us).min(b.timestamp_us - t),
            PoseSync::Interpolate => b.timestamp_us - a.timestamp_us,
        };
        if gap > max_gap_us {
            return Err(Error::layout(
                pose_path,
                format!(
                    "image {t}: the pose samples around it ({} and {}) are {:.3} s apart, more than max_gap_s = {:.3}",
                    a.timestamp_us,
                    b.timestamp_us,
                    (b.timestamp_us - a.timestamp_us) as f64 / 1e6,
                    max_gap_us as f64 / 1e6
                ),
            ));
        }
        worst = worst.max(gap);
        out.push(Some(match sync {
            PoseSync::Nearest => {
                if t - a.timestamp_us <= b.timestamp_us - t {
                    [a.lat, a.lon]
                } else {
                    [b.lat, b.lon]
                }
            }
            PoseSync::Interpolate => {
                let w = (t - a.timestamp_us) as f64 / (b.timestamp_us - a.timestamp_us) as f64;
                [a.lat + w * (b.lat - a.lat), a.lon + w * (b.lon - a.lon)]
            }
        }));
    }
    Ok((out, worst))
}

/// Loads one run from the dataset folder `root` (holding `<run>/…`).
pub fn load(root: &Path, run: &str, opts: &OxfordOptions) -> Result<Traversal> {
    if opts.max_gap_s.is_nan() || opts.max_gap_s <= 0.0 {
        return Err(Error::param("max_gap_s", opts.max_gap_s, "must be > 0"));
    }
    let run = run_name(run).map(str::to_string).or_else(|e| {
        // Any other run folder that exists is fine too (the SDK has 100+).
        if root.join(run).is_dir() {
            Ok(run.to_string())
        } else {
            Err(e)
        }
    })?;
    let run_dir = root.join(&run);
    if !run_dir.is_dir() {
        return Err(Error::layout(&run_dir, "run folder missing"));
    }
    let ts_path = timestamps_path(&run_dir)?;
    let stamps = read_timestamps(&ts_path)?;
    let img_dir = run_dir.join("stereo").join("centre");
    if !img_dir.is_dir() {
        return Err(Error::layout(&img_dir, "missing (centre camera images)"));
    }
    let mut repairs = Vec::new();

    // Images present, grouped report of the absent ones by chunk.
    let mut present = Vec::with_capacity(stamps.len());
    let mut absent_chunks: std::collections::BTreeMap<u32, usize> = Default::default();
    for s in &stamps {
        let p = img_dir.join(format!("{}.png", s.timestamp_us));
        if p.is_file() {
            present.push((*s, p));
        } else {
            *absent_chunks.entry(s.chunk).or_default() += 1;
        }
    }
    if present.is_empty() {
        return Err(Error::MissingFrames {
            dir: img_dir,
            expected: stamps.len(),
            missing: stamps
                .iter()
                .take(10)
                .map(|s| format!("{}.png", s.timestamp_us))
                .collect(),
        });
    }
    if !absent_chunks.is_empty() {
        let total: usize = absent_chunks.values().sum();
        repairs.push(Repair {
            kind: RepairKind::SkippedFrames,
            file: ts_path.clone(),
            line: None,
            message: format!(
                "{total} of {} listed images are absent and were left out (chunk: count {})",
                stamps.len(),
                absent_chunks
                    .iter()
                    .map(|(c, n)| format!("{c}: {n}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        });
    }

    // Poses.
    let gps_dir = run_dir.join("gps");
    let pose_path = match opts.source {
        PoseSource::Ins => gps_dir.join("ins.csv"),
        PoseSource::Gps => gps_dir.join("gps.csv"),
        PoseSource::Auto => {
            if gps_dir.join("ins.csv").is_file() {
                gps_dir.join("ins.csv")
            } else {
                gps_dir.join("gps.csv")
            }
        }
    };
    if !pose_path.is_file() {
        return Err(Error::layout(&pose_path, "missing (GPS/INS positions)"));
    }
    let (samples, prep) = read_poses(&pose_path)?;
    repairs.extend(prep);
    let times: Vec<i64> = present.iter().map(|(s, _)| s.timestamp_us).collect();
    let max_gap_us = (opts.max_gap_s * 1e6).round() as i64;
    let (pos, worst) = sync_poses(&samples, &times, opts.sync, max_gap_us, &pose_path)?;
    let outside: Vec<usize> = (0..pos.len()).filter(|&k| pos[k].is_none()).collect();
    if !outside.is_empty() {
        repairs.push(Repair {
            kind: RepairKind::SkippedFrames,
            file: pose_path.clone(),
            line: None,
            message: format!(
                "{} images lie outside the pose samples' time span ({}…{}) and were left out",
                outside.len(),
                samples[0].timestamp_us,
                samples[samples.len() - 1].timestamp_us
            ),
        });
    }
    let mut images = Vec::new();
    let mut ids = Vec::new();
    let mut rows = Vec::new();
    for ((s, p), q) in present.into_iter().zip(pos) {
        if let Some(q) = q {
            images.push(p);
            ids.push(s.timestamp_us.to_string());
            rows.push(q);
        }
    }
    if rows.is_empty() {
        return Err(Error::layout(
            &pose_path,
            "no image falls inside the pose samples' time span",
        ));
    }
    repairs.push(Repair {
        kind: RepairKind::Synchronised,
        file: pose_path.clone(),
        line: None,
        message: format!(
            "{} image timestamps synchronised with {} samples ({:?}); widest gap used {:.3} s",
            rows.len(),
            samples.len(),
            opts.sync,
            worst as f64 / 1e6
        ),
    });
    let full = Traversal::new(
        NAME,
        run.clone(),
        images,
        ids,
        Some(Positions::from_rows(&rows, PositionUnit::Degrees)?),
        repairs,
    )?;
    select(full, opts.selection)
}

fn select(t: Traversal, selection: Selection) -> Result<Traversal> {
    match selection {
        Selection::All => Ok(t),
        Selection::First(n) => t.first(n),
        Selection::Distance { spacing_m, count } => {
            if spacing_m.is_nan() || spacing_m <= 0.0 || count == 0 {
                return Err(Error::param(
                    "selection",
                    format!("spacing {spacing_m} m, count {count}"),
                    "need spacing > 0 and count > 0",
                ));
            }
            let p = t
                .positions
                .as_ref()
                .expect("oxford traversals have positions");
            let mut keep = vec![0usize];
            for k in 1..t.len() {
                if keep.len() == count {
                    break;
                }
                if p.distance_m(*keep.last().unwrap(), p, k)? >= spacing_m {
                    keep.push(k);
                }
            }
            if keep.len() < count {
                return Err(Error::LengthMismatch {
                    what: format!(
                        "{}/{}: {count} frames {spacing_m} m apart",
                        t.dataset, t.name
                    ),
                    left: "requested".into(),
                    left_len: count,
                    right: "available".into(),
                    right_len: keep.len(),
                });
            }
            let mut out = t.select(&keep)?;
            out.repairs.push(Repair {
                kind: RepairKind::Notice,
                file: PathBuf::from(&out.name),
                line: None,
                message: format!(
                    "kept {count} of {} frames, one every {spacing_m} m",
                    t.len()
                ),
            });
            Ok(out)
        }
    }
}

/// For every frame of `reference`, the frame of `query` nearest in position,
/// so that the result corresponds to `reference` frame by frame.
///
/// The search moves forward along the query (a window of `window` frames
/// from the last match, the first match searched over the whole query), so a
/// route that passes a place twice is not matched backwards. A reference
/// frame with no query frame within `max_dist_m` is an error naming it.
pub fn synchronise(
    reference: &Traversal,
    query: &Traversal,
    max_dist_m: f64,
    window: usize,
) -> Result<Traversal> {
    let (Some(rp), Some(qp)) = (&reference.positions, &query.positions) else {
        return Err(Error::param(
            "synchronise",
            "positions",
            "both traversals need positions",
        ));
    };
    if query.is_empty() || reference.is_empty() {
        return Err(Error::param(
            "synchronise",
            "frames",
            "both traversals need frames",
        ));
    }
    let proj = LocalProjection::fit(&[rp, qp])
        .ok_or_else(|| Error::param("synchronise", rp.unit, "positions must be in degrees"))?;
    let (rm, qm) = (rp.to_metres(&proj)?, qp.to_metres(&proj)?);
    let d = |i: usize, j: usize| rm.distance_m(i, &qm, j);
    let mut picks = Vec::with_capacity(reference.len());
    let mut dists = Vec::with_capacity(reference.len());
    let mut lo = 0usize;
    for i in 0..reference.len() {
        let hi = if i == 0 {
            query.len()
        } else {
            (lo + window + 1).min(query.len())
        };
        let mut best = (lo, f64::INFINITY);
        for j in lo..hi {
            let dj = d(i, j)?;
            if dj < best.1 {
                best = (j, dj);
            }
        }
        if best.1 > max_dist_m {
            return Err(Error::Misaligned {
                what: format!(
                    "{}/{} synchronised to {}/{}: nearest query frame within {} frames is {:.1} m away (max {max_dist_m} m)",
                    query.dataset, query.name, reference.dataset, reference.name, window, best.1
                ),
                index: i,
                left: reference.frame_ids[i].clone(),
                right: query.frame_ids[best.0].clone(),
            });
        }
        picks.push(best.0);
        dists.push(best.1);
        lo = best.0;
    }
    let mut out = query.select(&picks)?;
    let mut sorted = dists.clone();
    sorted.sort_by(f64::total_cmp);
    out.repairs.push(Repair {
        kind: RepairKind::Synchronised,
        file: PathBuf::from(&query.name),
        line: None,
        message: format!(
            "{} frames picked nearest to {}'s frames: median {:.2} m, max {:.2} m",
            picks.len(),
            reference.name,
            sorted[sorted.len() / 2],
            sorted[sorted.len() - 1]
        ),
    });
    Ok(out)
}

#[cfg(test)]
mod tests;
