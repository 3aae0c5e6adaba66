//! A method folder is read as one run (issue 29): `spl-eval` refuses a
//! folder whose files come from two runs, naming the file, and a folder
//! rewritten with `--force` while it is evaluated gives one run's report,
//! never a mix.

use ndarray::Array2;
use spl_baselines::run::{run as spl_match, MatchInputs, MethodSpec, RunConfig};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn spl_eval(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spl-eval"))
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Two traversals of `n` frames, the query a noisy copy of the reference.
fn traversals(dir: &Path, n: usize) -> (PathBuf, PathBuf) {
    let h = |i: usize| ((i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40) as f32 / 16_777_216.0;
    let r = Array2::from_shape_fn((n, 32), |(i, j)| h(i * 32 + j));
    let q = Array2::from_shape_fn((n, 32), |(i, j)| r[[i, j]] + 0.2 * h(7 + i * 32 + j));
    let (rp, qp) = (dir.join("ref.npy"), dir.join("query.npy"));
    spl_core::npy::write_f32(&rp, &r).unwrap();
    spl_core::npy::write_f32(&qp, &q).unwrap();
    (rp, qp)
}

fn config(method: MethodSpec, r: &Path, q: &Path, out: &Path, force: bool) -> RunConfig {
    RunConfig {
        method,
        inputs: MatchInputs::Traversals {
            reference: r.into(),
            query: q.into(),
        },
        pixel: spl_baselines::PixelParams::new(),
        out: out.into(),
        force,
        command: vec!["spl-match".into()],
        record: None,
        progress: None,
    }
}

fn pairwise() -> MethodSpec {
    MethodSpec::Pairwise(spl_baselines::PairwiseParams::new())
}

fn seqslam() -> MethodSpec {
    MethodSpec::SeqSlam(spl_baselines::SeqSlamParams::new())
}

fn sha(path: &Path) -> String {
    spl_core::sha256_file(path).unwrap()
}

#[test]
fn a_folder_mixing_two_runs_is_refused_naming_the_file() {
    let d = tempfile::tempdir().unwrap();
    let (r, q) = traversals(d.path(), 40);
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    spl_match(&config(pairwise(), &r, &q, &a, false)).unwrap();
    spl_match(&config(seqslam(), &r, &q, &b, false)).unwrap();
    let ok = spl_eval(
        &["evaluate", "--method", "B=b", "--out", "o", "--no-figures"],
        d.path(),
    );
    assert!(ok.status.success(), "{}", stderr(&ok));
    // One run's scores with the other run's matches and run.json, as two
    // runs racing on one --out left it before.
    std::fs::copy(a.join("scores.npy"), b.join("scores.npy")).unwrap();
    let o = spl_eval(
        &["evaluate", "--method", "B=b", "--out", "o2", "--no-figures"],
        d.path(),
    );
    assert!(!o.status.success(), "a mixed folder was evaluated");
    let e = stderr(&o);
    assert!(
        e.contains("b/scores.npy") && e.contains("two runs") && e.contains("run "),
        "{e}"
    );
    assert!(!d.path().join("o2").exists(), "nothing written on error");
}

#[test]
fn a_folder_rewritten_while_it_is_evaluated_gives_one_runs_report() {
    let d = tempfile::tempdir().unwrap();
    let (r, q) = traversals(d.path(), 300);
    // Each method's files, for telling the two runs apart by content.
    let mut pairs = Vec::new();
    for (name, m) in [("pw", pairwise()), ("seq", seqslam())] {
        let dir = d.path().join(name);
        spl_match(&config(m, &r, &q, &dir, false)).unwrap();
        pairs.push((sha(&dir.join("scores.npy")), sha(&dir.join("matches.csv"))));
    }
    let x = d.path().join("x");
    spl_match(&config(pairwise(), &r, &q, &x, false)).unwrap();
    let stop = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|s| {
        let writer = s.spawn(|| {
            let mut k = 0usize;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let m = if k % 2 == 0 { seqslam() } else { pairwise() };
                spl_match(&config(m, &r, &q, &x, true)).unwrap();
                k += 1;
            }
            k
        });
        let mut reports = 0;
        for i in 0..30 {
            let out = format!("o{i}");
            let o = spl_eval(
                &[
                    "evaluate",
                    "--method",
                    "X=x",
                    "--out",
                    &out,
                    "--no-figures",
                    "--tolerance",
                    "2",
                ],
                d.path(),
            );
            if !o.status.success() {
                // Only a folder replaced three times over while it was read
                // may be refused, and then by name.
                let e = stderr(&o);
                assert!(e.contains("two runs") || e.contains("lacks"), "{e}");
                continue;
            }
            let m: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(d.path().join(&out).join("metrics.json")).unwrap(),
            )
            .unwrap();
            let inputs = m["provenance"]["inputs"].as_array().unwrap();
            let of = |role: &str| {
                inputs
                    .iter()
                    .find(|f| f["role"] == role)
                    .unwrap_or_else(|| panic!("no {role} input: {m}"))["sha256"]
                    .as_str()
                    .unwrap()
                    .to_string()
            };
            let got = (of("scores"), of("matches"));
            assert!(
                pairs.contains(&got),
                "report {i} mixes two runs: scores {} with matches {}",
                got.0,
                got.1
            );
            reports += 1;
        }
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let rewrites = writer.join().unwrap();
        assert!(rewrites >= 2, "the folder was rewritten {rewrites} times");
        assert!(reports >= 20, "only {reports} of 30 reports");
    });
}

#[test]
fn the_evaluation_folder_is_one_run_and_claimed_while_written() {
    let d = tempfile::tempdir().unwrap();
    let (r, q) = traversals(d.path(), 40);
    spl_match(&config(pairwise(), &r, &q, &d.path().join("a"), false)).unwrap();
    let eval = |out: &str, extra: &[&str]| {
        let mut args = vec![
            "evaluate",
            "--method",
            "A=a",
            "--out",
            out,
            "--tolerance",
            "2",
        ];
        args.extend(extra);
        spl_eval(&args, d.path())
    };
    let o = eval("e", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = d.path().join("e");
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(e.join("metrics.json")).unwrap()).unwrap();
    let manifest = spl_core::staging::RunManifest::from_run_json(&e.join("metrics.json"), &m)
        .unwrap()
        .expect("metrics.json names the run's files");
    for f in [
        "metrics.csv",
        "pr_curves.csv",
        "report.md",
        "pr.png",
        "pr.svg",
    ] {
        manifest
            .check(&e, f, &std::fs::read(e.join(f)).unwrap())
            .unwrap();
    }
    // A run without figures replaces the older run's figures too.
    let o = eval("e", &["--no-figures", "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!e.join("pr.png").exists(), "an older run's figure was kept");
    // While another process holds the folder, the evaluation fails at once.
    let claim = spl_core::staging::Claim::take(&e).unwrap();
    let o = eval("e", &["--no-figures", "--force"]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains(&format!("another run (pid {})", std::process::id())),
        "{err}"
    );
    drop(claim);
}
