//! Tests of the Gardens Point loader on fixtures: complete traversals, missing,
//! extra or short frame lists, and bad or miscounted position rows.

use super::*;
use crate::fixtures;

#[test]
fn loads_a_complete_fixture() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::gardens_point(dir.path(), FRAMES);
    for t in TRAVERSALS {
        let tr = load(&root, t).unwrap();
        assert_eq!(tr.len(), 200);
        assert_eq!(tr.frame_ids[0], "Image000");
        assert_eq!(tr.frame_ids[199], "Image199");
        assert_eq!(tr.positions.as_ref().unwrap().unit, PositionUnit::Synthetic);
    }
}

#[test]
fn missing_frame_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::gardens_point(dir.path(), FRAMES);
    std::fs::remove_file(root.join("night_right/Image123.jpg")).unwrap();
    let e = load(&root, "night_right").unwrap_err();
    match &e {
        Error::MissingFrames { missing, .. } => assert_eq!(missing, &["Image123"]),
        other => panic!("{other}"),
    }
    assert!(e.to_string().contains("Image123"));
}

#[test]
fn extra_frame_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::gardens_point(dir.path(), FRAMES);
    std::fs::copy(
        root.join("day_left/Image000.jpg"),
        root.join("day_left/Image200.jpg"),
    )
    .unwrap();
    assert!(matches!(
        load(&root, "day_left").unwrap_err(),
        Error::UnexpectedFrames { .. }
    ));
}

#[test]
fn short_traversal_is_an_error_not_a_shorter_list() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::gardens_point(dir.path(), 150);
    let e = load(&root, "day_right").unwrap_err();
    assert!(
        matches!(e, Error::MissingFrames { ref missing, .. } if missing.len() == 50),
        "{e}"
    );
}

#[test]
fn bad_position_row_names_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::gardens_point(dir.path(), FRAMES);
    let p = root.join(POSITIONS_FILE);
    let mut text = std::fs::read_to_string(&p).unwrap();
    text = text.replacen("0.5", "0.5x", 1);
    std::fs::write(&p, &text).unwrap();
    let line = text.lines().position(|l| l.contains("0.5x")).unwrap() + 1;
    let e = load(&root, "day_left").unwrap_err();
    assert!(
        matches!(e, Error::Parse { line: l, .. } if l == line),
        "{e}"
    );
    let e = e.to_string();
    assert!(e.contains(POSITIONS_FILE) && e.contains("0.5x"), "{e}");
}

#[test]
fn position_count_must_match_frames() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::gardens_point(dir.path(), FRAMES);
    let p = root.join(POSITIONS_FILE);
    let text = std::fs::read_to_string(&p).unwrap();
    let cut: Vec<&str> = text.lines().take(199).collect();
    std::fs::write(&p, cut.join("\r\n")).unwrap();
    assert!(matches!(
        load(&root, "day_left").unwrap_err(),
        Error::LengthMismatch { left_len: 199, .. }
    ));
}

#[test]
fn unknown_traversal_lists_known_ones() {
    let dir = tempfile::tempdir().unwrap();
    let e = load(dir.path(), "day_middle").unwrap_err();
    assert!(e.to_string().contains("night_right"), "{e}");
}
