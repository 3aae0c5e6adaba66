//! Tests of `staging.rs`: claims on an output folder, staged runs swapped in
//! as one unit, recovery after a kill, and run manifests.

use super::*;

const RUN: [&str; 2] = ["model.json", "checkpoint"];

fn put(dir: &Path, file: &str, text: &str) {
    let p = dir.join(file);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, text).unwrap();
}

fn read(dir: &Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file)).unwrap()
}

/// The pid of a process that has exited.
fn dead_pid() -> u32 {
    let mut c = std::process::Command::new("true").spawn().unwrap();
    let pid = c.id();
    c.wait().unwrap();
    assert!(!alive(pid));
    pid
}

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn commit_swaps_in_the_new_run_and_keeps_other_files() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    put(&out, "model.json", "old");
    put(&out, "checkpoint/state.json", "old state");
    put(&out, "notes.txt", "mine");
    let s = Staging::begin(&out).unwrap();
    assert_eq!(
        s.dir().parent().unwrap(),
        tmp.path().canonicalize().unwrap()
    );
    put(s.dir(), "model.json", "new");
    // Until the commit, `out` is the old run.
    assert_eq!(read(&out, "model.json"), "old");
    s.commit(&RUN).unwrap();
    assert_eq!(read(&out, "model.json"), "new");
    assert_eq!(read(&out, "notes.txt"), "mine");
    assert!(!out.join("checkpoint").exists(), "old run files kept");
    assert_eq!(entries(tmp.path()), ["run"], "a sibling is left");
}

#[test]
fn commit_without_an_old_run_renames_the_new_one_into_place() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("deeper/run");
    let s = Staging::begin(&out).unwrap();
    put(s.dir(), "model.json", "new");
    assert!(!out.exists());
    s.commit(&RUN).unwrap();
    assert_eq!(read(&out, "model.json"), "new");
    assert_eq!(entries(&tmp.path().join("deeper")), ["run"]);
}

#[test]
fn an_uncommitted_run_is_removed_and_the_old_one_kept() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    put(&out, "model.json", "old");
    {
        let s = Staging::begin(&out).unwrap();
        put(s.dir(), "model.json", "half");
    }
    assert_eq!(read(&out, "model.json"), "old");
    assert_eq!(entries(tmp.path()), ["run"]);
}

#[test]
fn recover_discards_dead_siblings_and_keeps_live_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    put(&out, "model.json", "old");
    let pid = dead_pid();
    // A run killed mid-training, and one whose exchange happened but not
    // the tidying (it holds the replaced run and a user's file).
    put(
        &tmp.path().join(format!(".run.new-{pid}")),
        "checkpoint/x",
        "",
    );
    let pid2 = dead_pid();
    assert_ne!(pid, pid2);
    let swapped = tmp.path().join(format!(".run.new-{pid2}"));
    put(&swapped, "model.json", "older");
    put(&swapped, "notes.txt", "mine");
    let live = tmp.path().join(format!(".run.new-{}", std::process::id()));
    put(&live, "model.json", "in progress");
    put(tmp.path(), ".other.new-1/model.json", "not ours");
    recover(&out, &RUN).unwrap();
    assert_eq!(
        entries(tmp.path()),
        [
            ".other.new-1",
            &format!(".run.new-{}", std::process::id()),
            "run"
        ]
    );
    assert_eq!(read(&out, "model.json"), "old");
    assert_eq!(read(&out, "notes.txt"), "mine");
}

#[test]
fn recover_puts_back_an_old_run_cut_off_between_two_renames() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let pid = dead_pid();
    put(
        &tmp.path().join(format!(".run.old-{pid}")),
        "model.json",
        "old",
    );
    put(
        &tmp.path().join(format!(".run.new-{pid}")),
        "model.json",
        "new",
    );
    recover(&out, &RUN).unwrap();
    assert_eq!(read(&out, "model.json"), "old");
    assert_eq!(entries(tmp.path()), ["run"]);
}

#[test]
fn a_second_claim_fails_at_once_naming_the_folder_and_the_holder() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let first = Claim::take(&out).unwrap();
    let t = std::time::Instant::now();
    let err = Claim::take(&out).unwrap_err();
    assert!(t.elapsed().as_secs_f64() < 2.0, "the second claim waited");
    let msg = err.to_string();
    let resolved = tmp.path().canonicalize().unwrap().join("run");
    assert!(
        msg.contains(&resolved.display().to_string())
            && msg.contains(&format!("pid {}", std::process::id())),
        "{msg}"
    );
    drop(first);
    // Released: the lock file is gone and the folder can be claimed.
    assert_eq!(entries(tmp.path()), Vec::<String>::new());
    let again = Claim::take(&out).unwrap();
    drop(again);
}

#[test]
fn a_stale_claim_of_a_dead_process_is_taken_over() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    put(&out, "scores.npy", "old");
    let pid = dead_pid();
    // What a run killed mid-write leaves: its lock file (no longer
    // locked: the kernel released it with the process) and its staging.
    put(tmp.path(), ".run.lock", &format!("{pid}\n"));
    put(
        &tmp.path().join(format!(".run.new-{pid}")),
        "scores.npy",
        "half",
    );
    let mut run = RunOutput::begin(&out, &["scores.npy", "run.json"], true).unwrap();
    assert_eq!(
        read(tmp.path(), ".run.lock").trim(),
        std::process::id().to_string()
    );
    assert!(!tmp.path().join(format!(".run.new-{pid}")).exists());
    run.write("scores.npy", b"new").unwrap();
    run.write_run_json("run.json", &serde_json::json!({}))
        .unwrap();
    run.commit().unwrap();
    assert_eq!(read(&out, "scores.npy"), "new");
    assert_eq!(entries(tmp.path()), ["run"]);
}

#[test]
fn existing_run_files_are_refused_without_force() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    put(&out, "run.json", "{}");
    let err = RunOutput::begin(&out, &["scores.npy", "run.json"], false)
        .unwrap_err()
        .to_string();
    assert!(err.contains("run.json") && err.contains("--force"), "{err}");
    assert_eq!(entries(tmp.path()), ["run"], "claim or staging left");
}

#[test]
fn the_manifest_names_a_file_of_another_run() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let mut run = RunOutput::begin(&out, &["a.csv", "b.csv", "run.json"], false).unwrap();
    run.write("a.csv", b"one").unwrap();
    std::fs::write(run.path("b.csv"), b"two").unwrap();
    run.add("b.csv").unwrap();
    let id = run.run_id().to_string();
    run.write_run_json("run.json", &serde_json::json!({"tool": "t"}))
        .unwrap();
    run.commit().unwrap();
    let json: Value = serde_json::from_str(&read(&out, "run.json")).unwrap();
    assert_eq!(json["tool"], "t");
    let m = RunManifest::from_run_json(&out.join("run.json"), &json)
        .unwrap()
        .unwrap();
    assert_eq!(m.run_id, id);
    m.check(&out, "a.csv", b"one").unwrap();
    m.check(&out, "b.csv", b"two").unwrap();
    let err = m.check(&out, "b.csv", b"TWO").unwrap_err().to_string();
    assert!(
        err.contains("b.csv") && err.contains(&id) && err.contains("two runs"),
        "{err}"
    );
    let err = m.check(&out, "c.csv", b"").unwrap_err().to_string();
    assert!(
        err.contains("c.csv") && err.contains("another run"),
        "{err}"
    );
    assert_eq!(
        RunManifest::from_run_json(&out, &serde_json::json!({"method": "x"})).unwrap(),
        None
    );
}

#[test]
fn the_manifest_appended_to_a_json_text_keeps_its_order() {
    let tmp = tempfile::tempdir().unwrap();
    let mut run = RunOutput::begin(&tmp.path().join("r"), &["a"], false).unwrap();
    run.write("a", b"x").unwrap();
    let text = "{\n  \"z\": 1,\n  \"a\": [\n    2\n  ]\n}\n";
    let with = run.append_manifest(text).unwrap();
    assert!(with.starts_with("{\n  \"z\": 1,\n  \"a\": [\n    2\n  ],\n  \"run_id\""));
    let v: Value = serde_json::from_str(&with).unwrap();
    let m = RunManifest::from_run_json(Path::new("m.json"), &v)
        .unwrap()
        .unwrap();
    assert_eq!(m.run_id, run.run_id());
    m.check(run.dir(), "a", b"x").unwrap();
    assert_eq!(
        run.append_manifest("{}").map(|t| t.contains("run_files")),
        Some(true)
    );
    assert_eq!(run.append_manifest("[1]"), None);
}
