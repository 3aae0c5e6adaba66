//! Tests of the Oxford RobotCar loader on fixture runs: pose interpolation,
//! absent images, pose gaps and bad rows, INS status, selection by distance and
//! synchronisation of runs, and timestamps that do not increase.

use super::*;
use crate::fixtures;

#[test]
fn loads_a_fixture_run_and_interpolates_positions() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::oxford_run(dir.path(), REFERENCE, 50, 10.0);
    let t = load(&root, "overcast", &OxfordOptions::default()).unwrap();
    assert_eq!(t.name, REFERENCE);
    assert_eq!(t.len(), 50);
    let p = t.positions.as_ref().unwrap();
    // Images halfway between two INS samples get the midpoint.
    let (lat_a, lat_b) = (fixtures::oxford_lat(0, 10.0), fixtures::oxford_lat(1, 10.0));
    assert!((p.data[[0, 0]] - (lat_a + lat_b) / 2.0).abs() < 1e-9);
    let near = load(
        &root,
        REFERENCE,
        &OxfordOptions {
            sync: PoseSync::Nearest,
            ..OxfordOptions::default()
        },
    )
    .unwrap();
    let q = near.positions.as_ref().unwrap();
    assert!((q.data[[0, 0]] - lat_a).abs() < 1e-9 || (q.data[[0, 0]] - lat_b).abs() < 1e-9);
}

#[test]
fn absent_images_are_left_out_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::oxford_run(dir.path(), REFERENCE, 20, 10.0);
    let centre = root.join(REFERENCE).join("stereo/centre");
    let mut files: Vec<_> = std::fs::read_dir(&centre)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    std::fs::remove_file(&files[3]).unwrap();
    let t = load(&root, REFERENCE, &OxfordOptions::default()).unwrap();
    assert_eq!(t.len(), 19);
    assert!(t
        .repairs
        .iter()
        .any(|r| r.kind == RepairKind::SkippedFrames && r.message.contains("1 of 20")));
}

#[test]
fn pose_gap_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::oxford_run(dir.path(), REFERENCE, 20, 10.0);
    let ins = root.join(REFERENCE).join("gps/ins.csv");
    let text = std::fs::read_to_string(&ins).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines.drain(5..15); // a 10-sample hole
    std::fs::write(&ins, lines.join("\n")).unwrap();
    let opts = OxfordOptions {
        max_gap_s: 0.1,
        ..OxfordOptions::default()
    };
    let e = load(&root, REFERENCE, &opts).unwrap_err();
    assert!(e.to_string().contains("max_gap_s"), "{e}");
}

#[test]
fn bad_pose_row_names_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::oxford_run(dir.path(), REFERENCE, 10, 10.0);
    let ins = root.join(REFERENCE).join("gps/ins.csv");
    let text = std::fs::read_to_string(&ins).unwrap().replacen(
        "INS_SOLUTION_GOOD,51.",
        "INS_SOLUTION_GOOD,5x.",
        1,
    );
    std::fs::write(&ins, text).unwrap();
    let e = load(&root, REFERENCE, &OxfordOptions::default()).unwrap_err();
    assert!(matches!(e, Error::Parse { line: 2, .. }), "{e}");
}

#[test]
fn bad_ins_status_rows_are_dropped_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::oxford_run(dir.path(), REFERENCE, 10, 10.0);
    let ins = root.join(REFERENCE).join("gps/ins.csv");
    let text = std::fs::read_to_string(&ins).unwrap();
    let lines: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 4 {
                l.replace("INS_SOLUTION_GOOD", "INS_ALIGNING")
            } else {
                l.to_string()
            }
        })
        .collect();
    std::fs::write(&ins, lines.join("\r\n")).unwrap();
    let t = load(&root, REFERENCE, &OxfordOptions::default()).unwrap();
    assert!(t
        .repairs
        .iter()
        .any(|r| r.kind == RepairKind::DroppedSamples && r.line == Some(5)));
}

#[test]
fn distance_selection_and_synchronisation_align_runs_by_place() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::oxford_run(dir.path(), REFERENCE, 200, 10.0);
    // The query drives the same road at a different speed.
    fixtures::oxford_run(dir.path(), "2014-12-10-18-10-50", 500, 4.0);
    let opts = OxfordOptions {
        selection: Selection::Distance {
            spacing_m: 3.0,
            count: 30,
        },
        ..OxfordOptions::default()
    };
    let r = load(&root, REFERENCE, &opts).unwrap();
    assert_eq!(r.len(), 30);
    let q = load(&root, "night", &OxfordOptions::default()).unwrap();
    let s = synchronise(&r, &q, 2.0, 50).unwrap();
    assert_eq!(s.len(), 30);
    let (rp, sp) = (r.positions.unwrap(), s.positions.unwrap());
    for i in 0..30 {
        assert!(rp.distance_m(i, &sp, i).unwrap() < 1.0);
    }
    let too_many = OxfordOptions {
        selection: Selection::Distance {
            spacing_m: 3.0,
            count: 10_000,
        },
        ..OxfordOptions::default()
    };
    assert!(matches!(
        load(&root, REFERENCE, &too_many).unwrap_err(),
        Error::LengthMismatch { .. }
    ));
}

#[test]
fn non_increasing_timestamps_are_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("stereo.timestamps");
    std::fs::write(&p, "100 1\n300 1\n200 1\n").unwrap();
    assert!(matches!(
        read_timestamps(&p).unwrap_err(),
        Error::Parse { line: 3, .. }
    ));
}
