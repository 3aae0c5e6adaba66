//! The binaries end to end on small synthetic inputs in temporary folders.

use ndarray::Array2;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const N: usize = 30;
const D: usize = 8;

fn bin(name: &str) -> Command {
    let p = match name {
        "spl-train" => env!("CARGO_BIN_EXE_spl-train"),
        _ => env!("CARGO_BIN_EXE_spl-localize"),
    };
    let mut c = Command::new(p);
    c.arg("--device").arg("cpu").arg("--threads").arg("1");
    c
}

fn ok(o: Output) -> Output {
    assert!(
        o.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn err(o: Output) -> String {
    assert!(!o.status.success(), "should have failed");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A smooth random route: descriptors drift slowly, positions along a curve.
fn write_inputs(dir: &Path) -> (PathBuf, PathBuf) {
    let mut d = Array2::<f32>::zeros((N, D));
    for t in 0..N {
        for k in 0..D {
            d[[t, k]] = ((t as f32) * 0.3 * (k as f32 + 1.0) + k as f32).sin();
        }
    }
    let dp = dir.join("ref.npy");
    spl_core::npy::write_f32(&dp, &d).unwrap();
    let pp = dir.join("pos.csv");
    let text: String = (0..N)
        .map(|t| format!("{},{}\n", t as f32 / N as f32, ((t as f32) * 0.2).sin()))
        .collect();
    std::fs::write(&pp, text).unwrap();
    (dp, pp)
}

/// Runs spl-train with small defaults; `extra` flags replace a default of the same name.
fn train(dir: &Path, d: &Path, p: &Path, out: &str, extra: &[&str]) -> Output {
    let mut c = bin("spl-train");
    c.args([
        "--reference",
        d.to_str().unwrap(),
        "--positions",
        p.to_str().unwrap(),
    ])
    .args(["--out", dir.join(out).to_str().unwrap(), "--quiet"]);
    for (k, v) in [
        ("--tw", "3"),
        ("--hidden", "8"),
        ("--epochs", "6"),
        ("--checkpoint-every", "2"),
    ] {
        if !extra.contains(&k) {
            c.args([k, v]);
        }
    }
    c.args(extra).output().unwrap()
}

#[test]
fn train_resume_localize_and_stream_agree() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (d, p) = write_inputs(dir);
    ok(train(dir, &d, &p, "full", &[]));
    for f in [
        "model.safetensors",
        "model.json",
        "train_log.csv",
        "run.json",
        "checkpoint/state.json",
    ] {
        assert!(dir.join("full").join(f).exists(), "missing {f}");
    }
    let log = std::fs::read_to_string(dir.join("full/train_log.csv")).unwrap();
    assert_eq!(log.lines().count(), 7, "{log}");
    // Existing output: refused without --force.
    let e = err(train(dir, &d, &p, "full", &[]));
    assert!(e.contains("--force"), "{e}");

    // Interrupted after 4 epochs, resumed to 6: same weights as the straight run.
    ok(train(dir, &d, &p, "split", &["--epochs", "4"]));
    ok(train(dir, &d, &p, "split", &["--resume"]));
    let a = std::fs::read(dir.join("full/model.safetensors")).unwrap();
    let b = std::fs::read(dir.join("split/model.safetensors")).unwrap();
    assert!(a == b, "resumed run differs from the uninterrupted one");
    let log = std::fs::read_to_string(dir.join("split/train_log.csv")).unwrap();
    assert_eq!(log.lines().count(), 7, "{log}");

    // Batch localisation.
    let loc = dir.join("loc");
    ok(bin("spl-localize")
        .args([
            "--model",
            dir.join("full").to_str().unwrap(),
            "--query",
            d.to_str().unwrap(),
        ])
        .args([
            "--positions",
            p.to_str().unwrap(),
            "--out",
            loc.to_str().unwrap(),
        ])
        .output()
        .unwrap());
    let s = spl_core::ScoreMatrix::read_npy(&loc.join("scores.npy")).unwrap();
    assert_eq!(s.scores.dim(), (N, N));
    for i in 0..N {
        for j in 0..N {
            let v = s.scores[[i, j]];
            assert_eq!(v.is_nan(), i < 2 || j < 2, "cell ({i},{j}) = {v}");
        }
    }
    // Softmax columns sum to one.
    let col: f32 = (2..N).map(|i| s.scores[[i, 10]]).sum();
    assert!((col - 1.0).abs() < 1e-4, "{col}");
    let batch = spl_core::Matches::read_csv(&loc.join("matches.csv")).unwrap();

    // Streaming over the same frames gives the same matches.
    let st = dir.join("stream");
    ok(bin("spl-localize")
        .args([
            "--model",
            dir.join("full/model.json").to_str().unwrap(),
            "--query",
            d.to_str().unwrap(),
        ])
        .args([
            "--positions",
            p.to_str().unwrap(),
            "--out",
            st.to_str().unwrap(),
            "--stream",
        ])
        .output()
        .unwrap());
    let streamed = spl_core::Matches::read_csv(&st.join("matches.csv")).unwrap();
    assert_eq!(streamed.len(), N);
    for (q, (a, b)) in batch.best.iter().zip(&streamed.best).enumerate() {
        match (a, b) {
            (None, None) => assert!(q < 2),
            (Some(a), Some(b)) => {
                assert_eq!(a.reference, b.reference, "query {q}");
                assert!(
                    (a.score - b.score).abs() < 1e-5,
                    "query {q}: {} vs {}",
                    a.score,
                    b.score
                );
            }
            _ => panic!("query {q}: {a:?} vs {b:?}"),
        }
    }
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(st.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["streaming_latency"]["frames"], (N - 2) as u64);
}

#[test]
fn bad_inputs_fail_before_training_with_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (d, p) = write_inputs(dir);
    // Position count mismatch.
    let short = dir.join("short.csv");
    std::fs::write(&short, "0,0\n1,1\n").unwrap();
    let e = err(train(dir, &d, &short, "a", &[]));
    assert!(e.contains("positions") && e.contains("30 rows"), "{e}");
    // TW as long as the traversal.
    let e = err(train(dir, &d, &p, "b", &["--tw", "30"]));
    assert!(e.contains("tw = 30"), "{e}");
    // NaN in the descriptors.
    let mut bad = spl_core::npy::read_f32_2d(&d).unwrap();
    bad[[4, 2]] = f32::NAN;
    let bd = dir.join("nan.npy");
    spl_core::npy::write_f32(&bd, &bad).unwrap();
    let e = err(train(dir, &bd, &p, "c", &[]));
    assert!(e.contains("row 4") && e.contains("column 2"), "{e}");
    for out in ["a", "b", "c"] {
        assert!(
            !dir.join(out).join("checkpoint").exists(),
            "{out}: trained despite bad input"
        );
    }
    // Wrong descriptor dimension for a checkpoint.
    ok(train(dir, &d, &p, "m", &["--epochs", "1"]));
    let wide = dir.join("wide.npy");
    spl_core::npy::write_f32(&wide, &Array2::<f32>::ones((N, D + 1))).unwrap();
    let e = err(bin("spl-localize")
        .args([
            "--model",
            dir.join("m").to_str().unwrap(),
            "--query",
            wide.to_str().unwrap(),
        ])
        .args([
            "--positions",
            p.to_str().unwrap(),
            "--out",
            dir.join("l").to_str().unwrap(),
        ])
        .output()
        .unwrap());
    assert!(e.contains("wide.npy") && e.contains("8"), "{e}");
}

#[test]
fn augmented_training_resumes_bit_for_bit_and_is_recorded() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (d, p) = write_inputs(dir);
    let aug = [
        "--augment-speed",
        "0.5,2",
        "--augment-noise",
        "0.5",
        "--augment-unit",
        "steps",
        "--augment-drift",
        "0.05",
    ];
    ok(train(dir, &d, &p, "full", &aug));
    let split: Vec<&str> = aug.iter().copied().chain(["--epochs", "3"]).collect();
    ok(train(dir, &d, &p, "split", &split));
    let resume: Vec<&str> = aug.iter().copied().chain(["--resume"]).collect();
    ok(train(dir, &d, &p, "split", &resume));
    let a = std::fs::read(dir.join("full/model.safetensors")).unwrap();
    let b = std::fs::read(dir.join("split/model.safetensors")).unwrap();
    assert!(
        a == b,
        "resumed augmented run differs from the uninterrupted one"
    );
    let la = std::fs::read_to_string(dir.join("full/train_log.csv")).unwrap();
    let lb = std::fs::read_to_string(dir.join("split/train_log.csv")).unwrap();
    let losses = |l: &str| -> Vec<String> {
        l.lines()
            .skip(1)
            .map(|r| r.split(',').take(4).collect::<Vec<_>>().join(","))
            .collect()
    };
    assert_eq!(losses(&la), losses(&lb));

    // Recorded in the checkpoint sidecar, and part of the resume fingerprint.
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("full/model.json")).unwrap())
            .unwrap();
    let t = &meta["training"];
    assert_eq!(t["augment"]["speed"], serde_json::json!([0.5, 2.0]));
    assert_eq!(t["augment"]["noise"], 0.5);
    assert_eq!(t["augment"]["drift"], 0.05);
    assert_eq!(t["augment"]["unit"], "steps");
    let step = t["augment_resolved"]["reference_mean_step"]
        .as_f64()
        .unwrap();
    assert!(step > 0.0, "{t}");
    let e = err(train(
        dir,
        &d,
        &p,
        "split",
        &["--resume", "--augment-noise", "0.6", "--epochs", "8"],
    ));
    assert!(e.contains("cannot resume"), "{e}");

    // The same seed without augmentation trains other weights, and its
    // sidecar has no augmentation entry (reads as before the option existed).
    ok(train(dir, &d, &p, "plain", &[]));
    let c = std::fs::read(dir.join("plain/model.safetensors")).unwrap();
    assert!(a != c, "augmentation changed nothing");
    let plain: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("plain/model.json")).unwrap())
            .unwrap();
    assert!(plain["training"].get("augment").is_none(), "{plain}");
    assert!(
        plain["training"].get("augment_resolved").is_none(),
        "{plain}"
    );
}

#[test]
fn invalid_augmentation_fails_naming_the_flag_and_value() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (d, p) = write_inputs(dir);
    for (flags, needle) in [
        (&["--augment-speed", "2,0.5"][..], "--augment-speed = 2,0.5"),
        (&["--augment-speed=-1,2"][..], "--augment-speed = -1,2"),
        (&["--augment-speed", "fast"][..], "MIN,MAX"),
        (&["--augment-noise=-1"][..], "--augment-noise = -1"),
        (&["--augment-drift", "NaN"][..], "--augment-drift = NaN"),
        (&["--augment-unit", "metres"][..], "metres"),
        (
            &["--augment-noise", "1", "--inputs", "descriptors"][..],
            "--augment-noise = 1",
        ),
    ] {
        let e = err(train(dir, &d, &p, "bad", flags));
        assert!(e.contains(needle), "{flags:?}: {e}");
        assert!(!dir.join("bad").join("checkpoint").exists(), "{flags:?}");
    }
    // A route that does not move has no step to measure σ in.
    let still = dir.join("still.csv");
    std::fs::write(&still, "1,1\n".repeat(N)).unwrap();
    let e = err(train(
        dir,
        &d,
        &still,
        "bad",
        &[
            "--augment-noise",
            "1",
            "--augment-unit",
            "steps",
            "--position-mode",
            "deepseqslam",
        ],
    ));
    assert!(e.contains("--augment-unit = steps"), "{e}");
}
