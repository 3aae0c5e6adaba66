//! Throwaway behaviour snapshot of `spl reproduce` (issue 18 refactor check).
use std::path::Path;
use std::process::Command;

const STANDIN: &str = r#"#!/bin/sh
echo "$(basename "$0") $*" >> "$SNAP_LOG"
out=""; prev=""
for a in "$@"; do [ "$prev" = "--out" ] && out="$a"; prev="$a"; done
case "$out" in *.npy) mkdir -p "$(dirname "$out")"; : > "$out";; "") ;; *) mkdir -p "$out"; echo '{}' > "$out/run.json";; esac
exit 0
"#;

fn fixtures(cache: &Path) {
    use spl_data::nordland::{frame_stem, FrameSet};
    spl_data::fixtures::gardens_point(cache, 200);
    spl_data::fixtures::nordland_64x32(cache);
    spl_data::fixtures::nordland_gps(cache, 50);
    let png = spl_data::fixtures::png_bytes(8, 6);
    for season in ["summer", "fall"] {
        let dir = cache.join(spl_data::nordland::NAME).join(season);
        std::fs::create_dir_all(&dir).unwrap();
        let mut frames = FrameSet::Fps01.frame_numbers();
        frames.extend([2, 3, 4]);
        for n in frames {
            std::fs::write(dir.join(format!("{}.png", frame_stem(n))), &png).unwrap();
        }
    }
    for (run, _) in spl_data::oxford::RUNS {
        spl_data::fixtures::oxford_run(cache, run, 2100, 20.0);
    }
    for t in ["190809_0845", "100909_1000", "110909_1545"] {
        spl_data::fixtures::st_lucia(cache, t, 4000, 4000);
    }
}

#[test]
#[ignore]
fn snapshot() {
    let root = Path::new("/work/snap/run");
    let label = std::env::var("SNAP_LABEL").unwrap();
    let dest = Path::new("/work/snap").join(&label);
    let _ = std::fs::remove_dir_all(root);
    let _ = std::fs::remove_dir_all(&dest);
    std::fs::create_dir_all(&dest).unwrap();
    let (cache, mirror, bin, out) = (
        root.join("data"),
        root.join("mirror"),
        root.join("bin"),
        root.join("out"),
    );
    for d in [&cache, &mirror, &bin] {
        std::fs::create_dir_all(d).unwrap();
    }
    fixtures(&cache);
    for t in [
        "spl-extract",
        "spl-train",
        "spl-localize",
        "spl-match",
        "spl-eval",
        "spl-perturb",
    ] {
        let p = bin.join(t);
        std::fs::write(&p, STANDIN).unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let manifest = root.join("w.json");
    std::fs::write(
        &manifest,
        r#"{"id": "fixture-weights", "description": "test stand-in", "paper_weights": false}"#,
    )
    .unwrap();
    std::fs::write(root.join("w.safetensors"), b"not real weights").unwrap();
    let log = root.join("commands.log");
    let spl = env!("CARGO_BIN_EXE_spl");
    let run = |extra: &[&str], name: &str| {
        let o = Command::new(spl)
            .args([
                "reproduce",
                "--weights",
                manifest.to_str().unwrap(),
                "--bin-dir",
                bin.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--run",
                "r",
                "--jobs",
                "1",
            ])
            .args(extra)
            .env("SPL_DATA_CACHE", &cache)
            .env("SPL_DATA_MIRROR", &mirror)
            .env("SNAP_LOG", &log)
            .output()
            .unwrap();
        std::fs::write(dest.join(format!("{name}.stdout")), &o.stdout).unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        // strip clock
        let err: String = err
            .lines()
            .map(|l| match l.find(']') {
                Some(i) if l.starts_with("[spl") => format!("{}\n", &l[i + 1..]),
                _ => format!("{l}\n"),
            })
            .collect();
        std::fs::write(dest.join(format!("{name}.stderr")), err).unwrap();
        assert!(o.status.success(), "{name} failed");
    };
    run(
        &[
            "--dry-run",
            "--full",
            "--tw-sweep",
            "4,10",
            "--tolerance",
            "3",
        ],
        "dry-full",
    );
    run(
        &["--dry-run", "--skip-sweeps", "--skip-timing"],
        "dry-nosweeps",
    );
    run(
        &[
            "--dry-run",
            "--skip-gardens-point",
            "--skip-nordland",
            "--nordland-batch",
            "64",
        ],
        "dry-beyond",
    );
    run(&["--tw-sweep", "4"], "real");
    std::fs::copy(&log, dest.join("commands.log")).unwrap();
    let rep = std::fs::read_to_string(out.join("r/REPORT.md")).unwrap();
    let rep: String = rep
        .lines()
        .map(|l| {
            if l.starts_with("Run `r`") {
                "RUN LINE\n".to_string()
            } else if l.starts_with("| ") && l.contains(" | ran | ") {
                let n: Vec<&str> = l.split(" | ").collect();
                format!("{} | ran\n", n[0])
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    std::fs::write(dest.join("REPORT.md"), rep).unwrap();
    let mut files = Vec::new();
    fn walk(d: &Path, base: &Path, v: &mut Vec<String>) {
        for e in std::fs::read_dir(d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() && !p.is_symlink() {
                walk(&p, base, v)
            } else {
                v.push(p.strip_prefix(base).unwrap().display().to_string())
            }
        }
    }
    walk(&out.join("r"), &out, &mut files);
    files.sort();
    std::fs::write(dest.join("files.txt"), files.join("\n")).unwrap();
}
