//! A run's outputs are one unit (issue 29): a second `spl-match` on an
//! `--out` that a run is writing fails at once, naming the folder and the
//! other run's pid; a run killed while it writes leaves the old run whole;
//! what a killed run left (its claim, its staging folder) is taken over by
//! the next run.

use super::{mix, spl_match, stderr};
use ndarray::Array2;
use spl_core::staging::RunManifest;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Two traversals of `n` frames × 64 dims; `n` = 3000 keeps SeqSLAM busy
/// for a second or more.
fn fixture(dir: &Path, n: usize) -> (String, String) {
    let r = Array2::from_shape_fn((n, 64), |(i, j)| (mix((i * 64 + j) as u64) >> 56) as f32);
    let q = r.mapv(|v| (v * 0.9 + 7.0).round());
    let (rp, qp) = (dir.join("ref.npy"), dir.join("query.npy"));
    spl_core::npy::write_f32(&rp, &r).unwrap();
    spl_core::npy::write_f32(&qp, &q).unwrap();
    (rp.display().to_string(), qp.display().to_string())
}

/// `spl-match METHOD` on the two traversals into `out`.
fn args<'a>(method: &'a str, r: &'a str, q: &'a str, out: &'a str, force: bool) -> Vec<&'a str> {
    let mut v = vec![
        method,
        "--reference",
        r,
        "--query",
        q,
        "--quiet",
        "--out",
        out,
    ];
    if force {
        v.push("--force");
    }
    v
}

fn start(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_spl-match"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits (up to 60 s) until `ready` holds.
fn wait_for(what: &str, ready: impl Fn() -> bool) {
    let t = Instant::now();
    while !ready() {
        assert!(t.elapsed() < Duration::from_secs(60), "waited for {what}");
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// The run id of the folder, after checking that each of its files is the
/// one its run.json names.
fn whole_run(out: &Path) -> String {
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
    let m = RunManifest::from_run_json(&out.join("run.json"), &json)
        .unwrap()
        .expect("run.json names its files");
    for f in ["scores.npy", "matches.csv"] {
        m.check(out, f, &std::fs::read(out.join(f)).unwrap())
            .unwrap();
    }
    m.run_id
}

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn lock_of(dir: &Path) -> PathBuf {
    dir.join(".out.lock")
}

#[test]
fn a_second_run_on_a_folder_being_written_fails_at_once_naming_the_first() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q) = fixture(dir.path(), 3000);
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let mut first = start(&args("seqslam", &r, &q, o, false));
    wait_for("the first run's claim", || lock_of(dir.path()).exists());
    let t = Instant::now();
    let second = spl_match(&args("seqslam", &r, &q, o, true));
    let waited = t.elapsed();
    assert!(!second.status.success(), "both runs claimed {o}");
    let e = stderr(&second);
    assert!(
        e.contains(
            &dir.path()
                .canonicalize()
                .unwrap()
                .join("out")
                .display()
                .to_string()
        ) && e.contains(&format!("pid {}", first.id()))
            && e.contains("another run"),
        "{e}"
    );
    assert!(
        waited < Duration::from_secs(5),
        "the second run waited {waited:?}"
    );
    let status = first.wait().unwrap();
    assert!(status.success(), "the first run failed");
    // The survivor's folder is one whole run, and nothing is left beside it.
    whole_run(&out);
    assert_eq!(entries(dir.path()), ["out", "query.npy", "ref.npy"]);
}

#[test]
fn racing_runs_on_one_folder_leave_one_whole_run() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q) = fixture(dir.path(), 400);
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let mut refused = 0;
    for _ in 0..10 {
        let a = start(&args("pairwise", &r, &q, o, true));
        let b = start(&args("seqslam", &r, &q, o, true));
        for c in [a, b] {
            let res = c.wait_with_output().unwrap();
            if !res.status.success() {
                let e = stderr(&res);
                assert!(e.contains("another run") && e.contains("is writing"), "{e}");
                refused += 1;
            }
        }
        whole_run(&out);
        assert_eq!(entries(dir.path()), ["out", "query.npy", "ref.npy"]);
    }
    eprintln!("{refused} of 20 runs found the folder claimed");
}

#[test]
fn a_run_killed_while_it_writes_leaves_the_old_run_whole() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q) = fixture(dir.path(), 3000);
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let ok = spl_match(&args("pairwise", &r, &q, o, false));
    assert!(ok.status.success(), "{}", stderr(&ok));
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let old = whole_run(&out);
    let mut victim = start(&args("seqslam", &r, &q, o, true));
    let staging = dir.path().join(format!(".out.new-{}", victim.id()));
    // Killed once it has begun writing its files into the staging folder.
    wait_for("the run's first file", || {
        std::fs::read_dir(&staging).is_ok_and(|mut d| d.next().is_some())
    });
    victim.kill().unwrap();
    victim.wait().unwrap();
    assert!(staging.is_dir(), "the run finished before it was killed");
    // The old run, whole, with the user's file.
    assert_eq!(whole_run(&out), old);
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    // The next run takes over the dead run's claim and clears its staging.
    assert!(lock_of(dir.path()).exists(), "no stale claim to take over");
    let next = spl_match(&args("pairwise", &r, &q, o, true));
    assert!(next.status.success(), "{}", stderr(&next));
    assert_ne!(whole_run(&out), old);
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    assert_eq!(entries(dir.path()), ["out", "query.npy", "ref.npy"]);
}
