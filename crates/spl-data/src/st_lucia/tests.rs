//! Tests of the St Lucia loader on fixtures: the first frames, the restored
//! latitude sign, too few frames or GPS rows, gaps in the frame numbers and bad
//! GPS lines.

use super::*;
use crate::fixtures;

#[test]
fn loads_first_frames_and_restores_the_latitude_sign() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::st_lucia(dir.path(), REFERENCE, 60, 60);
    let t = load(&root, REFERENCE, 50).unwrap();
    assert_eq!(t.len(), 50);
    let p = t.positions.as_ref().unwrap();
    assert!(p.data[[0, 0]] < 0.0);
    assert!(t.repairs.iter().any(|r| r.kind == RepairKind::SignRestored));
}

#[test]
fn too_few_frames_or_gps_rows_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::st_lucia(dir.path(), REFERENCE, 30, 60);
    assert!(matches!(
        load(&root, REFERENCE, 40).unwrap_err(),
        Error::LengthMismatch {
            left_len: 40,
            right_len: 30,
            ..
        }
    ));
    let root = fixtures::st_lucia(dir.path(), "100909_1000", 60, 30);
    let e = load(&root, "100909_1000", 40).unwrap_err();
    assert!(e.to_string().contains("fGPS.txt"), "{e}");
}

#[test]
fn a_gap_in_the_frame_numbers_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::st_lucia(dir.path(), REFERENCE, 60, 60);
    std::fs::remove_file(root.join(REFERENCE).join("frames/00007.png")).unwrap();
    let e = load(&root, REFERENCE, 50).unwrap_err();
    assert!(
        matches!(e, Error::MissingFrames { ref missing, .. } if missing == &["00007"]),
        "{e}"
    );
}

#[test]
fn a_bad_gps_line_names_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::st_lucia(dir.path(), REFERENCE, 20, 20);
    let p = root.join(REFERENCE).join(GPS_FILE);
    let text = std::fs::read_to_string(&p).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines[9] = "27.5,";
    std::fs::write(&p, lines.join("\r")).unwrap();
    let e = load(&root, REFERENCE, 20).unwrap_err();
    assert!(matches!(e, Error::Parse { line: 10, .. }), "{e}");
    lines[9] = "-27.5,153.0";
    std::fs::write(&p, lines.join("\n")).unwrap();
    assert!(matches!(
        load(&root, REFERENCE, 20).unwrap_err(),
        Error::Parse { line: 10, .. }
    ));
}
