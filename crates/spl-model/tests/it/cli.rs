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
    train_cmd(dir, d, p, out, extra).output().unwrap()
}

/// The command [`train`] runs.
fn train_cmd(dir: &Path, d: &Path, p: &Path, out: &str, extra: &[&str]) -> Command {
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
    c.args(extra);
    c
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
    let o = ok(bin("spl-localize")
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
    // Success says what was done and where the outputs are.
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(
        said.contains(&format!("spl-localize: {N} query frames scored (TW 3)"))
            && said.contains(&loc.display().to_string()),
        "{said}"
    );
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
    assert!(
        e.contains("--augment-noise differs: 0.5 in the checkpoint, 0.6 now"),
        "{e}"
    );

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

/// `--position-mode none` alone trains on descriptors (it used to fail with
/// "--inputs Both needs --positions"); without positions the error names the
/// option values as typed, and a contradiction names both options.
#[test]
fn position_mode_none_alone_trains_on_descriptors() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (d, _) = write_inputs(dir);
    let run = |out: &str, extra: &[&str]| {
        let mut c = bin("spl-train");
        c.args(["--reference", d.to_str().unwrap(), "--quiet"])
            .args(["--out", dir.join(out).to_str().unwrap()])
            .args(["--tw", "3", "--hidden", "8", "--epochs", "1"])
            .args(extra);
        c.output().unwrap()
    };
    ok(run("none", &["--position-mode", "none"]));
    let model: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("none/model.json")).unwrap())
            .unwrap();
    assert_eq!(model["config"]["inputs"], "descriptors", "{model}");
    let e = err(run("both", &[]));
    assert!(e.contains("--inputs both needs --positions"), "{e}");
    assert!(!e.contains("Both"), "an enum printed Debug-style: {e}");
    let e = err(run(
        "clash",
        &["--position-mode", "none", "--inputs", "both"],
    ));
    assert!(
        e.contains("--position-mode none drops positions") && e.contains("--inputs both"),
        "{e}"
    );
}

/// Runs spl-localize of `model` on `query` (+ `positions`) into `out`.
fn localize(model: &Path, query: &Path, positions: &Path, out: &Path, extra: &[&str]) -> Output {
    bin("spl-localize")
        .args(["--model", model.to_str().unwrap()])
        .args(["--query", query.to_str().unwrap()])
        .args(["--positions", positions.to_str().unwrap()])
        .args(["--out", out.to_str().unwrap()])
        .args(extra)
        .output()
        .unwrap()
}

/// Hidden `--force` staging folders of run `name` left in `dir`.
fn staging_folders(dir: &Path, name: &str) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let f = p.file_name().unwrap().to_string_lossy();
            f.starts_with(&format!(".{name}.new-")) || f.starts_with(&format!(".{name}.old-"))
        })
        .collect()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn force_killed_mid_training_leaves_the_old_run_complete() {
    super::init();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (d, p) = write_inputs(dir);
    ok(train(dir, &d, &p, "run", &[]));
    let run = dir.join("run");
    std::fs::write(run.join("notes.txt"), "mine").unwrap();
    let weights = std::fs::read(run.join("model.safetensors")).unwrap();
    let record = std::fs::read(run.join("run.json")).unwrap();
    // A long --force run over it, killed once it has checkpointed.
    let child = train_cmd(
        dir,
        &d,
        &p,
        "run",
        &[
            "--force",
            "--seed",
            "5",
            "--epochs",
            "10000000",
            "--checkpoint-every",
            "1",
        ],
    )
    .stderr(std::process::Stdio::null())
    .spawn()
    .unwrap();
    // Killed however this test ends (else a failed assertion leaves it running).
    struct KillOnDrop(std::process::Child);
    impl Drop for KillOnDrop {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let mut child = KillOnDrop(child);
    let t0 = std::time::Instant::now();
    loop {
        let started = staging_folders(dir, "run")
            .iter()
            .any(|s| s.join("checkpoint/state.json").exists());
        // (Before the fix, --force deleted the old run at its start.)
        if started || !run.join("model.json").exists() {
            break;
        }
        assert!(
            t0.elapsed().as_secs() < 120,
            "the --force run never checkpointed"
        );
        assert!(
            child.0.try_wait().unwrap().is_none(),
            "the --force run ended"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    child.0.kill().unwrap(); // SIGKILL
    child.0.wait().unwrap();
    assert!(
        std::fs::read(run.join("model.safetensors")).ok() == Some(weights.clone()),
        "the old model is gone or changed"
    );
    assert!(std::fs::read(run.join("run.json")).ok() == Some(record));
    assert_eq!(
        std::fs::read_to_string(run.join("notes.txt")).unwrap(),
        "mine"
    );
    let old = spl_model::Trained::load(&run, tch::Device::Cpu).unwrap();
    assert_eq!(old.meta.epochs_done, 6);
    assert_eq!(
        staging_folders(dir, "run").len(),
        1,
        "the killed run's folder"
    );
    // The next run clears what the killed one left, and its finished run
    // replaces the old one (other files kept).
    ok(train(dir, &d, &p, "run", &["--force", "--epochs", "2"]));
    assert!(staging_folders(dir, "run").is_empty());
    assert_eq!(json(&run.join("model.json"))["epochs_done"], 2);
    assert!(std::fs::read(run.join("model.safetensors")).unwrap() != weights);
    assert_eq!(
        std::fs::read_to_string(run.join("notes.txt")).unwrap(),
        "mine"
    );
    let log = std::fs::read_to_string(run.join("train_log.csv")).unwrap();
    assert_eq!(log.lines().count(), 3, "{log}");
}

#[test]
fn diverging_training_fails_and_keeps_the_previous_model() {
    super::init();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (d, p) = write_inputs(dir);
    ok(train(dir, &d, &p, "run", &[]));
    let weights = std::fs::read(dir.join("run/model.safetensors")).unwrap();
    let e = err(train(dir, &d, &p, "run", &["--force", "--lr", "1e30"]));
    assert!(
        e.contains("training diverged at epoch") && e.contains("try a lower --lr"),
        "{e}"
    );
    assert!(std::fs::read(dir.join("run/model.safetensors")).unwrap() == weights);
    assert_eq!(json(&dir.join("run/model.json"))["epochs_done"], 6);
    assert!(staging_folders(dir, "run").is_empty());
    // A first run that diverges writes no model.
    let e = err(train(dir, &d, &p, "fresh", &["--lr", "1e30"]));
    assert!(e.contains("diverged"), "{e}");
    assert!(!dir.join("fresh/model.json").exists());
    assert!(!dir.join("fresh/model.safetensors").exists());
    // Nothing was written, so the folder the run made is gone too.
    assert!(
        !dir.join("fresh").exists(),
        "an empty output folder was left"
    );
}

#[test]
fn localize_refuses_a_model_with_a_nan_weight() {
    super::init();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (d, p) = write_inputs(dir);
    ok(train(dir, &d, &p, "m", &["--epochs", "1"]));
    let w = dir.join("m/model.safetensors");
    let mut t = tch::Tensor::read_safetensors(&w).unwrap();
    let (_, bias) = t.iter_mut().find(|(k, _)| k == "head.bias").unwrap();
    let c = bias.copy();
    let _ = c.get(3).fill_(f64::NAN);
    *bias = c;
    tch::Tensor::write_safetensors(&t, &w).unwrap();
    for stream in [&[][..], &["--stream"][..]] {
        let out = dir.join("l");
        let e = err(localize(&dir.join("m"), &d, &p, &out, stream));
        assert!(
            e.contains("\"head.bias\"") && e.contains("1 non-finite value(s)"),
            "{e}"
        );
        assert!(!out.join("scores.npy").exists() && !out.join("matches.csv").exists());
    }
}

#[test]
fn resume_with_other_settings_names_each_differing_field() {
    super::init();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (d, p) = write_inputs(dir);
    ok(train(dir, &d, &p, "split", &["--epochs", "4"]));
    let e = err(train(
        dir,
        &d,
        &p,
        "split",
        &["--resume", "--lr", "0.01", "--seed", "3"],
    ));
    assert!(
        e.contains("--lr differs: 0.001 in the checkpoint, 0.01 now")
            && e.contains("--seed differs: 0 in the checkpoint, 3 now"),
        "{e}"
    );
    // Only the differing fields are listed.
    assert!(!e.contains("--tw") && !e.contains("sha256"), "{e}");
}

#[test]
fn a_query_shorter_than_tw_fails_in_batch_and_stream_modes() {
    super::init();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (d, p) = write_inputs(dir);
    ok(train(dir, &d, &p, "m", &["--epochs", "1"]));
    let desc = spl_core::npy::read_f32_2d(&d).unwrap();
    let short = dir.join("short.npy");
    spl_core::npy::write_f32(&short, &desc.slice(ndarray::s![..2, ..]).to_owned()).unwrap();
    let sp = dir.join("short.csv");
    std::fs::write(&sp, "0,0\n0.1,0.2\n").unwrap();
    let out = dir.join("l");
    for stream in [&[][..], &["--stream"][..]] {
        let e = err(localize(&dir.join("m"), &short, &sp, &out, stream));
        assert!(
            e.contains("short.npy") && e.contains("TW = 3") && e.contains("2 frame(s)"),
            "{stream:?}: {e}"
        );
        assert!(!out.join("matches.csv").exists(), "{stream:?}");
    }
    // From stdin: the count is known once the input ends.
    let mut c = bin("spl-localize")
        .args(["--model", dir.join("m").to_str().unwrap(), "--query", "-"])
        .args(["--out", out.to_str().unwrap(), "--stream"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    {
        use std::io::Write;
        let mut stdin = c.stdin.take().unwrap();
        for t in 0..2 {
            let mut v: Vec<String> = desc.row(t).iter().map(|x| x.to_string()).collect();
            v.extend(["0".into(), "0".into()]);
            writeln!(stdin, "{}", v.join(",")).unwrap();
        }
    }
    let e = err(c.wait_with_output().unwrap());
    assert!(
        e.contains("stdin") && e.contains("TW = 3") && e.contains("2 frame(s)"),
        "{e}"
    );
    assert!(!out.join("matches.csv").exists());
}

#[test]
fn zero_threads_is_refused_while_parsing_arguments() {
    for (exe, args) in [
        (
            env!("CARGO_BIN_EXE_spl-train"),
            &["--reference", "r.npy"][..],
        ),
        (
            env!("CARGO_BIN_EXE_spl-localize"),
            &["--model", "m", "--query", "q.npy"][..],
        ),
    ] {
        let o = Command::new(exe)
            .args(args)
            .args(["--out", "o", "--threads", "0"])
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        // clap's usage error, not a panic (101).
        assert_eq!(o.status.code(), Some(2), "{exe}: {e}");
        assert!(
            e.contains("invalid value '0' for '--threads") && e.contains("at least 1"),
            "{exe}: {e}"
        );
    }
}

#[test]
fn skipped_frames_pick_their_positions_and_are_recorded() {
    super::init();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (d, p) = write_inputs(dir);
    // The same 30 descriptor rows, as if frame 5 of 31 had been unreadable.
    let frames: Vec<usize> = (0..31).filter(|&f| f != 5).collect();
    let skip = dir.join("skip.npy");
    std::fs::copy(&d, &skip).unwrap();
    let sidecar = serde_json::json!({
        "format": "spl-descriptors/1",
        "frames": frames,
        "skipped": [{"image": "0005.png", "reason": "unreadable"}],
    });
    std::fs::write(dir.join("skip.json"), sidecar.to_string()).unwrap();
    // Positions of the 31 original frames; those of the kept rows are the
    // file `p` (row r = frame frames[r]), so frame 5 gets a position of its own.
    let rows: Vec<String> = std::fs::read_to_string(&p)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    let mut all = rows.clone();
    all.insert(5, "0.99,-0.99".into());
    let full = dir.join("full.csv");
    std::fs::write(&full, all.join("\n") + "\n").unwrap();

    // Trained on the sidecar's frames = trained on the rows' own positions.
    ok(train(dir, &skip, &full, "skip", &[]));
    ok(train(dir, &d, &p, "plain", &[]));
    let a = std::fs::read(dir.join("skip/model.safetensors")).unwrap();
    let b = std::fs::read(dir.join("plain/model.safetensors")).unwrap();
    assert!(a == b, "positions were not picked by frame");
    let meta = json(&dir.join("skip/model.json"));
    assert_eq!(meta["reference_row_frames"], serde_json::json!(frames));
    assert!(json(&dir.join("plain/model.json"))["reference_row_frames"].is_null());

    // A positions file with one row per kept row is refused, saying why.
    let e = err(train(dir, &skip, &p, "bad", &[]));
    assert!(
        e.contains("at least 31 rows") && e.contains("30 rows, one per descriptor row"),
        "{e}"
    );
    let e = err(train(dir, &skip, &short_positions(dir, 12), "bad", &[]));
    assert!(
        e.contains("at least 31 rows") && e.contains("got 12 rows"),
        "{e}"
    );

    // The query side, batch and stream: same scores, frames in run.json.
    for mode in [&[][..], &["--stream"][..]] {
        let (ls, lp) = (dir.join("ls"), dir.join("lp"));
        ok(localize(
            &dir.join("skip"),
            &skip,
            &full,
            &ls,
            &[&["--force"][..], mode].concat(),
        ));
        ok(localize(
            &dir.join("plain"),
            &d,
            &p,
            &lp,
            &[&["--force"][..], mode].concat(),
        ));
        let f = &json(&ls.join("run.json"))["frames"];
        assert_eq!(f["reference"], serde_json::json!(frames), "{mode:?}");
        assert_eq!(f["query"], serde_json::json!(frames), "{mode:?}");
        let f = spl_core::RunFrames::from_run_json(&json(&lp.join("run.json"))).unwrap();
        assert!(f.is_identity(), "{mode:?}");
        let (ma, mb) = (
            std::fs::read(ls.join("matches.csv")).unwrap(),
            std::fs::read(lp.join("matches.csv")).unwrap(),
        );
        assert!(ma == mb, "{mode:?}: matches differ");
    }
}

/// The first `n` rows of a positions file of the route.
fn short_positions(dir: &Path, n: usize) -> PathBuf {
    let p = dir.join(format!("first{n}.csv"));
    let text: String = (0..n).map(|t| format!("{},{}\n", t, t % 3)).collect();
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn train_and_localize_write_the_run_record() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (d, p) = write_inputs(dir);
    ok(train(dir, &d, &p, "rec", &["--epochs", "2"]));
    let run = json(&dir.join("rec/run.json"));
    let rec = spl_core::record::RunRecord::from_output(&run).expect("a run record");
    assert_eq!(
        (rec.tool.as_str(), rec.version.as_str()),
        ("spl-train", env!("CARGO_PKG_VERSION"))
    );
    assert_eq!(rec.git_commit, spl_core::record::git_commit());
    assert_eq!(rec.tch.as_deref(), Some("0.24.0"));
    assert!(
        rec.libtorch
            .as_deref()
            .is_some_and(|v| v.starts_with("2.11")),
        "{:?}",
        rec.libtorch
    );
    assert_eq!(rec.device.as_deref(), Some("cpu"));
    assert_eq!(rec.settings["options"]["epochs"], "2");
    assert_eq!(rec.settings["options"]["tw"], "3");
    assert_eq!(rec.settings["resolved"]["threads"], 1);
    assert_eq!(rec.settings["resolved"]["params"]["epochs"], 2);
    // The fields "record" had before the run record joined it are kept.
    assert_eq!(run["record"]["inputs"]["reference"], d.to_str().unwrap());
    assert_eq!(run["record"]["command"][0], rec.command[0]);

    let loc = dir.join("rec-loc");
    ok(localize(&dir.join("rec"), &d, &p, &loc, &[]));
    let run = json(&loc.join("run.json"));
    let rec = spl_core::record::RunRecord::from_output(&run).expect("a run record");
    assert_eq!(rec.tool, "spl-localize");
    assert_eq!(rec.git_commit, spl_core::record::git_commit());
    assert_eq!(rec.tch.as_deref(), Some("0.24.0"));
    assert_eq!(rec.settings["options"]["chunk"], "1024");
    assert_eq!(rec.settings["options"]["stream"], false);
    assert_eq!(rec.settings["resolved"]["tw"], 3);
    assert_eq!(rec.settings["resolved"]["threads"], 1);
    assert_eq!(run["tool"], "spl-localize");
}

#[test]
fn training_stops_once_top1_reaches_the_target_and_stays_stopped_on_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (d, p) = write_inputs(dir);
    let with = |extra: &[&str]| -> Vec<String> {
        ["--hidden", "32", "--lr", "0.01"]
            .iter()
            .chain(extra)
            .map(|s| s.to_string())
            .collect()
    };
    let run = |extra: &[&str]| {
        let a = with(extra);
        ok(train(
            dir,
            &d,
            &p,
            "early",
            &a.iter().map(String::as_str).collect::<Vec<_>>(),
        ));
    };
    run(&["--epochs", "400", "--stop-at-top1", "1"]);
    let log = spl_model::train::read_log(&dir.join("early/train_log.csv")).unwrap();
    let last = log.last().unwrap();
    assert!(last.epoch < 400, "never reached top-1 1.0 in 400 epochs");
    assert_eq!(last.top1, 1.0, "stopped at top-1 {}", last.top1);
    assert!(log[..log.len() - 1].iter().all(|e| e.top1 < 1.0));
    let record = json(&dir.join("early/run.json"));
    assert_eq!(record["stopped_early"], true, "{record}");
    assert_eq!(record["checkpoint"]["epochs_done"], last.epoch);
    // A resume with more epochs trains no further: the target was reached.
    let before = std::fs::read(dir.join("early/model.safetensors")).unwrap();
    run(&["--epochs", "500", "--stop-at-top1", "1", "--resume"]);
    let again = spl_model::train::read_log(&dir.join("early/train_log.csv")).unwrap();
    assert_eq!(again.len(), log.len());
    assert!(before == std::fs::read(dir.join("early/model.safetensors")).unwrap());
    // Without the target the same resume goes on to --epochs.
    run(&["--resume", "--epochs", &(last.epoch + 2).to_string()]);
    let log = spl_model::train::read_log(&dir.join("early/train_log.csv")).unwrap();
    assert_eq!(log.len() as u64, last.epoch + 2);
    assert_eq!(json(&dir.join("early/run.json"))["stopped_early"], false);
    for bad in ["0", "1.5", "nan"] {
        let e = err(train(dir, &d, &p, "bad", &["--stop-at-top1", bad]));
        assert!(
            e.contains("stop_at_top1") || e.contains("--stop-at-top1"),
            "{bad}: {e}"
        );
        assert!(
            !dir.join("bad").exists(),
            "{bad}: an output folder was left"
        );
    }
}

/// Issue 29: one run at a time in a folder. While another process holds
/// the claim on `--out`, spl-train and spl-localize fail at once, naming the
/// folder and its pid; once it is released, spl-localize's folder is one
/// run whose run.json names its files by digest.
#[test]
fn a_folder_another_run_is_writing_is_refused_naming_its_pid() {
    super::init();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (d, p) = write_inputs(dir);
    ok(train(dir, &d, &p, "m", &["--epochs", "1"]));
    let busy = dir.join("busy");
    let claim = spl_core::staging::Claim::take(&busy).unwrap();
    let holder = format!("another run (pid {})", std::process::id());
    let e = err(train(dir, &d, &p, "busy", &["--epochs", "1"]));
    assert!(e.contains(&holder) && e.contains("busy"), "{e}");
    let e = err(localize(&dir.join("m"), &d, &p, &busy, &[]));
    assert!(e.contains(&holder) && e.contains("busy"), "{e}");
    assert!(!busy.exists(), "a refused run wrote into the folder");
    drop(claim);
    ok(localize(&dir.join("m"), &d, &p, &busy, &[]));
    let run = json(&busy.join("run.json"));
    let m = spl_core::staging::RunManifest::from_run_json(&busy.join("run.json"), &run)
        .unwrap()
        .expect("run.json names its files");
    for f in ["scores.npy", "matches.csv"] {
        m.check(&busy, f, &std::fs::read(busy.join(f)).unwrap())
            .unwrap();
    }
    assert!(staging_folders(dir, "busy").is_empty());
}
