//! `spl-extract --shard I/N` and `spl-data merge` (here its library,
//! `spl_data::shards::merge`): the shards of a list, joined, are the
//! unsharded extraction byte for byte; a shard resumes on its own; bad
//! shard arguments and bad merges say what is wrong. On the tiny
//! TorchScript fixture network (tests/fixtures/torchscript/tiny.pt).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tiny() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/torchscript/tiny.pt")
}

/// Seven small colour images of two sizes in `dir/imgs` and a list of them
/// (`dir/imgs/list.txt`, names relative to it).
fn images(dir: &Path) -> (PathBuf, Vec<PathBuf>) {
    let imgs = dir.join("imgs");
    std::fs::create_dir_all(&imgs).unwrap();
    let paths: Vec<PathBuf> = (0..7u32)
        .map(|k| {
            let p = imgs.join(format!("f{k}.png"));
            image::RgbImage::from_fn(36 + 6 * (k % 2), 28, |x, y| {
                image::Rgb([
                    (x * 7 + k * 31) as u8,
                    (y * 9 + k * 11) as u8,
                    ((x + 2 * y) * (k + 2)) as u8,
                ])
            })
            .save(&p)
            .unwrap();
            p
        })
        .collect();
    let list = imgs.join("list.txt");
    let names: Vec<String> = (0..7).map(|k| format!("f{k}.png\n")).collect();
    std::fs::write(&list, names.concat()).unwrap();
    (list, paths)
}

/// `spl-extract --model tiny.pt --list LIST --out OUT` in fp32, 16×16,
/// batches of 2 (so that seven images make four batches), then `extra`.
fn extract(list: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spl-extract"))
        .args(["--quiet", "--device", "cpu", "--precision", "fp32"])
        .args(["--size", "16", "--batch-size", "2"])
        .arg("--model")
        .arg(tiny())
        .arg("--list")
        .arg(list)
        .arg("--out")
        .arg(out)
        .args(extra)
        .env_remove("SPL_WEIGHTS")
        .output()
        .unwrap()
}

fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "spl-extract failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn failed(out: Output) -> String {
    assert!(!out.status.success(), "spl-extract did not fail");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn sidecar(npy: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(npy.with_extension("json")).unwrap()).unwrap()
}

/// Shards `0/n` … `n−1/n` of `list` into `dir/NAME-I.npy`, with `extra`.
fn shards(list: &Path, dir: &Path, name: &str, n: usize, extra: &[&str]) -> Vec<PathBuf> {
    (0..n)
        .map(|i| {
            let out = dir.join(format!("{name}-{i}.npy"));
            let shard = format!("{i}/{n}");
            ok(extract(list, &out, &[&["--shard", &shard], extra].concat()));
            out
        })
        .collect()
}

/// What the merged sidecar must share with the unsharded one.
const SAME: [&str; 10] = [
    "format",
    "rows",
    "dim",
    "dtype",
    "images",
    "frames",
    "skipped",
    "weights",
    "preprocessing",
    "precision",
];

#[test]
fn merged_shards_are_the_unsharded_extraction_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let (list, paths) = images(dir.path());
    // Frame 3 is unreadable: --skip-bad leaves it out, rows are frames 0-2, 4-6.
    std::fs::write(&paths[3], b"not a png").unwrap();
    let whole = dir.path().join("whole.npy");
    ok(extract(&list, &whole, &["--skip-bad"]));
    let want = sidecar(&whole);
    assert_eq!(want["frames"], serde_json::json!([0, 1, 2, 4, 5, 6]));
    for n in [1, 2, 3, 4] {
        let parts = shards(&list, dir.path(), &format!("n{n}"), n, &["--skip-bad"]);
        // Listed in reverse: the merge orders them by shard number.
        let rev: Vec<PathBuf> = parts.iter().rev().cloned().collect();
        let merged = dir.path().join(format!("merged{n}.npy"));
        let m = spl_data::shards::merge(&rev, &merged, false, None).unwrap();
        assert_eq!((m.shards, m.rows, m.dim, m.skipped), (n, 6, 16, 1));
        assert_eq!(
            std::fs::read(&merged).unwrap(),
            std::fs::read(&whole).unwrap(),
            "{n} shards"
        );
        let got = sidecar(&merged);
        for k in SAME {
            assert_eq!(got[k], want[k], "{n} shards: sidecar {k}");
        }
        assert_eq!(got["descriptors"], format!("merged{n}.npy").as_str());
        assert!(got.get("shard").is_none());
        assert_eq!(got["merged_from"].as_array().unwrap().len(), n);
        assert_eq!(
            spl_core::read_row_frames(&merged, 6).unwrap(),
            Some(vec![0, 1, 2, 4, 5, 6])
        );
    }
    // Three shards of four batches: [0, 1], [2, 3], [4, 5, 6]; each row is
    // numbered by its frame in the whole list.
    let s = sidecar(&dir.path().join("n3-1.npy"));
    assert_eq!(s["frames"], serde_json::json!([2]));
    assert_eq!(
        s["skipped"][0]["image"].as_str().unwrap(),
        paths[3].to_str().unwrap()
    );
    let shard = &s["shard"];
    assert_eq!(
        (shard["index"].as_u64(), shard["count"].as_u64()),
        (Some(1), Some(3))
    );
    assert_eq!(
        (shard["first_frame"].as_u64(), shard["last_frame"].as_u64()),
        (Some(2), Some(3))
    );
    assert_eq!(shard["list_len"], 7);
    assert_eq!(
        spl_core::read_row_frames(&dir.path().join("n3-2.npy"), 3).unwrap(),
        Some(vec![4, 5, 6])
    );
}

/// A shard whose every image is unreadable writes no rows under
/// --skip-bad (an unsharded run of them alone would be refused); the
/// merge still gives the unsharded rows.
#[test]
fn a_shard_of_unreadable_images_only_merges_as_skipped_frames() {
    let dir = tempfile::tempdir().unwrap();
    let (list, paths) = images(dir.path());
    // Four shards of four batches: shard 1/4 is [f2, f3].
    for p in &paths[2..4] {
        std::fs::write(p, b"not a png").unwrap();
    }
    let whole = dir.path().join("whole.npy");
    ok(extract(&list, &whole, &["--skip-bad"]));
    let parts = shards(&list, dir.path(), "s", 4, &["--skip-bad"]);
    let empty = sidecar(&parts[1]);
    assert_eq!(empty["rows"], 0);
    assert_eq!(empty["skipped"].as_array().unwrap().len(), 2);
    assert_eq!(spl_core::npy::read_f32_2d(&parts[1]).unwrap().nrows(), 0);
    let merged = dir.path().join("merged.npy");
    let m = spl_data::shards::merge(&parts, &merged, false, None).unwrap();
    assert_eq!((m.rows, m.dim, m.skipped), (5, 16, 2));
    assert_eq!(
        std::fs::read(&merged).unwrap(),
        std::fs::read(&whole).unwrap()
    );
    assert_eq!(sidecar(&merged)["frames"], sidecar(&whole)["frames"]);
    assert_eq!(sidecar(&merged)["dim"], 16);
}

#[test]
fn an_interrupted_shard_resumes_on_its_own() {
    let dir = tempfile::tempdir().unwrap();
    let (list, paths) = images(dir.path());
    let whole = dir.path().join("whole.npy");
    ok(extract(&list, &whole, &[]));
    let first = dir.path().join("s-0.npy");
    ok(extract(&list, &first, &["--shard", "0/2"]));
    // Shard 1/2 is batches [f4, f5], [f6]: a corrupt f6 stops it after one.
    let out = dir.path().join("s-1.npy");
    let keep = std::fs::read(&paths[6]).unwrap();
    std::fs::write(&paths[6], b"not a png").unwrap();
    let e = failed(extract(&list, &out, &["--shard", "1/2"]));
    assert!(e.contains("f6.png"), "{e}");
    let pdir = spl_encoder::extract::partial_dir(&out);
    assert!(pdir.join("batch-000000.npy").is_file() && !out.exists());
    std::fs::write(&paths[6], keep).unwrap();
    // Another shard's run does not take this partial run for its own.
    let e = failed(extract(&list, &out, &["--shard", "0/2"]));
    assert!(e.contains("partial run"), "{e}");
    ok(extract(&list, &out, &["--shard", "1/2"]));
    let s = sidecar(&out);
    assert_eq!(s["timings"]["resumed_batches"], 1);
    assert_eq!(s["timings"]["images_this_run"], 1);
    assert_eq!(s["frames"], serde_json::json!([4, 5, 6]));
    let merged = dir.path().join("merged.npy");
    spl_data::shards::merge(&[first, out], &merged, false, None).unwrap();
    assert_eq!(
        std::fs::read(&merged).unwrap(),
        std::fs::read(&whole).unwrap()
    );
}

#[test]
fn bad_shard_arguments_say_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let (list, _) = images(dir.path());
    let out = dir.path().join("d.npy");
    for (shard, want) in [
        ("3/3", "the last of 3 is 2/3"),
        ("0/0", "at least 1"),
        ("two/3", "not a whole number"),
        ("1", "not I/N"),
        // Seven images in batches of 2 are four batches.
        ("0/5", "at most 4 shards"),
    ] {
        let e = failed(extract(&list, &out, &["--shard", shard]));
        assert!(e.contains(want), "--shard {shard}: {e}");
    }
    assert!(!out.exists());
    let help = Command::new(env!("CARGO_BIN_EXE_spl-extract"))
        .arg("--help")
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(help.contains("--shard <I/N>"), "{help}");
    assert!(
        help.contains("SLURM_ARRAY_TASK_ID") && help.contains("spl-data merge"),
        "{help}"
    );
}

#[test]
fn merges_of_shards_that_do_not_belong_together_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (list, _) = images(dir.path());
    let parts = shards(&list, dir.path(), "s", 3, &[]);
    let merged = dir.path().join("merged.npy");
    let merge = |inputs: &[&PathBuf]| {
        let inputs: Vec<PathBuf> = inputs.iter().map(|p| (*p).clone()).collect();
        spl_data::shards::merge(&inputs, &merged, false, None)
            .unwrap_err()
            .to_string()
    };
    let e = merge(&[&parts[0], &parts[2]]);
    assert!(e.contains("missing shard(s) 1/3"), "{e}");
    let e = merge(&[&parts[0], &parts[1], &parts[1], &parts[2]]);
    assert!(
        e.contains("shard 1/3 given twice") && e.contains("s-1.npy"),
        "{e}"
    );
    // A shard of another split (N = 2) of the same list.
    let other = dir.path().join("other.npy");
    ok(extract(&list, &other, &["--shard", "1/2"]));
    let e = merge(&[&parts[0], &parts[1], &other]);
    assert!(e.contains("other.npy") && e.contains("shard 1/2"), "{e}");
    // A shard of another list: one image fewer.
    let short = list.with_file_name("short.txt");
    let text = std::fs::read_to_string(&list).unwrap();
    std::fs::write(&short, text.replace("f6.png\n", "")).unwrap();
    let other = dir.path().join("short-2.npy");
    ok(extract(&short, &other, &["--shard", "2/3"]));
    let e = merge(&[&parts[0], &parts[1], &other]);
    assert!(
        e.contains("short-2.npy") && e.contains("different image list"),
        "{e}"
    );
    // Other settings: another input normalisation.
    let other = dir.path().join("none-2.npy");
    ok(extract(
        &list,
        &other,
        &["--shard", "2/3", "--normalise", "none"],
    ));
    let e = merge(&[&parts[0], &parts[1], &other]);
    assert!(
        e.contains("none-2.npy") && e.contains("different preprocessing"),
        "{e}"
    );
    // Other weights: the sidecar of a shard made with another network.
    let side = parts[2].with_extension("json");
    let keep = std::fs::read_to_string(&side).unwrap();
    let mut s: serde_json::Value = serde_json::from_str(&keep).unwrap();
    s["weights"]["sha256"] = "0123abcd".into();
    std::fs::write(&side, s.to_string()).unwrap();
    let e = merge(&[&parts[0], &parts[1], &parts[2]]);
    assert!(
        e.contains("s-2.npy") && e.contains("different weights") && e.contains("0123abcd"),
        "{e}"
    );
    std::fs::write(&side, keep).unwrap();
    // An unsharded file is no shard.
    let whole = dir.path().join("whole.npy");
    ok(extract(&list, &whole, &[]));
    let e = merge(&[&parts[0], &whole]);
    assert!(e.contains("whole.json") && e.contains("--shard"), "{e}");
    assert!(!merged.exists());
    // The right three merge.
    spl_data::shards::merge(&parts, &merged, false, None).unwrap();
    assert_eq!(
        std::fs::read(&merged).unwrap(),
        std::fs::read(&whole).unwrap()
    );
}
