//! The `spl-perturb` binary on a small fixture and, when the offline mirror is
//! present, on Gardens Point's positions.

use ndarray::Array2;
use spl_core::perturb::mean_step;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spl-perturb"))
        .args(args)
        .output()
        .expect("run spl-perturb")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Deterministic pseudo-random descriptors (xorshift64*), `[n × d]`.
fn random_descriptors(n: usize, d: usize, seed: u64) -> Array2<f32> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    Array2::from_shape_simple_fn((n, d), || {
        s ^= s >> 12;
        s ^= s << 25;
        s ^= s >> 27;
        let r = s.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (r >> 40) as f32 / (1u64 << 24) as f32 - 0.5
    })
}

fn write_positions(path: &Path, p: &Array2<f64>) {
    spl_core::positions::write(path, p.view()).unwrap();
}

/// A small query: descriptors `q.npy` and positions `q.csv` of a curved route.
struct Fixture {
    _dir: tempfile::TempDir,
    root: PathBuf,
    desc: PathBuf,
    pos: PathBuf,
    d: Array2<f32>,
    p: Array2<f64>,
}

fn fixture(n: usize) -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().to_path_buf();
    let p = Array2::from_shape_fn((n, 2), |(t, c)| {
        let a = t as f64 * 0.1;
        if c == 0 {
            3.0 * t as f64 + 5.0 * a.cos()
        } else {
            2.0 * t as f64 + 5.0 * a.sin()
        }
    });
    let d = random_descriptors(n, 8, 1);
    let desc = root.join("q.npy");
    let pos = root.join("q.csv");
    spl_core::npy::write_f32(&desc, &d).unwrap();
    write_positions(&pos, &p);
    Fixture {
        _dir: dir,
        root,
        desc,
        pos,
        d,
        p,
    }
}

/// The outputs of one run, read back.
struct Outputs {
    d: Array2<f32>,
    p: Array2<f64>,
    map: Vec<(usize, usize)>,
    json: serde_json::Value,
}

fn read_outputs(dir: &Path) -> Outputs {
    let d = spl_core::npy::read_f32_2d(&dir.join("descriptors.npy")).unwrap();
    let p = spl_core::positions::read(&dir.join("positions.csv")).unwrap();
    let text = std::fs::read_to_string(dir.join("query_map.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("query,reference"), "query_map header");
    let map = lines
        .map(|l| {
            let (q, r) = l.split_once(',').expect("two fields");
            (q.parse().unwrap(), r.parse().unwrap())
        })
        .collect();
    let json =
        serde_json::from_str(&std::fs::read_to_string(dir.join("perturbation.json")).unwrap())
            .unwrap();
    Outputs { d, p, map, json }
}

/// Outputs are paired: query i of the map is output row i, and its descriptor
/// is the input row the map names; returns the frame list.
fn check_paired(o: &Outputs, d: &Array2<f32>, n: usize) -> Vec<usize> {
    let m = o.d.nrows();
    assert_eq!(o.p.nrows(), m, "positions rows");
    assert_eq!(o.map.len(), m, "query_map rows");
    assert_eq!(o.d.ncols(), d.ncols());
    let mut prev = 0;
    for (i, &(q, r)) in o.map.iter().enumerate() {
        assert_eq!(q, i, "queries are 0..M in order");
        assert!(r < n, "reference {r} out of range");
        assert!(r >= prev, "original frames never go back");
        prev = r;
        assert_eq!(o.d.row(i), d.row(r), "descriptor row {i} is input row {r}");
    }
    assert_eq!(o.json["frames"]["input"], n);
    assert_eq!(o.json["frames"]["output"], m);
    o.map.iter().map(|&(_, r)| r).collect()
}

#[test]
fn fixture_outputs_are_paired_and_recorded() {
    let f = fixture(80);
    let out = f.root.join("out");
    let o = run(&[
        "--descriptors",
        f.desc.to_str().unwrap(),
        "--positions",
        f.pos.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--speed",
        "1.6",
        "--speed-variation",
        "0.3",
        "--speed-period",
        "20",
        "--noise",
        "0.25",
        "--drift",
        "0.02",
        "--offset",
        "-1,2",
        "--unit",
        "steps",
        "--seed",
        "5",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let r = read_outputs(&out);
    let rec = spl_core::record::RunRecord::from_output(&r.json).expect("a run record");
    assert_eq!(
        (rec.tool.as_str(), rec.version.as_str()),
        ("spl-perturb", env!("CARGO_PKG_VERSION"))
    );
    assert_eq!(rec.git_commit, spl_core::record::git_commit());
    assert_eq!((rec.tch, rec.device), (None, None));
    assert_eq!(rec.settings["options"]["speed"], "1.6");
    assert_eq!(rec.settings["options"]["offset"], "-1,2");
    assert_eq!(rec.settings["options"]["force"], false);
    assert_eq!(rec.settings["resolved"]["scale"], r.json["scale"]);
    assert_eq!(r.json["tool"], "spl-perturb");
    let frames = check_paired(&r, &f.d, 80);
    assert!(
        frames.len() > 40 && frames.len() < 60,
        "{} frames",
        frames.len()
    );
    assert!(
        frames.windows(2).all(|w| w[1] > w[0]),
        "1.6 × (1 ± 0.3) > 1 never repeats"
    );
    assert!(
        frames.windows(2).any(|w| w[1] - w[0] >= 2),
        "frames skipped"
    );

    let step = mean_step(f.p.view());
    let j = &r.json;
    assert_eq!(j["tool"], "spl-perturb");
    assert_eq!(j["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(j["perturbation"]["seed"], 5);
    assert_eq!(j["perturbation"]["unit"], "steps");
    assert_eq!(j["perturbation"]["speed"], 1.6);
    assert_eq!(j["perturbation"]["offset"], serde_json::json!([-1.0, 2.0]));
    assert!((j["scale"].as_f64().unwrap() - step).abs() < 1e-12, "{j}");
    assert_eq!(
        j["inputs"]["descriptors"]["sha256"],
        spl_core::sha256_file(&f.desc).unwrap()
    );
    assert_eq!(
        j["inputs"]["positions"]["sha256"],
        spl_core::sha256_file(&f.pos).unwrap()
    );
    assert_eq!(j["inputs"]["descriptors"]["dim"], 8);
    let skipped = (0..80).filter(|k| !frames.contains(k)).count();
    assert_eq!(j["frames"]["input_frames_skipped"], skipped);

    // The positions moved by about the offset (in steps), not by the noise alone.
    let m = frames.len();
    let mean_dx: f64 = (0..m)
        .map(|i| r.p[[i, 0]] - f.p[[frames[i], 0]])
        .sum::<f64>()
        / m as f64;
    let mean_dy: f64 = (0..m)
        .map(|i| r.p[[i, 1]] - f.p[[frames[i], 1]])
        .sum::<f64>()
        / m as f64;
    assert!(
        (mean_dx + step).abs() < 0.5 * step,
        "dx {mean_dx}, step {step}"
    );
    assert!(
        (mean_dy - 2.0 * step).abs() < 0.5 * step,
        "dy {mean_dy}, step {step}"
    );
}

#[test]
fn offset_alone_is_exact_and_positions_keep_full_precision() {
    let f = fixture(30);
    let out = f.root.join("o");
    let o = run(&[
        "--descriptors",
        f.desc.to_str().unwrap(),
        "--positions",
        f.pos.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--offset",
        "0.1,-0.3",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let r = read_outputs(&out);
    assert_eq!(check_paired(&r, &f.d, 30), (0..30).collect::<Vec<_>>());
    assert_eq!(r.d, f.d, "identity speed keeps every descriptor");
    for t in 0..30 {
        // Exact: the CSV round-trips every f64 bit.
        assert_eq!(r.p[[t, 0]], f.p[[t, 0]] + 0.1, "row {t}");
        assert_eq!(r.p[[t, 1]], f.p[[t, 1]] - 0.3, "row {t}");
    }
    assert_eq!(r.json["scale"], 1.0);
}

#[test]
fn slower_query_repeats_frames_and_npy_positions_work() {
    let f = fixture(40);
    let pos_npy = f.root.join("q_pos.npy");
    spl_core::npy::write_f64(&pos_npy, &f.p).unwrap();
    let out = f.root.join("slow");
    let o = run(&[
        "--descriptors",
        f.desc.to_str().unwrap(),
        "--positions",
        pos_npy.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--speed",
        "0.5",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let r = read_outputs(&out);
    let frames = check_paired(&r, &f.d, 40);
    assert_eq!(frames.len(), 79);
    assert!(frames.windows(2).all(|w| w[1] - w[0] <= 1));
    assert!(frames.windows(2).filter(|w| w[1] == w[0]).count() >= 38);
    for (i, &k) in frames.iter().enumerate() {
        assert_eq!(
            r.p.row(i),
            f.p.row(k),
            "no position model: positions are the originals"
        );
    }
    assert_eq!(r.json["frames"]["output_frames_repeated"], 39);
}

/// `--pieces 3`: every frame once, out of order, the jumps recorded where
/// the map breaks, descriptors and positions still paired; `--pieces` past
/// the frames is refused naming the flag.
#[test]
fn pieces_play_the_query_out_of_order_and_record_the_jumps() {
    let f = fixture(30);
    let out = f.root.join("cut");
    let args = |out: &Path, pieces: &str| {
        let mut a = vec![
            "--descriptors",
            f.desc.to_str().unwrap(),
            "--positions",
            f.pos.to_str().unwrap(),
        ];
        a.extend(["--pieces", pieces, "--seed", "7", "--out"]);
        a.push(out.to_str().unwrap());
        a.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let a = args(&out, "3");
    let o = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", text(&o));
    let r = read_outputs(&out);
    let frames: Vec<usize> = r.map.iter().map(|&(_, f)| f).collect();
    let mut sorted = frames.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, (0..30).collect::<Vec<_>>());
    assert_ne!(frames[0], 0, "starts mid-route");
    let jumps: Vec<usize> = (1..30)
        .filter(|&i| frames[i] != frames[i - 1] + 1)
        .collect();
    assert_eq!(r.json["jumps"], serde_json::json!(jumps));
    assert_eq!(jumps.len(), 2);
    for (i, &k) in frames.iter().enumerate() {
        assert_eq!(r.d.row(i), f.d.row(k));
        assert_eq!(r.p.row(i), f.p.row(k));
    }
    let a = args(&f.root.join("too-many"), "31");
    let o = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(!o.status.success());
    assert!(text(&o).contains("--pieces 31"), "{}", text(&o));
}

#[test]
fn seeded_runs_are_identical_and_seeds_differ() {
    let f = fixture(60);
    let args = |out: &Path, seed: &str| -> Output {
        run(&[
            "--descriptors",
            f.desc.to_str().unwrap(),
            "--positions",
            f.pos.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--speed",
            "1.2",
            "--speed-variation",
            "0.5",
            "--noise",
            "1.5",
            "--drift",
            "0.05",
            "--seed",
            seed,
        ])
    };
    let (a, b, c) = (f.root.join("a"), f.root.join("b"), f.root.join("c"));
    for (dir, seed) in [(&a, "9"), (&b, "9"), (&c, "10")] {
        let o = args(dir, seed);
        assert!(o.status.success(), "{}", text(&o));
    }
    for name in ["descriptors.npy", "positions.csv", "query_map.csv"] {
        assert_eq!(
            std::fs::read(a.join(name)).unwrap(),
            std::fs::read(b.join(name)).unwrap(),
            "{name} differs between two runs with one seed"
        );
    }
    // perturbation.json too, but for its run record (the time, the command
    // line) and its run's id.
    let without_record = |dir: &Path| {
        let mut j = read_outputs(dir).json;
        assert!(j.as_object_mut().unwrap().remove("record").is_some());
        assert!(j.as_object_mut().unwrap().remove("run_id").is_some());
        j
    };
    assert_eq!(without_record(&a), without_record(&b));
    assert_ne!(
        std::fs::read(a.join("positions.csv")).unwrap(),
        std::fs::read(c.join("positions.csv")).unwrap()
    );
    assert_ne!(
        std::fs::read(a.join("query_map.csv")).unwrap(),
        std::fs::read(c.join("query_map.csv")).unwrap()
    );
}

#[test]
fn existing_outputs_need_force() {
    let f = fixture(20);
    let out = f.root.join("out");
    let base = [
        "--descriptors",
        f.desc.to_str().unwrap(),
        "--positions",
        f.pos.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--noise",
        "1",
    ];
    let first = run(&[&base[..], &["--seed", "1"][..]].concat());
    assert!(first.status.success(), "{}", text(&first));
    let before = std::fs::read(out.join("positions.csv")).unwrap();

    let refused = run(&[&base[..], &["--seed", "2"][..]].concat());
    assert!(!refused.status.success());
    let t = text(&refused);
    assert!(
        t.contains("descriptors.npy") && t.contains("already exists") && t.contains("--force"),
        "{t}"
    );
    assert_eq!(std::fs::read(out.join("positions.csv")).unwrap(), before);

    let forced = run(&[&base[..], &["--seed", "2", "--force"][..]].concat());
    assert!(forced.status.success(), "{}", text(&forced));
    assert_ne!(std::fs::read(out.join("positions.csv")).unwrap(), before);
    let r = read_outputs(&out);
    assert_eq!(r.json["perturbation"]["seed"], 2);
}

#[test]
fn bad_flags_and_inputs_are_named() {
    let f = fixture(20);
    let out = f.root.join("out");
    let with = |extra: &[&str]| -> String {
        let o = run(&[
            &[
                "--descriptors",
                f.desc.to_str().unwrap(),
                "--positions",
                f.pos.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ][..],
            extra,
        ]
        .concat());
        assert!(!o.status.success(), "{extra:?} should fail");
        text(&o)
    };
    for (extra, needles) in [
        (&["--noise", "-1"][..], &["--noise", "-1", "≥ 0"][..]),
        (&["--noise", "nan"], &["--noise", "NaN"]),
        (&["--drift", "-0.5"], &["--drift", "-0.5"]),
        (&["--speed", "0"], &["--speed", "0", "> 0"]),
        (
            &["--speed-variation", "1.2"],
            &["--speed-variation", "1.2", "[0, 1)"],
        ),
        (&["--speed-period", "0"], &["--speed-period", "0"]),
        (&["--offset", "1"], &["--offset", "DX,DY"]),
        (&["--offset", "1,x"], &["--offset", "`x`"]),
        (&["--unit", "metres"], &["--unit", "metres"]),
        (&["--speed", "fast"], &["--speed", "fast"]),
    ] {
        let t = with(extra);
        for n in needles {
            assert!(t.contains(n), "{extra:?}: {t:?} should contain {n:?}");
        }
    }
    assert!(!out.exists(), "a refused run writes nothing");

    // Row counts that differ name both files.
    let short = f.root.join("short.csv");
    write_positions(
        &short,
        &f.p.slice_axis(ndarray::Axis(0), (..19).into()).to_owned(),
    );
    let o = run(&[
        "--descriptors",
        f.desc.to_str().unwrap(),
        "--positions",
        short.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let t = text(&o);
    assert!(!o.status.success());
    assert!(
        t.contains("q.npy has 20 rows") && t.contains("short.csv has 19"),
        "{t}"
    );

    // Non-finite values and unparsable rows name the file (and line).
    let mut bad_d = f.d.clone();
    bad_d[[3, 2]] = f32::INFINITY;
    let bad_desc = f.root.join("bad.npy");
    spl_core::npy::write_f32(&bad_desc, &bad_d).unwrap();
    let o = run(&[
        "--descriptors",
        bad_desc.to_str().unwrap(),
        "--positions",
        f.pos.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let t = text(&o);
    assert!(!o.status.success());
    assert!(
        t.contains("--descriptors") && t.contains("bad.npy") && t.contains("row 3"),
        "{t}"
    );

    let bad_pos = f.root.join("bad.csv");
    std::fs::write(&bad_pos, "0,0\n1,nan\n").unwrap();
    let o = run(&[
        "--descriptors",
        f.desc.to_str().unwrap(),
        "--positions",
        bad_pos.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let t = text(&o);
    assert!(!o.status.success());
    assert!(t.contains("bad.csv: line 2"), "{t}");

    let missing = f.root.join("missing.npy");
    let o = run(&[
        "--descriptors",
        missing.to_str().unwrap(),
        "--positions",
        f.pos.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let t = text(&o);
    assert!(!o.status.success());
    assert!(
        t.contains("--descriptors") && t.contains("missing.npy"),
        "{t}"
    );

    // Unit steps on positions that never move.
    let still = f.root.join("still.csv");
    write_positions(&still, &Array2::from_elem((20, 2), 1.0));
    let o = run(&[
        "--descriptors",
        f.desc.to_str().unwrap(),
        "--positions",
        still.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--noise",
        "1",
        "--unit",
        "steps",
    ]);
    let t = text(&o);
    assert!(!o.status.success());
    assert!(
        t.contains("--unit steps") && t.contains("mean step is 0"),
        "{t}"
    );
    assert!(!out.exists(), "a refused run writes nothing");
}

#[test]
fn help_explains_every_model_with_an_example() {
    let o = run(&["--help"]);
    assert!(o.status.success());
    let t = text(&o);
    for needle in [
        "--noise",
        "--drift",
        "--offset",
        "--speed",
        "--speed-variation",
        "--speed-period",
        "--unit",
        "--seed",
        "--force",
        "RATE·sqrt(s·D)",
        "mean inter-frame steps",
        "query_map.csv",
        "Example",
        "spl-eval evaluate",
    ] {
        assert!(t.contains(needle), "--help lacks {needle:?}");
    }
}

#[test]
fn gardens_point_positions_from_the_mirror() {
    let Some(mirror) = spl_core::data_mirror() else {
        println!("skipped: no offline data mirror (set SPL_DATA_MIRROR to run this test)");
        return;
    };
    let gp = mirror.join("gardens_point").join("positions_synthetic.csv");
    if !gp.is_file() {
        println!("skipped: {} not in the mirror", gp.display());
        return;
    }
    let p = spl_core::positions::read(&gp).unwrap();
    let n = p.nrows();
    assert_eq!(n, 200);
    let dir = tempfile::tempdir().unwrap();
    let desc = dir.path().join("night_right.npy");
    let d = random_descriptors(n, 16, 7);
    spl_core::npy::write_f32(&desc, &d).unwrap();
    let go = |out: &Path| -> Output {
        run(&[
            "--descriptors",
            desc.to_str().unwrap(),
            "--positions",
            gp.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--speed",
            "2",
            "--speed-variation",
            "0.25",
            "--speed-period",
            "30",
            "--noise",
            "1",
            "--unit",
            "steps",
            "--seed",
            "3",
        ])
    };
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    for out in [&a, &b] {
        let o = go(out);
        assert!(o.status.success(), "{}", text(&o));
    }
    let r = read_outputs(&a);
    let frames = check_paired(&r, &d, n);
    assert!(
        (90..=110).contains(&frames.len()),
        "{} frames",
        frames.len()
    );
    for w in frames.windows(2) {
        assert!((1..=3).contains(&(w[1] - w[0])), "{} → {}", w[0], w[1]);
    }
    for name in ["descriptors.npy", "positions.csv", "query_map.csv"] {
        assert_eq!(
            std::fs::read(a.join(name)).unwrap(),
            std::fs::read(b.join(name)).unwrap(),
            "{name}"
        );
    }
    // σ = 1 step: the errors have about the mean step as standard deviation.
    let step = mean_step(p.view());
    assert!((r.json["scale"].as_f64().unwrap() - step).abs() < 1e-12);
    let errs: Vec<f64> = frames
        .iter()
        .enumerate()
        .flat_map(|(i, &k)| [r.p[[i, 0]] - p[[k, 0]], r.p[[i, 1]] - p[[k, 1]]])
        .collect();
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    assert!(
        rms > 0.8 * step && rms < 1.2 * step,
        "rms {rms}, step {step}"
    );
    println!(
        "Gardens Point: {n} → {} frames, mean step {step:.5}, noise rms {rms:.5}",
        frames.len()
    );
}

/// Issue 13 (`spl-extract --skip-bad`): the input's frame 4 was unreadable, so
/// its 9 descriptor rows are frames 0, 1, 2, 3, 5, …, 9 while the positions
/// file has all 10 frames. Row r takes its frame's position, and the query
/// map names original frames. (This was refused: 9 rows against 10 positions.)
#[test]
fn rows_left_out_by_skip_bad_take_their_frames_positions() {
    let f = fixture(10);
    let qf = [0usize, 1, 2, 3, 5, 6, 7, 8, 9];
    let d = f.d.select(ndarray::Axis(0), &qf);
    let desc = f.root.join("skipped.npy");
    spl_core::npy::write_f32(&desc, &d).unwrap();
    let sidecar = serde_json::json!({
        "format": "spl-descriptors/1",
        "frames": qf,
        "skipped": [{"image": "Image004.jpg", "reason": "truncated JPEG"}],
    });
    std::fs::write(f.root.join("skipped.json"), sidecar.to_string()).unwrap();
    let out = f.root.join("o");
    let o = run(&[
        "--descriptors",
        desc.to_str().unwrap(),
        "--positions",
        f.pos.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--offset",
        "1,0",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let r = read_outputs(&out);
    assert_eq!(r.d, d, "speed 1 keeps every row");
    let map: Vec<usize> = r.map.iter().map(|&(_, f)| f).collect();
    assert_eq!(map, qf, "the map names original frames");
    for (k, &frame) in qf.iter().enumerate() {
        // Offset only: exact (the CSV round-trips every f64 bit).
        assert_eq!(r.p[[k, 0]], f.p[[frame, 0]] + 1.0, "row {k}");
        assert_eq!(r.p[[k, 1]], f.p[[frame, 1]], "row {k}");
    }
    assert_eq!(
        r.json["inputs"]["descriptors"]["row_frames"],
        serde_json::json!(qf)
    );

    // A positions file too short for the last row's frame is named.
    let short = f.root.join("short.csv");
    let text9: String = std::fs::read_to_string(&f.pos)
        .unwrap()
        .lines()
        .take(9)
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&short, text9).unwrap();
    let o = run(&[
        "--descriptors",
        desc.to_str().unwrap(),
        "--positions",
        short.to_str().unwrap(),
        "--out",
        f.root.join("o2").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("its last row is frame 9") && text(&o).contains("only 9 rows"),
        "{}",
        text(&o)
    );
}
