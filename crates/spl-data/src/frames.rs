//! Image lists: expected frame names, and a cheap check that an image file
//! is whole (header and end marker) without decoding it. Which files of a
//! folder are images, and their order, is [`spl_core::images`].

use crate::error::{Error, Result};
use spl_core::images::natural_cmp;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// The one image lister of the workspace ([`spl_core::images`] documents its
/// rules), re-exported so that this public path, which `spl-cli` uses, keeps
/// working.
pub use spl_core::images::list_images;

/// The file name of `p` as a string (lossy).
pub fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The file stem of `p` as a string (lossy).
pub fn file_stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Matches the images of `dir` against the `expected` stems, in that order.
///
/// Every expected stem must be present (with any image extension) and no
/// other image may be: a missing frame is [`Error::MissingFrames`], an extra
/// one [`Error::UnexpectedFrames`], because either would shift the frames
/// after it. Returns the paths in the order of `expected`.
pub fn match_expected(dir: &Path, expected: &[String]) -> Result<Vec<PathBuf>> {
    let found = spl_core::images::list_images(dir)?;
    let mut by_stem = std::collections::HashMap::with_capacity(found.len());
    let mut dup = Vec::new();
    for p in &found {
        if let Some(prev) = by_stem.insert(file_stem(p), p.clone()) {
            dup.push(format!("{} and {}", file_name(&prev), file_name(p)));
        }
    }
    if !dup.is_empty() {
        return Err(Error::UnexpectedFrames {
            dir: dir.to_path_buf(),
            extra: dup,
        });
    }
    let mut out = Vec::with_capacity(expected.len());
    let mut missing = Vec::new();
    for stem in expected {
        match by_stem.remove(stem) {
            Some(p) => out.push(p),
            None => missing.push(stem.clone()),
        }
    }
    if !missing.is_empty() {
        return Err(Error::MissingFrames {
            dir: dir.to_path_buf(),
            expected: expected.len(),
            missing,
        });
    }
    if !by_stem.is_empty() {
        let mut extra: Vec<String> = by_stem.values().map(|p| file_name(p)).collect();
        extra.sort_by(|a, b| natural_cmp(a, b));
        return Err(Error::UnexpectedFrames {
            dir: dir.to_path_buf(),
            extra,
        });
    }
    Ok(out)
}

/// Checks that the numbers in `stems` (the last run of digits of each) are
/// consecutive; returns the stems that would fill the gaps (formatted like
/// their neighbours). For image folders extracted from a video.
pub fn numbering_gaps(stems: &[String]) -> Vec<String> {
    let mut gaps = Vec::new();
    let parse = |s: &str| -> Option<(String, u64, usize, String)> {
        let b = s.as_bytes();
        let end = b.iter().rposition(|c| c.is_ascii_digit())? + 1;
        let start = b[..end]
            .iter()
            .rposition(|c| !c.is_ascii_digit())
            .map(|k| k + 1)
            .unwrap_or(0);
        Some((
            s[..start].to_string(),
            s[start..end].parse().ok()?,
            end - start,
            s[end..].to_string(),
        ))
    };
    for w in stems.windows(2) {
        if let (Some((pa, a, width, sa)), Some((pb, b, _, sb))) = (parse(&w[0]), parse(&w[1])) {
            if pa == pb && sa == sb && b > a + 1 {
                for k in a + 1..b {
                    gaps.push(format!("{pa}{k:0width$}{sa}"));
                }
            }
        }
    }
    gaps
}

/// Image format, dimensions and wholeness, read from the file's header and
/// tail only.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ImageInfo {
    /// `png` or `jpeg`.
    pub format: &'static str,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

/// Reads the header of a PNG or JPEG file and checks that its end marker is
/// there (PNG `IEND`, JPEG `FFD9`), which catches truncated downloads without
/// decoding the image. Other formats are an error.
pub fn image_info(path: &Path) -> Result<ImageInfo> {
    let bad = |reason: String| Error::Unreadable {
        path: path.to_path_buf(),
        reason,
    };
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let len = f.metadata().map_err(|e| Error::io(path, e))?.len();
    let mut head = vec![0u8; (len.min(64 * 1024)) as usize];
    f.read_exact(&mut head).map_err(|e| Error::io(path, e))?;
    let mut tail = [0u8; 12];
    let tail_len = len.min(12) as usize;
    f.seek(SeekFrom::End(-(tail_len as i64)))
        .map_err(|e| Error::io(path, e))?;
    f.read_exact(&mut tail[..tail_len])
        .map_err(|e| Error::io(path, e))?;
    let tail = &tail[..tail_len];

    if head.starts_with(b"\x89PNG\r\n\x1a\n") {
        if head.len() < 24 || &head[12..16] != b"IHDR" {
            return Err(bad("PNG without an IHDR chunk".into()));
        }
        let w = u32::from_be_bytes(head[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(head[20..24].try_into().unwrap());
        if tail.len() < 12 || &tail[4..8] != b"IEND" {
            return Err(bad(
                "PNG does not end with an IEND chunk (truncated?)".into()
            ));
        }
        return Ok(ImageInfo {
            format: "png",
            width: w,
            height: h,
        });
    }
    if head.starts_with(&[0xFF, 0xD8]) {
        // Walk the markers up to a start-of-frame.
        let mut i = 2;
        let mut dims = None;
        while i + 9 < head.len() {
            if head[i] != 0xFF {
                return Err(bad(format!("JPEG marker expected at byte {i}")));
            }
            let m = head[i + 1];
            if m == 0xFF {
                i += 1;
                continue;
            }
            let seg = u16::from_be_bytes([head[i + 2], head[i + 3]]) as usize;
            let is_sof = matches!(m, 0xC0..=0xCF) && !matches!(m, 0xC4 | 0xC8 | 0xCC);
            if is_sof {
                let h = u16::from_be_bytes([head[i + 5], head[i + 6]]) as u32;
                let w = u16::from_be_bytes([head[i + 7], head[i + 8]]) as u32;
                dims = Some((w, h));
                break;
            }
            i += 2 + seg;
        }
        let (w, h) = dims.ok_or_else(|| bad("JPEG without a start-of-frame marker".into()))?;
        if !tail.ends_with(&[0xFF, 0xD9]) {
            return Err(bad(
                "JPEG does not end with an EOI marker (truncated?)".into()
            ));
        }
        return Ok(ImageInfo {
            format: "jpeg",
            width: w,
            height: h,
        });
    }
    Err(bad("neither a PNG nor a JPEG file".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_numbering_gaps() {
        let s: Vec<String> = ["f00001", "f00002", "f00005"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(numbering_gaps(&s), vec!["f00003", "f00004"]);
    }

    #[test]
    fn reads_png_and_jpeg_headers_and_detects_truncation() {
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("a.png");
        std::fs::write(&png, crate::fixtures::png_bytes(64, 32)).unwrap();
        assert_eq!(
            image_info(&png).unwrap(),
            ImageInfo {
                format: "png",
                width: 64,
                height: 32
            }
        );
        let jpg = dir.path().join("a.jpg");
        std::fs::write(&jpg, crate::fixtures::jpeg_bytes(960, 540)).unwrap();
        assert_eq!(image_info(&jpg).unwrap().width, 960);
        let mut cut = crate::fixtures::jpeg_bytes(960, 540);
        cut.truncate(cut.len() - 2);
        std::fs::write(&jpg, cut).unwrap();
        let e = image_info(&jpg).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
        std::fs::write(&jpg, b"hello").unwrap();
        assert!(matches!(
            image_info(&jpg).unwrap_err(),
            Error::Unreadable { .. }
        ));
    }
}
