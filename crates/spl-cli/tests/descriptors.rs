//! `spl run` on descriptors given as `.npy` files (issue 31): the plan runs
//! every method that reads descriptors and no extraction, the methods on
//! pixels only beside image folders, and bad files stop it, naming them.
//! Only the plan (`--dry-run`) is checked here; tests/pipeline.rs runs it.

use std::path::Path;
use std::process::Command;

/// `n` rows of `dim` non-zero values that differ from frame to frame.
fn rows(n: usize, dim: usize, seed: usize) -> ndarray::Array2<f64> {
    ndarray::Array2::from_shape_fn((n, dim), |(t, k)| {
        1.0 + ((t * 13 + k * 7 + seed * 5) % 19) as f64
    })
}

/// `ref.npy` (float32) and `qry.npy` (float64) of `n` × 8, and positions
/// `ref.csv`, `qry.csv` of `n` rows, in `dir`.
fn descriptors_fixture(dir: &Path, n: usize) {
    spl_core::npy::write_f32(&dir.join("ref.npy"), &rows(n, 8, 0).mapv(|v| v as f32)).unwrap();
    spl_core::npy::write_f64(&dir.join("qry.npy"), &rows(n, 8, 1)).unwrap();
    for side in ["ref", "qry"] {
        let pos: String = (0..n).map(|i| format!("{},0\n", 3 * i)).collect();
        std::fs::write(dir.join(format!("{side}.csv")), pos).unwrap();
    }
}

/// Folders `ref/`, `qry/` of `n` decodable PNGs.
fn image_folders(dir: &Path, n: usize) {
    let png = spl_data::fixtures::png_bytes(16, 12);
    for side in ["ref", "qry"] {
        std::fs::create_dir_all(dir.join(side)).unwrap();
        for i in 0..n {
            std::fs::write(dir.join(side).join(format!("img{i}.png")), &png).unwrap();
        }
    }
}

/// `spl run --dry-run` in `dir` on `ref.npy` and `query` with `args`:
/// (success, stdout, stderr). No weights are given: none are read.
fn run_dry(dir: &Path, query: &str, args: &[&str]) -> (bool, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_spl"))
        .env_remove("SPL_WEIGHTS")
        .args(["run", "--dry-run"])
        .args(["--reference-descriptors", "ref.npy"])
        .args(["--query-descriptors", query])
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

const POSITIONS: [&str; 4] = [
    "--reference-positions",
    "ref.csv",
    "--query-positions",
    "qry.csv",
];

#[test]
fn spl_run_on_descriptors_plans_every_method_that_reads_them_and_no_extraction() {
    let tmp = tempfile::tempdir().unwrap();
    descriptors_fixture(tmp.path(), 20);
    let (ok, out, err) = run_dry(tmp.path(), "qry.npy", &POSITIONS);
    assert!(ok, "{err}");
    for stage in [
        "train-route-reference-spl ",
        "train-route-reference-bl-deepseqslam ",
        "train-route-reference-spl-descriptors-only ",
        "train-route-reference-spl-positions-only ",
        "localize-route-spl ",
        "match-route-pairwise ",
        "match-route-seqslam-cosine ",
        "match-route-dd ",
        "match-route-fusion ",
        "match-route-vpr ",
        "eval-route ",
    ] {
        assert!(out.contains(stage), "no {stage}: {out}");
    }
    for absent in ["extract-", "match-route-seqslam-sad-pixels"] {
        assert!(!out.contains(absent), "{absent} is planned: {out}");
    }
    assert!(
        out.contains("skipped: SeqSLAM-SAD-pixels on ref → qry — it reads the images themselves (its own pixel front-end), and only descriptors were given"),
        "{out}"
    );
    assert!(
        out.contains("experiment route: ref → qry — 16 methods"),
        "{out}"
    );

    // With the image folders beside them: the pixel front-end runs too,
    // and still nothing is extracted.
    image_folders(tmp.path(), 20);
    let (ok, out, err) = run_dry(
        tmp.path(),
        "qry.npy",
        &[&["--reference", "ref", "--query", "qry"][..], &POSITIONS].concat(),
    );
    assert!(ok, "{err}");
    assert!(out.contains("match-route-seqslam-sad-pixels "), "{out}");
    assert!(!out.contains("extract-"), "{out}");
    assert!(
        out.contains("experiment route: ref → qry — 17 methods"),
        "{out}"
    );
}

#[test]
fn spl_run_warns_when_the_descriptors_of_both_sides_are_the_same() {
    let tmp = tempfile::tempdir().unwrap();
    descriptors_fixture(tmp.path(), 12);
    std::fs::copy(tmp.path().join("ref.npy"), tmp.path().join("same.npy")).unwrap();
    let (ok, _, err) = run_dry(tmp.path(), "same.npy", &["--tw", "4"]);
    assert!(ok, "{err}");
    assert!(
        err.contains("warning: the reference and the query are the same descriptors"),
        "{err}"
    );
    let (ok, _, err) = run_dry(tmp.path(), "qry.npy", &["--tw", "4"]);
    assert!(ok && !err.contains("same"), "{err}");
}

/// A row of zeros, a NaN, counts that differ from the positions, the images
/// or the other side's dimension: each stops the plan, naming the file.
#[test]
fn spl_run_refuses_bad_descriptors_naming_the_file_and_row() {
    let tmp = tempfile::tempdir().unwrap();
    descriptors_fixture(tmp.path(), 12);
    let at = |f: &str| tmp.path().join(f).display().to_string();
    let write = |name: &str, a: &ndarray::Array2<f64>| {
        spl_core::npy::write_f64(&tmp.path().join(name), a).unwrap();
    };
    let mut zero = rows(12, 8, 1);
    zero.row_mut(5).fill(0.0);
    write("zero.npy", &zero);
    let mut nan = rows(12, 8, 1);
    nan[[7, 3]] = f64::NAN;
    write("nan.npy", &nan);
    write("short.npy", &rows(9, 8, 1));
    write("wide.npy", &rows(12, 16, 1));
    for (file, said) in [
        (
            "zero.npy",
            format!(
                "--query-descriptors {}: row 5 (frame 5) is all zeros",
                at("zero.npy")
            ),
        ),
        (
            "nan.npy",
            format!(
                "--query-descriptors {}: row 7 (frame 7) is not finite: NaN at column 3",
                at("nan.npy")
            ),
        ),
        (
            "short.npy",
            format!(
                "--query-positions {}: 12 rows, but {} has 9 rows",
                at("qry.csv"),
                at("short.npy")
            ),
        ),
        (
            "wide.npy",
            format!(
                "--reference-descriptors {} is 8-d, --query-descriptors {} is 16-d",
                at("ref.npy"),
                at("wide.npy")
            ),
        ),
    ] {
        let (ok, _, err) = run_dry(tmp.path(), file, &POSITIONS);
        assert!(!ok && err.contains(&said), "{file}: {err}");
    }
    // Beside image folders, the images must be as many as the rows.
    image_folders(tmp.path(), 10);
    let (ok, _, err) = run_dry(
        tmp.path(),
        "qry.npy",
        &["--reference", "ref", "--query", "qry"],
    );
    assert!(
        !ok && err.contains(&format!(
            "--reference-descriptors {}: 12 rows, but --reference {} has 10 images",
            at("ref.npy"),
            at("ref")
        )),
        "{err}"
    );
    // One side's images without the other's is refused by the options.
    let (ok, _, err) = run_dry(tmp.path(), "qry.npy", &["--reference", "ref"]);
    assert!(!ok && err.contains("--query"), "{err}");
    assert!(!tmp.path().join("results/cache").exists());
}
