//! `spl-data merge` on hand-made shards (descriptor files and sidecars as
//! `spl-extract --shard I/N` writes them): the rows joined in shard order,
//! the sidecar's frames and images, and every refusal naming the file and
//! the problem (missing shard, overlap, gap, another list, other weights,
//! rows that disagree with the sidecar, an output that exists).
//! crates/spl-encoder/tests/shard_cli.rs merges real extractions.

use ndarray::Array2;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A shard `index/count` of a list of `len` images, of frames
/// `first..=last` with `skipped` of them left out, written to
/// `dir/s{index}.npy` with rows `frame × 10 + column`.
struct Spec {
    index: usize,
    count: usize,
    first: usize,
    last: usize,
    len: usize,
    skipped: Vec<usize>,
}

fn spec(index: usize, count: usize, first: usize, last: usize, len: usize) -> Spec {
    Spec {
        index,
        count,
        first,
        last,
        len,
        skipped: vec![],
    }
}

fn write(dir: &Path, name: &str, s: &Spec, edit: impl Fn(&mut Value)) -> PathBuf {
    let frames: Vec<usize> = (s.first..=s.last)
        .filter(|f| !s.skipped.contains(f))
        .collect();
    let rows = Array2::from_shape_fn((frames.len(), 3), |(r, c)| (frames[r] * 10 + c) as f32);
    let npy = dir.join(format!("{name}.npy"));
    spl_core::npy::write_f32(&npy, &rows).unwrap();
    let mut side = json!({
        "format": "spl-descriptors/1",
        "descriptors": format!("{name}.npy"),
        "rows": frames.len(),
        "dim": 3,
        "dtype": "float32",
        "row_order": "the order of `images`",
        "images": frames.iter().map(|f| format!("/data/f{f}.png")).collect::<Vec<_>>(),
        "frames": frames,
        "skipped": s.skipped.iter().map(|f| json!({"image": format!("/data/f{f}.png"), "reason": "corrupt"})).collect::<Vec<_>>(),
        "weights": {"id": "w", "sha256": "aaaa", "file": format!("/machine{}/w.pt", s.index)},
        "preprocessing": {"resize": {"exact": [16, 16]}, "batch_size": 2},
        "precision": "fp32",
        "precision_reason": "fp32: asked",
        "device": format!("cuda:{}", s.index % 2),
        "runtime": {"threads": 4},
        "timings": {"seconds_total": 2.0, "images_this_run": frames.len()},
        "spl_version": "0.1.0",
        "shard": {
            "index": s.index, "count": s.count, "first_frame": s.first, "last_frame": s.last,
            "list_len": s.len, "list_sha256": "11aa"
        }
    });
    edit(&mut side);
    std::fs::write(npy.with_extension("json"), side.to_string()).unwrap();
    npy
}

fn merge(out: &Path, inputs: &[&PathBuf], extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spl-data"))
        .arg("merge")
        .arg("--out")
        .arg(out)
        .args(inputs)
        .args(extra)
        .output()
        .unwrap()
}

fn failed(out: Output) -> String {
    assert!(!out.status.success(), "spl-data merge did not fail");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn keep(_: &mut Value) {}

#[test]
fn shards_join_in_order_with_their_frames_and_skipped_images() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let a = write(d, "a", &spec(0, 3, 0, 3, 9), keep);
    let mut s = spec(1, 3, 4, 5, 9);
    s.skipped = vec![5];
    let b = write(d, "b", &s, keep);
    let c = write(d, "c", &spec(2, 3, 6, 8, 9), keep);
    let out = d.join("all.npy");
    let r = merge(&out, &[&c, &a, &b], &[]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let got = spl_core::npy::read_f32_2d(&out).unwrap();
    let frames = [0, 1, 2, 3, 4, 6, 7, 8];
    assert_eq!(got.nrows(), 8);
    for (r, f) in frames.iter().enumerate() {
        assert_eq!(got[(r, 2)], (f * 10 + 2) as f32);
    }
    let side: Value =
        serde_json::from_str(&std::fs::read_to_string(out.with_extension("json")).unwrap())
            .unwrap();
    assert_eq!(side["frames"], json!(frames));
    assert_eq!(side["rows"], 8);
    assert_eq!(side["descriptors"], "all.npy");
    assert_eq!(side["images"][5], "/data/f6.png");
    assert_eq!(side["skipped"][0]["image"], "/data/f5.png");
    assert_eq!(side["device"], "cuda:0; cuda:1");
    assert_eq!(side["timings"]["images_this_run"], 8);
    assert!(side.get("shard").is_none());
    assert_eq!(side["merged_from"][1]["shard"]["index"], 1);
    assert_eq!(side["record"]["tool"], "spl-data");
    assert_eq!(
        spl_core::read_row_frames(&out, 8).unwrap(),
        Some(frames.to_vec())
    );
    // An existing output is kept unless --force.
    let e = failed(merge(&out, &[&a, &b, &c], &[]));
    assert!(e.contains("all.npy") && e.contains("--force"), "{e}");
    assert!(merge(&out, &[&a, &b, &c], &["--force"]).status.success());
}

#[test]
fn shards_that_do_not_cover_the_list_once_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("all.npy");
    let a = write(d, "a", &spec(0, 3, 0, 2, 9), keep);
    let b = write(d, "b", &spec(1, 3, 3, 5, 9), keep);
    let c = write(d, "c", &spec(2, 3, 6, 8, 9), keep);
    let e = failed(merge(&out, &[&a, &c], &[]));
    assert!(e.contains("missing shard(s) 1/3 of 3"), "{e}");
    let e = failed(merge(&out, &[&a, &b, &b, &c], &[]));
    assert!(e.contains("shard 1/3 given twice"), "{e}");
    // Shard 1 claims frames 2 to 5: frame 2 would be twice.
    let over = write(d, "over", &spec(1, 3, 2, 5, 9), keep);
    let e = failed(merge(&out, &[&a, &over, &c], &[]));
    assert!(
        e.contains("over.npy") && e.contains("overlapping rows") && e.contains("share frame 2"),
        "{e}"
    );
    // Shard 1 of frames 4 to 5: frame 3 is in none.
    let gap = write(d, "gap", &spec(1, 3, 4, 5, 9), keep);
    let e = failed(merge(&out, &[&a, &gap, &c], &[]));
    assert!(
        e.contains("gap.npy") && e.contains("no shard has frame 3"),
        "{e}"
    );
    let short = write(d, "short", &spec(2, 3, 6, 7, 9), keep);
    let e = failed(merge(&out, &[&a, &b, &short], &[]));
    assert!(e.contains("no shard has frame 8"), "{e}");
    assert!(!out.exists());
}

#[test]
fn shards_of_other_lists_weights_or_settings_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("all.npy");
    let a = write(d, "a", &spec(0, 2, 0, 2, 6), keep);
    let b = |name: &str, edit: &dyn Fn(&mut Value)| write(d, name, &spec(1, 2, 3, 5, 6), edit);
    let list = b("list", &|s| s["shard"]["list_sha256"] = "22bb".into());
    let e = failed(merge(&out, &[&a, &list], &[]));
    assert!(
        e.contains("list.npy") && e.contains("different image list"),
        "{e}"
    );
    let w = b("w", &|s| s["weights"]["sha256"] = "bbbb".into());
    let e = failed(merge(&out, &[&a, &w], &[]));
    assert!(
        e.contains("w.npy") && e.contains("different weights") && e.contains("bbbb"),
        "{e}"
    );
    let p = b("p", &|s| s["preprocessing"]["batch_size"] = 4.into());
    let e = failed(merge(&out, &[&a, &p], &[]));
    assert!(
        e.contains("p.npy") && e.contains("different preprocessing"),
        "{e}"
    );
    let prec = b("prec", &|s| s["precision"] = "bf16".into());
    let e = failed(merge(&out, &[&a, &prec], &[]));
    assert!(e.contains("different precision"), "{e}");
    let n = write(d, "n", &spec(1, 3, 3, 5, 6), keep);
    let e = failed(merge(&out, &[&a, &n], &[]));
    assert!(e.contains("n.npy") && e.contains("shard 1/3"), "{e}");
    // The machine's paths of the weights may differ: that merges.
    let ok = b("ok", &|s| s["weights"]["file"] = "/elsewhere/w.pt".into());
    assert!(merge(&out, &[&a, &ok], &[]).status.success());
}

#[test]
fn a_file_that_disagrees_with_its_sidecar_or_is_no_shard_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("all.npy");
    let a = write(d, "a", &spec(0, 2, 0, 2, 6), keep);
    let rows = write(d, "rows", &spec(1, 2, 3, 5, 6), |s| s["rows"] = 2.into());
    let e = failed(merge(&out, &[&a, &rows], &[]));
    assert!(e.contains("rows.npy") && e.contains("3 rows"), "{e}");
    let outside = write(d, "outside", &spec(1, 2, 3, 5, 6), |s| {
        s["frames"] = json!([3, 4, 6])
    });
    let e = failed(merge(&out, &[&a, &outside], &[]));
    assert!(e.contains("outside.json") && e.contains("frame 6"), "{e}");
    let plain = write(d, "plain", &spec(1, 2, 3, 5, 6), |s| {
        s.as_object_mut().unwrap().remove("shard");
    });
    let e = failed(merge(&out, &[&a, &plain], &[]));
    assert!(e.contains("plain.json") && e.contains("--shard"), "{e}");
    let e = failed(merge(&out, &[&a, &d.join("absent.npy")], &[]));
    assert!(e.contains("absent.npy"), "{e}");
    let e = failed(merge(&out, &[&a, &a], &[]));
    assert!(e.contains("given twice"), "{e}");
    let e = failed(merge(&a, &[&a], &["--force"]));
    assert!(e.contains("one of the shards"), "{e}");
}
