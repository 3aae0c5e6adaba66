//! Tests of the Nordland loader: frame sets, GPS log parsing and repair,
//! both alignments, positions from another season, standardisation, and the
//! mirror layout.

use super::*;
use crate::fixtures;
use crate::traversal::PositionUnit;

#[test]
fn frame_sets_have_the_stated_sizes_and_members() {
    let p = FrameSet::Fps01.frame_numbers();
    assert_eq!(p.len(), 3_577);
    assert_eq!((p[0], p[1], *p.last().unwrap()), (1, 11, 35_761));
    let m = FrameSet::Fps01Mirror.frame_numbers();
    assert_eq!(m.len(), 3_576);
    assert_eq!((m[0], *m.last().unwrap()), (10, 35_760));
    assert_eq!(FrameSet::Fps1.frame_numbers().len(), FRAMES_1FPS);
    for s in [FrameSet::Fps1, FrameSet::Fps01, FrameSet::Fps01Mirror] {
        assert_eq!(s.len(), s.frame_numbers().len());
    }
    assert_eq!(frame_stem(10), "images-00010");
}

fn gps_text(rows: &[&str], eol: &str) -> String {
    let mut s = GPS_HEADER.join(",");
    for r in rows {
        s.push_str(eol);
        s.push_str(r);
    }
    s
}

#[test]
fn parses_every_line_ending_the_same() {
    let rows = [
        "5380000,6343674,1040070,0,0,1050",
        "5380100,6343675,1040071,0,0,1050",
    ];
    let dir = tempfile::tempdir().unwrap();
    let mut seen = Vec::new();
    for (k, eol) in ["\n", "\r\n", "\r"].iter().enumerate() {
        let p = dir.path().join(format!("g{k}.csv"));
        std::fs::write(&p, gps_text(&rows, eol) + eol).unwrap();
        let log = read_gps(&p).unwrap();
        assert!(log.repairs.is_empty());
        seen.push(log.rows);
    }
    assert_eq!(seen[0], seen[1]);
    assert_eq!(seen[1], seen[2]);
    assert_eq!(seen[0].len(), 2);
    assert!((seen[0][0].lat() - 63.43674).abs() < 1e-12);
}

#[test]
fn corrupt_rows_are_replaced_by_the_previous_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("summer.csv");
    let rows = [
        "5380000,6343674,1040070,0,0,1050",
        "322.28,-0.36,1.41,0,,",
        "",
        "5380300,6343680,1040080,0,0,1050",
        "4401,1340,0,0.62,-3.65,0",
    ];
    std::fs::write(&p, gps_text(&rows, "\r")).unwrap();
    let log = read_gps(&p).unwrap();
    assert_eq!(log.rows.len(), 5);
    assert_eq!(log.rows[1], log.rows[0]);
    assert_eq!(log.rows[2], log.rows[0]);
    assert_eq!(log.rows[4], log.rows[3]);
    let lines: Vec<_> = log.repairs.iter().map(|r| r.line).collect();
    assert_eq!(lines, vec![Some(3), Some(4), Some(6)]);
    assert!(log.repairs[0].message.contains("322.28"));
    assert!(log
        .repairs
        .iter()
        .all(|r| r.kind == RepairKind::ReplacedByPrevious));
}

#[test]
fn corrupt_first_row_is_an_error_naming_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("fall.csv");
    std::fs::write(
        &p,
        gps_text(&["x,1,2,3,4,5", "5380000,6343674,1040070,0,0,1050"], "\n"),
    )
    .unwrap();
    let e = read_gps(&p).unwrap_err();
    assert!(matches!(e, Error::Parse { line: 2, .. }), "{e}");
}

#[test]
fn wrong_header_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.csv");
    std::fs::write(&p, "time,lat,lon\n1,2,3\n").unwrap();
    assert!(matches!(
        read_gps(&p).unwrap_err(),
        Error::Parse { line: 1, .. }
    ));
}

#[test]
fn row_alignment_pads_the_tail_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.csv");
    std::fs::write(
        &p,
        gps_text(
            &["5380000,100000,200000,0,0,0", "5380100,100001,200001,0,0,0"],
            "\n",
        ),
    )
    .unwrap();
    let log = read_gps(&p).unwrap();
    let (pos, rep) = log.positions_1fps(5, GpsAlignment::Row).unwrap();
    assert_eq!(pos.len(), 5);
    assert_eq!(pos.data[[4, 0]], 1.00001);
    assert_eq!(rep.len(), 1);
    assert_eq!(rep[0].kind, RepairKind::TailPadded);
    assert!(
        rep[0].message.contains("frames 3…5 (3 frames)"),
        "{}",
        rep[0].message
    );
    let (_, rep) = log.positions_1fps(1, GpsAlignment::Row).unwrap();
    assert_eq!(rep[0].kind, RepairKind::Truncated);
}

#[test]
fn time_of_day_alignment_uses_tid_and_skips_gaps() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.csv");
    // 05:38:00, :01, (gap) :03.
    std::fs::write(
        &p,
        gps_text(
            &[
                "5380000,100000,0,0,0,0",
                "5380100,100001,0,0,0,0",
                "5380300,100003,0,0,0,0",
            ],
            "\n",
        ),
    )
    .unwrap();
    let log = read_gps(&p).unwrap();
    let (pos, rep) = log
        .positions_1fps(6, GpsAlignment::TimeOfDay { first_row_frame: 2 })
        .unwrap();
    let lat: Vec<f64> = pos.data.column(0).to_vec();
    // frame 1 precedes the log, frame 2 = row 0, 3 = row 1, 5 = row 2, 6 after.
    assert_eq!(lat[0], 1.0);
    assert_eq!(lat[1], 1.0);
    assert_eq!(lat[2], 1.00001);
    assert_eq!(lat[4], 1.00003);
    assert_eq!(lat[5], 1.00003);
    assert!(rep.iter().any(|r| r.message.contains("frames 1…1 precede")));
}

#[test]
fn interpolated_time_of_day_fills_gaps_along_the_track() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.csv");
    // 05:38:00, :01, then a 4 s gap to :05.
    std::fs::write(
        &p,
        gps_text(
            &[
                "5380000,100000,200000,0,0,0",
                "5380100,100001,200010,0,0,0",
                "5380500,100005,200050,0,0,0",
            ],
            "\n",
        ),
    )
    .unwrap();
    let log = read_gps(&p).unwrap();
    let aligned = |a| {
        let (pos, rep) = log.positions_1fps(7, a).unwrap();
        (
            pos.data.column(0).to_vec(),
            pos.data.column(1).to_vec(),
            rep,
        )
    };
    let (lat, _, _) = aligned(GpsAlignment::TimeOfDay { first_row_frame: 1 });
    // Frames 1, 2 = rows 0, 1; frame 3 (:02) nearest row 1, frame 4 (:03)
    // 2 s from either (the earlier wins), frame 5 (:04) row 2.
    assert_eq!(
        &lat[..6],
        &[1.0, 1.00001, 1.00001, 1.00001, 1.00005, 1.00005]
    );
    let (lat, lon, rep) = aligned(GpsAlignment::TimeOfDayInterpolated { first_row_frame: 1 });
    // Frame 4 (:03) is 2 s from both rows: halfway along the gap. Frames
    // 3 and 5 are 1 s from a row: as before. Frame 7 is past the log.
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(
        close(lat[3], 1.00003) && close(lon[3], 2.0003),
        "{lat:?} {lon:?}"
    );
    assert_eq!(lat[2], 1.00001);
    assert_eq!(lat[4], 1.00005);
    assert_eq!(lat[6], 1.00005);
    assert!(
        rep.iter().any(
            |r| r.message.contains("1 of the 7 1-fps frames fall in gaps")
                && r.message.contains("1 of them interpolated")
        ),
        "{rep:?}"
    );
}

#[test]
fn positions_from_another_seasons_log_are_said() {
    let dir = tempfile::tempdir().unwrap();
    for (season, lat) in [("summer", "100000"), ("winter", "200000")] {
        let rows: Vec<String> = (0..5).map(|k| format!("53800{k}0,{lat},0,0,0,0")).collect();
        let rows: Vec<&str> = rows.iter().map(String::as_str).collect();
        std::fs::write(
            dir.path().join(format!("{season}.csv")),
            gps_text(&rows, "\n"),
        )
        .unwrap();
    }
    let opts = NordlandOptions {
        frame_set: FrameSet::Fps1,
        alignment: GpsAlignment::Row,
        gps_season: Some("summer".into()),
        standardise: false,
    };
    let (p, rep) = season_positions(dir.path(), "winter", &opts).unwrap();
    assert_eq!(p.data[[0, 0]], 1.0);
    assert!(
        rep.iter().any(|r| r
            .message
            .contains("winter's positions are summer's GPS log")),
        "{rep:?}"
    );
    let own = NordlandOptions {
        gps_season: None,
        ..opts.clone()
    };
    assert_eq!(
        season_positions(dir.path(), "winter", &own).unwrap().0.data[[0, 0]],
        2.0
    );
    let bad = NordlandOptions {
        gps_season: Some("monsoon".into()),
        ..opts
    };
    assert!(season_positions(dir.path(), "winter", &bad)
        .unwrap_err()
        .to_string()
        .contains("monsoon"));
}

#[test]
fn standardiser_matches_hand_computation() {
    let p = Positions::from_rows(
        &[[0.0, 10.0], [1.0, 20.0], [3.0, 40.0]],
        PositionUnit::Degrees,
    )
    .unwrap();
    let s = GpsStandardiser::fit(&p).unwrap();
    let z = s.apply(&p).unwrap();
    assert_eq!(z.unit, PositionUnit::Standardised);
    // lat scaled: -1, -1/3, 1 → mean -1/9.
    let scaled = [-1.0, -1.0 / 3.0, 1.0];
    let mean = scaled.iter().sum::<f64>() / 3.0;
    let std = (scaled.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / 3.0).sqrt();
    for (k, v) in scaled.iter().enumerate() {
        assert!((z.data[[k, 0]] - (v - mean) / std).abs() < 1e-12);
    }
    // The fitted data has zero mean and unit variance in each column.
    for c in 0..2 {
        let col = z.data.column(c);
        assert!(col.mean().unwrap().abs() < 1e-12);
        assert!((col.var(0.0) - 1.0).abs() < 1e-12);
    }
    // Another season uses summer's transform, not its own.
    let q = Positions::from_rows(&[[3.0, 40.0]], PositionUnit::Degrees).unwrap();
    assert!((s.apply(&q).unwrap().data[[0, 0]] - z.data[[2, 0]]).abs() < 1e-12);
}

#[test]
fn mirror_layout_loads_and_every_gap_or_extra_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::nordland_64x32(dir.path());
    let gps = fixtures::nordland_gps(dir.path(), 40);
    let opts = NordlandOptions::default();
    let t = load(NAME_64X32, &root, Some(&gps), "summer", true, &opts).unwrap();
    assert_eq!(t.len(), 3_576);
    assert_eq!(t.frame_ids[0], "images-00010");
    let p = t.positions.as_ref().unwrap();
    // 40 GPS rows: frame 10 is row 9, frame 40 row 39, later frames padded.
    assert!((p.data[[0, 0]] - fixtures::gps_lat(9)).abs() < 1e-12);
    assert!((p.data[[100, 0]] - fixtures::gps_lat(39)).abs() < 1e-12);
    assert!(t.repairs.iter().any(|r| r.kind == RepairKind::TailPadded));
    // The paper's set needs frames the mirror does not have.
    let paper = NordlandOptions {
        frame_set: FrameSet::Fps01,
        ..NordlandOptions::default()
    };
    let e = load(NAME_64X32, &root, Some(&gps), "summer", false, &paper).unwrap_err();
    assert!(e.to_string().contains("images-00001"), "{e}");
    // A missing frame, and an extra one, are errors naming the file.
    std::fs::remove_file(root.join("winter/images-01230.png")).unwrap();
    let e = load(NAME_64X32, &root, Some(&gps), "winter", true, &opts).unwrap_err();
    assert!(e.to_string().contains("images-01230"), "{e}");
    std::fs::write(
        root.join("summer/images-00011.png"),
        fixtures::png_bytes(64, 32),
    )
    .unwrap();
    let e = load(NAME_64X32, &root, Some(&gps), "summer", true, &opts).unwrap_err();
    assert!(matches!(e, Error::UnexpectedFrames { .. }), "{e}");
    let e = load(NAME_64X32, &root, Some(&gps), "fall", true, &opts).unwrap_err();
    assert!(e.to_string().contains("summer, winter"), "{e}");
}

#[test]
fn loads_without_gps_with_a_notice() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures::nordland_64x32(dir.path());
    let t = load(
        NAME_64X32,
        &root,
        None,
        "winter",
        true,
        &NordlandOptions::default(),
    )
    .unwrap();
    assert!(t.positions.is_none());
    assert_eq!(t.repairs[0].kind, RepairKind::Notice);
}
