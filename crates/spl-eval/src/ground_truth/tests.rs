//! Tests of the ground truth: frame alignment (identity, offset, tables),
//! positions (planar and haversine), skipped frames and tolerances.

use super::*;

/// `correct_ranges` as `(start, end)` pairs.
fn spans(v: &[(usize, usize)]) -> Option<Vec<std::ops::Range<usize>>> {
    Some(v.iter().map(|&(a, b)| a..b).collect())
}
use ndarray::array;

#[test]
fn identity_frames_correct_within_tolerance() {
    let gt = GroundTruth::frames(10, 10, 2, QueryToReference::Identity).unwrap();
    assert!(gt.is_correct(5, 3) && gt.is_correct(5, 7));
    assert!(!gt.is_correct(5, 2) && !gt.is_correct(5, 8));
    assert_eq!(gt.correct_ranges(5), spans(&[(3, 8)]));
    assert_eq!(gt.correct_ranges(0), spans(&[(0, 3)]));
    assert_eq!(gt.correct_ranges(9), spans(&[(7, 10)]));
}

#[test]
fn offset_past_the_traversal_has_no_true_match() {
    // r*(j) = j − 3: queries 0..2 map before the first reference.
    let gt = GroundTruth::frames(10, 10, 1, QueryToReference::Offset(-3)).unwrap();
    assert!(!gt.has_true_match(0) && !gt.has_true_match(1));
    assert!(
        gt.has_true_match(2),
        "r* = −1 is within 1 frame of reference 0"
    );
    assert!(gt.is_correct(2, 0) && !gt.is_correct(2, 1));
    assert_eq!(gt.correct_ranges(0), spans(&[(0, 0)]));
    assert_eq!(gt.true_place(2), None);
    assert_eq!(gt.true_place(5), Some(2));
}

#[test]
fn map_entry_none_is_never_correct() {
    let gt = GroundTruth::frames(
        4,
        3,
        0,
        QueryToReference::Map(vec![vec![2], vec![], vec![0]]),
    )
    .unwrap();
    assert!(gt.is_correct(0, 2) && !gt.is_correct(0, 1));
    assert!(!gt.has_true_match(1) && (0..4).all(|r| !gt.is_correct(1, r)));
    assert!(gt.has_true_match(2));
}

#[test]
fn rejects_map_of_wrong_length() {
    let err = GroundTruth::frames(4, 3, 0, QueryToReference::Map(vec![vec![0]])).unwrap_err();
    assert!(matches!(err, Error::Shape { .. }), "{err}");
}

#[test]
fn rejects_empty_traversals() {
    assert!(matches!(
        GroundTruth::frames(0, 3, 0, QueryToReference::Identity),
        Err(Error::Empty(_))
    ));
}

#[test]
fn planar_positions_use_euclidean_metres() {
    let r = array![[0.0, 0.0], [10.0, 0.0], [30.0, 0.0]];
    let q = array![[12.0, 0.0], [100.0, 100.0]];
    let gt = GroundTruth::positions(r, q, 5.0, Coordinates::PlanarMetres).unwrap();
    assert!(gt.is_correct(0, 1) && !gt.is_correct(0, 0));
    assert!(gt.has_true_match(0) && !gt.has_true_match(1));
    assert_eq!(gt.true_place(0), Some(1));
    assert_eq!(gt.error(0, 2), Some(18.0));
    let wide = gt.with_tolerance(Tolerance::Metres(13.0)).unwrap();
    assert!(wide.is_correct(0, 0));
}

#[test]
fn haversine_one_degree_of_latitude() {
    let r = array![[0.0, 0.0]];
    let q = array![[1.0, 0.0]];
    let gt = GroundTruth::positions(r, q, 20.0, Coordinates::LatLonDegrees).unwrap();
    let d = gt.error(0, 0).unwrap();
    assert!((d - 111_195.08).abs() < 1.0, "{d}");
}

#[test]
fn rejects_positions_with_three_columns_or_nan() {
    let bad = array![[0.0, 0.0, 0.0]];
    let ok = array![[0.0, 0.0]];
    assert!(matches!(
        GroundTruth::positions(bad, ok.clone(), 1.0, Coordinates::PlanarMetres),
        Err(Error::Shape { .. })
    ));
    let nan = array![[f64::NAN, 0.0]];
    let err = GroundTruth::positions(ok.clone(), nan, 1.0, Coordinates::PlanarMetres)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("query positions") && err.contains("row 0"),
        "{err}"
    );
    assert!(GroundTruth::positions(ok.clone(), ok, -1.0, Coordinates::PlanarMetres).is_err());
}

#[test]
fn rejects_latitude_beyond_ninety() {
    let r = array![[120.0, 10.0]];
    let err = GroundTruth::positions(r.clone(), r, 1.0, Coordinates::LatLonDegrees)
        .unwrap_err()
        .to_string();
    assert!(err.contains("latitude"), "{err}");
}

fn skip(reference: Option<Vec<usize>>, query: Option<Vec<usize>>) -> RunFrames {
    RunFrames { reference, query }
}

#[test]
fn skipped_reference_frame_is_no_true_match_at_tolerance_zero() {
    // Reference frame 2 unreadable: rows 0..4 are frames 0, 1, 3, 4.
    let f = skip(Some(vec![0, 1, 3, 4]), None);
    let gt = GroundTruth::frames_of_rows(4, 5, 0, QueryToReference::Identity, f).unwrap();
    assert_eq!((gt.n_reference(), gt.n_query()), (4, 5));
    assert!(gt.is_correct(3, 2), "row 2 is frame 3");
    assert!(!gt.is_correct(2, 2));
    assert!(!gt.has_true_match(2), "frame 2 has no row");
    assert_eq!(gt.correct_ranges(2), spans(&[(2, 2)]));
    assert_eq!(gt.true_place(2), None);
    assert_eq!(gt.true_place(4), Some(3));
    let wide = gt.with_tolerance(Tolerance::Frames(1)).unwrap();
    assert_eq!(wide.correct_ranges(2), spans(&[(1, 3)]), "frames 1 and 3");
    let info = gt.info();
    assert_eq!(info.skipped_frames.unwrap().reference, vec![2]);
}

#[test]
fn several_true_references_per_query() {
    // Query 0: places 2 and 6 (VPR-Bench style); query 1: none; query 2: 9.
    let map = vec![vec![2, 6], vec![], vec![9]];
    let gt = GroundTruth::frames(10, 3, 0, QueryToReference::Map(map)).unwrap();
    let correct: Vec<usize> = (0..10).filter(|&r| gt.is_correct(0, r)).collect();
    assert_eq!(correct, vec![2, 6]);
    assert_eq!(gt.error(0, 4), Some(2.0), "nearest true place 2 or 6");
    assert_eq!(gt.error(0, 9), Some(3.0));
    assert_eq!(gt.error(1, 0), None);
    assert!(gt.has_true_match(0) && !gt.has_true_match(1));
    // A tolerance widens every true place; the ranges may overlap.
    let wide = gt.with_tolerance(Tolerance::Frames(2)).unwrap();
    assert_eq!(wide.correct_ranges(0), spans(&[(0, 5), (4, 9)]));
    let correct: Vec<usize> = (0..10).filter(|&r| wide.is_correct(0, r)).collect();
    assert_eq!(correct, (0..9).collect::<Vec<_>>());
    assert_eq!(
        gt.true_place(0),
        Some(6),
        "the middle of places 2 and 6 (the second)"
    );
    assert_eq!(gt.true_place(2), Some(9));
    assert!(
        gt.info().detail.contains("2 of 3 queries"),
        "{}",
        gt.info().detail
    );
}

#[test]
fn query_map_is_keyed_by_original_query_frame() {
    // Query frames 0, 2, 3 (frame 1 skipped); the map sends query frame j
    // to reference frame j + 10 and lists a frame past the last row.
    let map = (0..5).map(|j| vec![j + 10]).collect();
    let f = skip(None, Some(vec![0, 2, 3]));
    let gt = GroundTruth::frames_of_rows(20, 3, 0, QueryToReference::Map(map), f.clone()).unwrap();
    assert!(gt.is_correct(1, 12) && !gt.is_correct(1, 11));
    assert!(gt.is_correct(2, 13));
    // Offsets too are by original frame.
    let gt = GroundTruth::frames_of_rows(20, 3, 0, QueryToReference::Offset(-1), f).unwrap();
    assert!(gt.is_correct(1, 1) && gt.is_correct(2, 2) && !gt.has_true_match(0));
}

#[test]
fn positions_are_read_at_the_rows_original_frames() {
    // Five frames 10 m apart on both sides; query frame 1 skipped.
    let p = Array2::from_shape_fn((5, 2), |(i, c)| if c == 0 { 10.0 * i as f64 } else { 0.0 });
    let f = skip(None, Some(vec![0, 2, 3, 4]));
    let gt =
        GroundTruth::positions_of_rows(p.clone(), p.clone(), 1.0, Coordinates::PlanarMetres, f)
            .unwrap();
    assert_eq!((gt.n_reference(), gt.n_query()), (5, 4));
    assert!(gt.is_correct(1, 2) && !gt.is_correct(1, 1));
    assert_eq!(gt.true_place(3), Some(4));
    assert_eq!(gt.query_columns(&[0, 3]).unwrap(), vec![0, 2]);
    let e = gt.query_columns(&[1]).unwrap_err().to_string();
    assert!(e.contains("skipped at extraction"), "{e}");
    // A frame past the positions is an error.
    let e = GroundTruth::positions_of_rows(
        p.clone(),
        p,
        1.0,
        Coordinates::PlanarMetres,
        skip(Some(vec![0, 5]), None),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("at least 6") && e.contains("5 rows"), "{e}");
}

#[test]
fn frame_lists_must_fit_the_rows() {
    let e = GroundTruth::frames_of_rows(
        3,
        2,
        0,
        QueryToReference::Identity,
        skip(Some(vec![0, 2]), None),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("2 frame indices for 3"), "{e}");
}

#[test]
fn tolerance_unit_must_match_the_alignment() {
    let gt = GroundTruth::frames(4, 4, 1, QueryToReference::Identity).unwrap();
    assert!(gt.with_tolerance(Tolerance::Metres(3.0)).is_err());
    assert_eq!(
        gt.with_tolerance(Tolerance::Frames(3)).unwrap().tolerance(),
        Tolerance::Frames(3)
    );
}
