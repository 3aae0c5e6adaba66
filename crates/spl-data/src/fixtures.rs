//! Small synthetic datasets in the real layouts, for tests (this crate's and
//! other crates'). Everything is generated here, so the fixtures come with
//! the code that made them.
//!
//! PNGs are valid, decodable RGB images. JPEGs are header-only stubs (SOI,
//! JFIF, SOF0, EOI): [`crate::frames::image_info`] reads them, a JPEG decoder
//! will not.

mod images;

pub use images::{jpeg_bytes, png_bytes};

use std::path::{Path, PathBuf};

fn write(path: &Path, bytes: &[u8]) {
    if let Some(p) = path.parent() {
        std::fs::create_dir_all(p).expect("create fixture folder");
    }
    std::fs::write(path, bytes).expect("write fixture file");
}

/// `dir/gardens_point` with `frames` JPEG stubs per traversal (the real
/// sizes) and the 200-row positions file. Returns the dataset folder.
pub fn gardens_point(dir: &Path, frames: usize) -> PathBuf {
    let root = dir.join(crate::gardens_point::NAME);
    for t in crate::gardens_point::TRAVERSALS {
        let (w, h) = crate::gardens_point::expected_size(t).unwrap();
        let jpg = jpeg_bytes(w, h);
        for i in 0..frames {
            write(&root.join(t).join(format!("Image{i:03}.jpg")), &jpg);
        }
    }
    let n = crate::gardens_point::FRAMES;
    let csv: Vec<String> = (0..n)
        .map(|i| {
            format!(
                "{:.6},{:.6}",
                i as f64 / n as f64,
                1.0 - i as f64 / n as f64
            )
        })
        .collect();
    write(
        &root.join(crate::gardens_point::POSITIONS_FILE),
        csv.join("\n").as_bytes(),
    );
    root
}

/// `dir/nordland_64x32` with the mirror's 3,576 frames per season (64×32
/// PNGs). Returns the dataset folder.
pub fn nordland_64x32(dir: &Path) -> PathBuf {
    let root = dir.join(crate::nordland::NAME_64X32);
    let png = png_bytes(64, 32);
    for s in crate::nordland::SEASONS_64X32 {
        for n in crate::nordland::FrameSet::Fps01Mirror.frame_numbers() {
            write(
                &root
                    .join(s)
                    .join(format!("{}.png", crate::nordland::frame_stem(n))),
                &png,
            );
        }
    }
    root
}

/// Latitude (degrees) of row `i` of the [`nordland_gps`] fixture.
pub fn gps_lat(i: usize) -> f64 {
    (6_343_674 + i as i64) as f64 / 1e5
}

/// `dir/nordland_gps` with `rows` rows per season, one per second from
/// 05:38:00; summer with CR line ends (as upstream), fall CRLF, the others
/// LF. Returns the dataset folder.
pub fn nordland_gps(dir: &Path, rows: usize) -> PathBuf {
    let root = dir.join(crate::nordland::NAME_GPS);
    for (k, s) in crate::nordland::SEASONS.iter().enumerate() {
        let eol = match k {
            0 => "\r",
            1 => "\r\n",
            _ => "\n",
        };
        let mut text = crate::nordland::GPS_HEADER.join(",");
        for i in 0..rows {
            let t = 5 * 3600 + 38 * 60 + i;
            let tid = (t / 3600) * 1_000_000 + ((t / 60) % 60) * 10_000 + (t % 60) * 100;
            text.push_str(eol);
            text.push_str(&format!(
                "{tid},{},{},0,0,100",
                6_343_674 + i + k,
                1_040_070 + 2 * i
            ));
        }
        write(&root.join(format!("{s}.csv")), text.as_bytes());
    }
    root
}

const OXFORD_T0: i64 = 1_418_132_416_000_000;
const METRES_PER_DEGREE_LAT: f64 = 111_195.0;

/// Latitude of INS sample `k` of an [`oxford_run`] fixture driven at
/// `speed_mps` (50 Hz samples, due north).
pub fn oxford_lat(k: usize, speed_mps: f64) -> f64 {
    51.75 + k as f64 * speed_mps * 0.02 / METRES_PER_DEGREE_LAT
}

/// `dir/oxford_robotcar/<run>` with `frames` centre images at 16 Hz (8×6
/// PNGs), `stereo.timestamps` (10 frames a chunk) and a 50 Hz `ins.csv`
/// driving due north at `speed_mps`. Returns the dataset folder.
pub fn oxford_run(dir: &Path, run: &str, frames: usize, speed_mps: f64) -> PathBuf {
    let root = dir.join(crate::oxford::NAME);
    let run_dir = root.join(run);
    let png = png_bytes(8, 6);
    let mut ts = String::new();
    for i in 0..frames {
        let t = OXFORD_T0 + 10_000 + 62_500 * i as i64;
        ts.push_str(&format!("{t} {}\n", 1 + i / 10));
        write(
            &run_dir.join("stereo/centre").join(format!("{t}.png")),
            &png,
        );
    }
    write(&run_dir.join("stereo.timestamps"), ts.as_bytes());
    let mut ins = String::from(
        "timestamp,ins_status,latitude,longitude,altitude,northing,easting,down,utm_zone,velocity_north,velocity_east,velocity_down,roll,pitch,yaw\n",
    );
    let samples = (62_500 * frames as i64 + 40_000) / 20_000 + 2;
    for k in 0..samples as usize {
        let t = OXFORD_T0 + 20_000 * k as i64;
        ins.push_str(&format!(
            "{t},INS_SOLUTION_GOOD,{:.10},-1.2500000000,100.0,0,0,0,30U,{speed_mps},0,0,0,0,0\n",
            oxford_lat(k, speed_mps)
        ));
    }
    write(&run_dir.join("gps/ins.csv"), ins.as_bytes());
    root
}

/// `dir/st_lucia/<traversal>` with `frames` extracted frames (8×6 PNGs,
/// `00001.png` …) and `gps_rows` lines of `fGPS.txt` (positive latitudes, as
/// upstream). Returns the dataset folder.
pub fn st_lucia(dir: &Path, traversal: &str, frames: usize, gps_rows: usize) -> PathBuf {
    let root = dir.join(crate::st_lucia::NAME);
    let t = root.join(traversal);
    let png = png_bytes(8, 6);
    for i in 0..frames {
        write(
            &t.join(crate::st_lucia::FRAMES_DIR)
                .join(format!("{:05}.png", i + 1)),
            &png,
        );
    }
    let gps: Vec<String> = (0..gps_rows)
        .map(|i| format!("{:.7},{:.7}", 27.4975 + i as f64 * 1e-5, 153.0137))
        .collect();
    write(
        &t.join(crate::st_lucia::GPS_FILE),
        (gps.join("\n") + "\n").as_bytes(),
    );
    root
}
