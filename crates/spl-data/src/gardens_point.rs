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
mod tests;
