//! Gardens Point Walking (QUT campus): three traversals of 200 frames,
//! aligned by name, with DeepSeqSLAM's synthetic positions.
//!
//! Layout (the dataset folder, e.g. `data/cache/gardens_point/`):
//!
//! ```text
//! day_left/Image000.jpg … Image199.jpg      960×540 RGB
//! day_right/Image000.jpg … Image199.jpg     960×540 RGB
//! night_right/Image000.jpg … Image199.jpg   640×360 RGB
//! positions_synthetic.csv                   200 rows `x,y`, no header, in [0, 1]
//! ```
//!
//! `ImageNNN` is the same place in all three traversals; the same 200
//! positions serve all three. DeepSeqSLAM's `gp_pos.csv` is accepted in place
//! of `positions_synthetic.csv` (same content). DeepSeqSLAM feeds the model
//! `1000 · (2p − 1)`; that scaling belongs to the model, not to this loader,
//! which returns the file's values.

use crate::error::{Error, Result};
use crate::frames;
use crate::traversal::{PositionUnit, Positions, Traversal};
use std::path::Path;

/// Dataset name.
pub const NAME: &str = "gardens_point";
/// The three traversals.
pub const TRAVERSALS: [&str; 3] = ["day_left", "day_right", "night_right"];
/// Frames per traversal.
pub const FRAMES: usize = 200;
/// The positions file of the mirror.
pub const POSITIONS_FILE: &str = "positions_synthetic.csv";
/// DeepSeqSLAM's name for the same file.
pub const POSITIONS_FILE_DEEPSEQSLAM: &str = "gp_pos.csv";
/// The paper's (reference, query) pairs, Tables III–V: D-L→N-R, D-R→D-L,
/// D-R→N-R.
pub const PROTOCOL: [(&str, &str); 3] = [
    ("day_left", "night_right"),
    ("day_right", "day_left"),
    ("day_right", "night_right"),
];

/// `Image000` … `Image199`.
pub fn expected_stems() -> Vec<String> {
    (0..FRAMES).map(|i| format!("Image{i:03}")).collect()
}

/// Image size (width, height) of a traversal, per the dataset's description.
pub fn expected_size(traversal: &str) -> Option<(u32, u32)> {
    match traversal {
        "day_left" | "day_right" => Some((960, 540)),
        "night_right" => Some((640, 360)),
        _ => None,
    }
}

/// Loads one traversal from the dataset folder `root`.
///
/// The folder must hold exactly `Image000` … `Image199` (any image
/// extension): a missing or extra frame is an error naming it. Positions come
/// from `positions_synthetic.csv` (or `gp_pos.csv`), which must have exactly
/// 200 rows.
pub fn load(root: &Path, traversal: &str) -> Result<Traversal> {
    if !TRAVERSALS.contains(&traversal) {
        return Err(Error::Unknown {
            kind: "Gardens Point traversal",
            name: traversal.to_string(),
            known: TRAVERSALS.iter().map(|s| s.to_string()).collect(),
        });
    }
    let stems = expected_stems();
    let images = frames::match_expected(&root.join(traversal), &stems)?;
    let positions = load_positions(root)?;
    Traversal::new(NAME, traversal, images, stems, Some(positions), vec![])
}

/// Reads the synthetic positions of the dataset folder `root` (the positions
/// CSV of [`spl_core::positions`]).
pub fn load_positions(root: &Path) -> Result<Positions> {
    let mut path = root.join(POSITIONS_FILE);
    if !path.is_file() && root.join(POSITIONS_FILE_DEEPSEQSLAM).is_file() {
        path = root.join(POSITIONS_FILE_DEEPSEQSLAM);
    }
    let rows = spl_core::positions::read(&path)?;
    if rows.nrows() != FRAMES {
        return Err(Error::LengthMismatch {
            what: format!("{}", path.display()),
            left: "positions file".into(),
            left_len: rows.nrows(),
            right: "Gardens Point frames".into(),
            right_len: FRAMES,
        });
    }
    Positions::new(rows, PositionUnit::Synthetic)
}

#[cfg(test)]
mod tests {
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
}
