//! The real `spl-extract` binary on real Gardens Point images (offline mirror)
//! with the offline default weights (`make weights`; NOT the paper's weights),
//! and its behaviour on bad input, interruption and existing outputs.

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

mod common;
use common::{default_weights, gardens_point};

fn extract(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spl-extract"))
        .args(["--quiet", "--device", "cpu"])
        .args(args)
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

fn sidecar(npy: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(npy.with_extension("json")).unwrap()).unwrap()
}

fn frames(step: usize) -> Vec<usize> {
    (0..200).step_by(step).collect()
}

#[test]
fn real_images_give_unit_descriptors_in_order_that_recognise_places() {
    let gp = gardens_point();
    let w = default_weights();
    let dir = tempfile::tempdir().unwrap();
    let idx = frames(10); // 20 places
                          // day_left by list, in a deliberately shuffled order; day_right by folder (natural order).
    let mut order = idx.clone();
    order.reverse();
    order.swap(0, 7);
    let list = dir.path().join("left.txt");
    let lines: Vec<String> = order
        .iter()
        .map(|i| {
            gp.join(format!("day_left/Image{i:03}.jpg"))
                .display()
                .to_string()
        })
        .collect();
    std::fs::write(&list, lines.join("\n")).unwrap();
    let right = dir.path().join("right");
    std::fs::create_dir(&right).unwrap();
    for i in &idx {
        // Names whose plain string order differs from their natural order (f10 < f2 as strings).
        std::os::unix::fs::symlink(
            gp.join(format!("day_right/Image{i:03}.jpg")),
            right.join(format!("f{i}.jpg")),
        )
        .unwrap();
    }
    let (lo, ro) = (dir.path().join("left.npy"), dir.path().join("right.npy"));
    let w = w.to_str().unwrap();
    ok(extract(&[
        "--weights",
        w,
        "--list",
        list.to_str().unwrap(),
        "--out",
        lo.to_str().unwrap(),
    ]));
    ok(extract(&[
        "--weights",
        w,
        "--images",
        right.to_str().unwrap(),
        "--out",
        ro.to_str().unwrap(),
    ]));

    let l = spl_core::npy::read_f32_2d(&lo).unwrap();
    let r = spl_core::npy::read_f32_2d(&ro).unwrap();
    assert_eq!(l.shape(), &[20, 4096]);
    assert_eq!(r.shape(), &[20, 4096]);
    for row in l.rows().into_iter().chain(r.rows()) {
        let n = row.dot(&row).sqrt();
        assert!((n - 1.0).abs() < 1e-4, "norm {n}");
    }
    // Row order: the list's order, and natural order of the folder's names.
    let sl = sidecar(&lo);
    let names: Vec<&str> = sl["images"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(names, lines.iter().map(String::as_str).collect::<Vec<_>>());
    let sr = sidecar(&ro);
    let rnames: Vec<String> = sr["images"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    let expect: Vec<String> = idx
        .iter()
        .map(|i| right.join(format!("f{i}.jpg")).display().to_string())
        .collect();
    assert_eq!(rnames, expect);
    assert_eq!(sr["weights"]["paper_weights"], false);
    assert_eq!(sr["weights"]["sha256"].as_str().unwrap().len(), 64);

    // Same place, other camera side: more similar on average than distant places.
    let left_row = |frame: usize| order.iter().position(|&f| f == frame).unwrap();
    let (mut same, mut far, mut nfar) = (0.0f32, 0.0f32, 0);
    for (j, &fr) in idx.iter().enumerate() {
        for &fl in &idx {
            let c = r.row(j).dot(&l.row(left_row(fl)));
            if fr == fl {
                same += c;
            } else if fr.abs_diff(fl) >= 50 {
                far += c;
                nfar += 1;
            }
        }
    }
    let (same, far) = (same / idx.len() as f32, far / nfar as f32);
    eprintln!("mean cosine: same place {same:.4}, places ≥ 50 frames apart {far:.4}");
    assert!(same > far + 0.1, "same place {same} vs far {far}");
}

#[test]
fn interrupted_run_resumes_without_recomputing_and_gives_the_same_rows() {
    let gp = gardens_point();
    let w = default_weights();
    let dir = tempfile::tempdir().unwrap();
    let list = dir.path().join("l.txt");
    let lines: Vec<String> = (0..8)
        .map(|i| {
            gp.join(format!("night_right/Image{:03}.jpg", i * 20))
                .display()
                .to_string()
        })
        .collect();
    std::fs::write(&list, lines.join("\n")).unwrap();
    let out = dir.path().join("n.npy");
    let partial = dir.path().join("n.npy.partial");
    let mut child = Command::new(env!("CARGO_BIN_EXE_spl-extract"))
        .args([
            "--quiet",
            "--device",
            "cpu",
            "--batch-size",
            "2",
            "--weights",
        ])
        .arg(&w)
        .arg("--list")
        .arg(&list)
        .arg("--out")
        .arg(&out)
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !partial.join("batch-000000.json").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "no batch finished in 5 minutes"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    if out.exists() {
        // The machine was fast enough to finish before the kill: nothing to resume.
        eprintln!("run finished before it could be interrupted");
        return;
    }
    ok(extract(&[
        "--batch-size",
        "2",
        "--weights",
        w.to_str().unwrap(),
        "--list",
        list.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    let s = sidecar(&out);
    let resumed = s["timings"]["resumed_batches"].as_u64().unwrap();
    assert!(resumed >= 1, "resumed {resumed} batches");
    assert_eq!(
        s["timings"]["images_this_run"].as_u64().unwrap(),
        8 - 2 * resumed
    );
    assert!(!partial.exists(), "partial folder left behind");
    let fresh = dir.path().join("fresh.npy");
    ok(extract(&[
        "--batch-size",
        "2",
        "--weights",
        w.to_str().unwrap(),
        "--list",
        list.to_str().unwrap(),
        "--out",
        fresh.to_str().unwrap(),
    ]));
    let (a, b) = (
        spl_core::npy::read_f32_2d(&out).unwrap(),
        spl_core::npy::read_f32_2d(&fresh).unwrap(),
    );
    let d = (&a - &b).mapv(f32::abs).fold(0.0f32, |m, &x| m.max(x));
    assert!(d < 1e-5, "resumed rows differ from a fresh run by {d}");
}

#[test]
fn corrupt_image_stops_naming_it_unless_skipped_and_outputs_are_not_overwritten() {
    let gp = gardens_point();
    let w = default_weights();
    let w = w.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let imgs = dir.path().join("imgs");
    std::fs::create_dir(&imgs).unwrap();
    std::fs::copy(gp.join("day_left/Image000.jpg"), imgs.join("a1.jpg")).unwrap();
    std::fs::write(imgs.join("a2.jpg"), b"\xff\xd8\xff\xe0 truncated").unwrap();
    std::fs::copy(gp.join("day_left/Image100.jpg"), imgs.join("a3.jpg")).unwrap();
    let out = dir.path().join("o.npy");
    let o = out.to_str().unwrap();
    let fail = extract(&[
        "--weights",
        w,
        "--images",
        imgs.to_str().unwrap(),
        "--out",
        o,
    ]);
    assert!(!fail.status.success());
    let err = String::from_utf8_lossy(&fail.stderr);
    assert!(err.contains("a2.jpg"), "{err}");
    assert!(!out.exists());

    ok(extract(&[
        "--weights",
        w,
        "--images",
        imgs.to_str().unwrap(),
        "--out",
        o,
        "--skip-bad",
        "--force",
    ]));
    let s = sidecar(&out);
    assert_eq!(s["rows"], 2);
    assert_eq!(s["skipped"].as_array().unwrap().len(), 1);
    assert!(s["skipped"][0]["image"]
        .as_str()
        .unwrap()
        .ends_with("a2.jpg"));
    assert_eq!(spl_core::npy::read_f32_2d(&out).unwrap().nrows(), 2);

    let again = extract(&[
        "--weights",
        w,
        "--images",
        imgs.to_str().unwrap(),
        "--out",
        o,
        "--skip-bad",
    ]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
}

#[test]
fn bf16_descriptors_agree_with_fp32() {
    let gp = gardens_point();
    let w = default_weights();
    let w = w.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let list = dir.path().join("l.txt");
    let lines: Vec<String> = [0, 60, 120, 180]
        .iter()
        .flat_map(|i| {
            [
                format!("day_left/Image{i:03}.jpg"),
                format!("night_right/Image{i:03}.jpg"),
            ]
        })
        .map(|p| gp.join(p).display().to_string())
        .collect();
    std::fs::write(&list, lines.join("\n")).unwrap();
    let (a, b) = (dir.path().join("a.npy"), dir.path().join("b.npy"));
    ok(extract(&[
        "--weights",
        w,
        "--list",
        list.to_str().unwrap(),
        "--out",
        a.to_str().unwrap(),
    ]));
    ok(extract(&[
        "--weights",
        w,
        "--list",
        list.to_str().unwrap(),
        "--out",
        b.to_str().unwrap(),
        "--precision",
        "bf16",
    ]));
    assert_eq!(sidecar(&b)["precision"], "bf16");
    let (a, b) = (
        spl_core::npy::read_f32_2d(&a).unwrap(),
        spl_core::npy::read_f32_2d(&b).unwrap(),
    );
    let min_cos = a
        .rows()
        .into_iter()
        .zip(b.rows())
        .map(|(x, y)| x.dot(&y))
        .fold(1.0f32, f32::min);
    eprintln!("bf16 vs fp32: minimum cosine {min_cos:.5}");
    assert!(
        min_cos > 0.995,
        "bf16 disagrees with fp32: minimum cosine {min_cos}"
    );
}

/// A colour scene as a GBRG sensor records it: one 8-bit sample a pixel.
fn gbrg_mosaic(path: &Path, w: u32, h: u32, phase: u32) {
    let colour = |x: u32, y: u32| {
        [
            ((x * 255) / w) as u8,
            (((y + phase) * 255) / (h + phase)) as u8,
            (255 - (x * 200) / w) as u8,
        ]
    };
    let cell = [1, 2, 0, 1]; // G B / R G
    image::GrayImage::from_fn(w, h, |x, y| {
        image::Luma([colour(x, y)[cell[((y % 2) * 2 + x % 2) as usize]]])
    })
    .save(path)
    .unwrap();
}

#[test]
fn bayer_option_demosaics_grey_mosaics_records_it_and_refuses_colour_images() {
    let w = default_weights();
    let w = w.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let imgs = dir.path().join("raw");
    std::fs::create_dir(&imgs).unwrap();
    gbrg_mosaic(&imgs.join("f1.png"), 128, 96, 0);
    gbrg_mosaic(&imgs.join("f2.png"), 128, 96, 40);
    let run = |out: &Path, extra: &[&str]| {
        let mut a = vec![
            "--weights",
            w,
            "--images",
            imgs.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        extract(&a)
    };
    let (colour, grey) = (dir.path().join("colour.npy"), dir.path().join("grey.npy"));
    ok(run(&colour, &["--bayer", "gbrg"]));
    ok(run(&grey, &[]));
    let (sc, sg) = (sidecar(&colour), sidecar(&grey));
    assert_eq!(sc["rows"], 2);
    assert_eq!(sc["preprocessing"]["bayer"], "gbrg");
    assert!(sc["preprocessing"]["demosaic"]
        .as_str()
        .unwrap()
        .contains("bilinear"));
    assert!(sg["preprocessing"]["bayer"].is_null());
    // The network saw colour, not the mosaic: other descriptors.
    let (a, b) = (
        spl_core::npy::read_f32_2d(&colour).unwrap(),
        spl_core::npy::read_f32_2d(&grey).unwrap(),
    );
    let cos = a.row(0).dot(&b.row(0));
    assert!(cos < 0.999, "demosaiced and grey descriptors agree: {cos}");
    // A colour image with --bayer stops, naming it.
    std::fs::copy(
        gardens_point().join("day_left/Image000.jpg"),
        imgs.join("f3.jpg"),
    )
    .unwrap();
    let fail = run(&dir.path().join("mixed.npy"), &["--bayer", "gbrg"]);
    assert!(!fail.status.success());
    let err = String::from_utf8_lossy(&fail.stderr);
    assert!(err.contains("f3.jpg") && err.contains("gbrg"), "{err}");
    // An unknown pattern is refused by the option parser.
    let bad = run(&dir.path().join("bad.npy"), &["--bayer", "rgbg"]);
    assert!(!bad.status.success());
}
