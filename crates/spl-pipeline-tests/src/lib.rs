//! Helpers of the workspace's end-to-end test, `tests/pipeline.rs` at the
//! repository root: finding the release binaries that `cargo build --release
//! --workspace` made, running them with their output kept for the failure
//! message, building synthetic image traversals, and reading back the files
//! every tool writes (`.npy`, `matches.csv`, JSON).
//!
//! This crate links no libtorch and no tool's library: the test checks the
//! tools as a user runs them, through their command lines and their files.

use ndarray::Array2;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Every binary the pipeline runs.
pub const TOOLS: [&str; 7] = [
    "spl-extract",
    "spl-train",
    "spl-localize",
    "spl-match",
    "spl-eval",
    "spl-perturb",
    "spl",
];

/// The offline default encoder weights that `make weights` builds.
pub const DEFAULT_WEIGHTS: &str = "models/built/offline-imagenet-vgg16-netvlad8-gp-dayright.json";

/// The repository root (two levels above this crate).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .expect("the repository root exists")
}

/// The folder holding the binaries of the profile this test was built in:
/// the test executable is `target/<profile>/deps/pipeline-…`, the binaries
/// are in `target/<profile>/`. Panics, saying how to build them, when one
/// of [`TOOLS`] is missing.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test executable's path");
    let mut dir = exe
        .parent()
        .expect("the test executable's folder")
        .to_path_buf();
    if dir.file_name().is_some_and(|n| n == "deps") {
        dir.pop();
    }
    let missing: Vec<&str> = TOOLS
        .iter()
        .copied()
        .filter(|t| !dir.join(t).is_file())
        .collect();
    assert!(
        missing.is_empty(),
        "the binaries {missing:?} are not in {} (next to this test): run `cargo build --release --workspace` (or `make build`) first, then `cargo test --release --workspace`",
        dir.display()
    );
    dir
}

/// A command for one of the tools in [`bin_dir`].
pub fn tool(name: &str) -> Command {
    let mut c = Command::new(bin_dir().join(name));
    // Nothing from the caller's environment picks weights or data behind the
    // test's back; each test names what it uses.
    for var in ["SPL_WEIGHTS", "SPL_DATA_CACHE", "SPL_DATA_MIRROR"] {
        c.env_remove(var);
    }
    c
}

/// Copies every one of [`TOOLS`] into `dir` and returns `dir`: a run that
/// calls the tools more than once (`spl reproduce` twice, its stage keys
/// hashing each tool binary) then sees the same binaries even when a build
/// replaces those in the target folder meanwhile. The copies find libtorch
/// as the originals do (an absolute run path).
pub fn snapshot_tools(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).expect("create the tools folder");
    let from = bin_dir();
    for t in TOOLS {
        std::fs::copy(from.join(t), dir.join(t))
            .unwrap_or_else(|e| panic!("copying {} into {}: {e}", t, dir.display()));
    }
    dir.to_path_buf()
}

/// The command line of `c`, for messages.
pub fn shown(c: &Command) -> String {
    let mut s = c.get_program().to_string_lossy().into_owned();
    for a in c.get_args() {
        s.push(' ');
        s.push_str(&a.to_string_lossy());
    }
    s
}

/// Runs `c` to the end and panics with its command line, status, stdout and
/// stderr unless it succeeded. Returns its output.
pub fn run_ok(c: &mut Command) -> Output {
    let line = shown(c);
    let o = c
        .output()
        .unwrap_or_else(|e| panic!("could not start `{line}`: {e}"));
    assert!(
        o.status.success(),
        "`{line}` failed ({})\n--- stdout\n{}\n--- stderr\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// The offline default weights manifest; panics naming `make weights` when
/// it or its tensors are absent.
pub fn default_weights() -> PathBuf {
    let json = repo_root().join(DEFAULT_WEIGHTS);
    let tensors = json.with_extension("safetensors");
    assert!(
        json.is_file() && tensors.is_file(),
        "the offline default encoder weights {} (and its .safetensors) are missing: run `make weights` first",
        json.display()
    );
    json
}

/// A small deterministic hash (splitmix64), for fixture textures.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The image of place `place` as seen in `condition` (0 = the reference's
/// light): a coarse random colour texture of 5×5-pixel cells, seeded by the
/// place, so that places differ, with a little per-pixel noise of its own
/// in every condition (so that no 8×8 patch is constant: patch
/// normalisation needs contrast); a later condition darkens and tints it,
/// so that the same place stays alike.
pub fn place_image(place: usize, condition: u32, w: u32, h: u32) -> image::RgbImage {
    let gain = [1.0, 0.75, 0.55, 0.9][condition as usize % 4];
    let tint = [0.0, 12.0, -8.0, 20.0][condition as usize % 4];
    image::RgbImage::from_fn(w, h, |x, y| {
        let cell = ((x / 5) as u64) << 16 | (y / 5) as u64;
        let base = mix((place as u64) << 32 ^ cell);
        let pixel = u64::from(x) << 16 | u64::from(y);
        let noise = mix(base ^ ((u64::from(condition) + 1) << 40) ^ pixel);
        let px = |k: u32| {
            let v = ((base >> (8 * k)) & 0xFF) as f64;
            let n = ((noise >> (8 * k)) & 0x0F) as f64 - 7.5;
            (v * gain + tint + n).clamp(0.0, 255.0) as u8
        };
        image::Rgb([px(0), px(1), px(2)])
    })
}

/// Writes `frames` images of `w`×`h` (`Image000.png` …) of `condition` into
/// `dir` and returns `dir`.
pub fn write_traversal(dir: &Path, frames: usize, condition: u32, w: u32, h: u32) -> PathBuf {
    std::fs::create_dir_all(dir).expect("create the traversal folder");
    for i in 0..frames {
        place_image(i, condition, w, h)
            .save(dir.join(format!("Image{i:03}.png")))
            .expect("write a fixture image");
    }
    dir.to_path_buf()
}

/// Writes `frames` positions along an L-shaped route in [0, 1]² (`x,y`, no
/// header, the format of Gardens Point's synthetic positions) and returns
/// the path.
pub fn write_positions(path: &Path, frames: usize) -> PathBuf {
    let rows: Vec<String> = (0..frames)
        .map(|i| {
            let t = i as f64 / frames.max(2).saturating_sub(1) as f64;
            let (x, y) = if t < 0.5 {
                (2.0 * t, 0.0)
            } else {
                (1.0, 2.0 * t - 1.0)
            };
            format!("{x:.6},{y:.6}")
        })
        .collect();
    std::fs::write(path, rows.join("\n") + "\n").expect("write the positions");
    path.to_path_buf()
}

/// A temporary folder for one test. With `SPL_KEEP_TEST_DIR` set it is
/// kept after the test (its path is printed), to look at what the tools wrote.
pub fn work_dir(test: &str) -> tempfile::TempDir {
    let dir = tempfile::Builder::new()
        .prefix(&format!("spl-{test}-"))
        .tempdir()
        .expect("a temporary folder");
    if std::env::var_os("SPL_KEEP_TEST_DIR").is_some() {
        eprintln!("{test}: keeping {}", dir.path().display());
        let mut dir = dir;
        dir.disable_cleanup(true);
        return dir;
    }
    dir
}

/// Reads a 2-D `.npy` as `f32`, panicking with the path.
pub fn npy(path: &Path) -> Array2<f32> {
    spl_core::npy::read_f32_2d(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
}

/// Reads a JSON file, panicking with the path.
pub fn json(path: &Path) -> Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()))
}

/// One row of `matches.csv`: the query, and its best reference with the
/// confidence, or `None` for a query the method does not match.
pub type MatchRow = (usize, Option<(usize, f32)>);

/// Reads `matches.csv` (`query,reference,score`, the last two empty for an
/// unmatched query) by hand, so that the file format itself is checked.
pub fn matches_csv(path: &Path) -> Vec<MatchRow> {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("query,reference,score"),
        "{}: header",
        path.display()
    );
    lines
        .enumerate()
        .map(|(i, l)| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 3, "{} line {}: `{l}`", path.display(), i + 2);
            let q: usize = f[0]
                .parse()
                .unwrap_or_else(|_| panic!("{} line {}: `{l}`", path.display(), i + 2));
            let m = match (f[1], f[2]) {
                ("", "") => None,
                (r, s) => Some((
                    r.parse()
                        .unwrap_or_else(|_| panic!("{} line {}: `{l}`", path.display(), i + 2)),
                    s.parse()
                        .unwrap_or_else(|_| panic!("{} line {}: `{l}`", path.display(), i + 2)),
                )),
            };
            (q, m)
        })
        .collect()
}

/// The arg-max of every column of `scores` skipping NaN (`None` for an
/// all-NaN column), and the best value.
pub fn column_argmax(scores: &Array2<f32>) -> Vec<Option<(usize, f32)>> {
    scores
        .columns()
        .into_iter()
        .map(|c| {
            c.iter().enumerate().filter(|(_, v)| !v.is_nan()).fold(
                None,
                |best: Option<(usize, f32)>, (i, &v)| match best {
                    Some((_, b)) if b >= v => best,
                    _ => Some((i, v)),
                },
            )
        })
        .collect()
}

/// Checks that `matches.csv` of a method agrees with its `scores.npy`: one
/// row per query in order, a match exactly where the column has a number,
/// the matched reference scoring the column's maximum (ties, and floats
/// printed in the CSV, are allowed for), and returns the matched queries'
/// count.
pub fn assert_matches_agree_with_scores(dir: &Path) -> usize {
    let scores = npy(&dir.join("scores.npy"));
    let rows = matches_csv(&dir.join("matches.csv"));
    assert_eq!(
        rows.len(),
        scores.ncols(),
        "{}: matches.csv rows against scores.npy columns",
        dir.display()
    );
    let best = column_argmax(&scores);
    let mut matched = 0;
    for ((q, m), b) in rows.iter().zip(&best) {
        let col = scores.column(*q);
        match (m, b) {
            (None, None) => {}
            (Some((r, _)), Some((_, max))) => {
                matched += 1;
                assert!(*r < scores.nrows(), "{}: query {q} → {r}", dir.display());
                let at = col[*r];
                let slack = 1e-5 * max.abs().max(1.0);
                assert!(
                    at.is_finite() && at >= max - slack,
                    "{}: query {q} matched reference {r} (score {at}), but the column's maximum is {max}",
                    dir.display()
                );
            }
            (None, Some(_)) => {
                panic!("{}: query {q} is scored but has no match", dir.display())
            }
            (Some(_), None) => panic!(
                "{}: query {q} has a match but its column is all NaN",
                dir.display()
            ),
        }
    }
    for (i, (q, _)) in rows.iter().enumerate() {
        assert_eq!(*q, i, "{}: queries out of order", dir.display());
    }
    matched
}

/// A file that must exist and not be empty.
pub fn assert_file(path: &Path) {
    let len = std::fs::metadata(path)
        .unwrap_or_else(|e| panic!("{} is missing: {e}", path.display()))
        .len();
    assert!(len > 0, "{} is empty", path.display());
}
