//! Image folders: which files are images, and the one natural frame order
//! every tool reads them in.
//!
//! Frame `t` of a traversal is image `t` of its folder, so every tool that
//! turns a folder into frames (the dataset loaders, `spl-extract`,
//! `spl-weights fit`, the pixel front-end of `spl-match`, the strip of
//! `spl-eval`) lists it here, with one set of rules:
//!
//! - **Which files.** A file is an image when its extension is one of
//!   [`IMAGE_EXTENSIONS`] (`png`, `jpg`, `jpeg`), in any case (`IMG.JPG`).
//!   These are the formats the workspace's `image` dependency is built to
//!   decode (features `jpeg` and `png` in the root `Cargo.toml`); a `.tif`
//!   or `.webp` would be listed only to fail when decoded, so it is not.
//!   The test is on the name only: this crate decodes nothing.
//! - **Hidden files** (a name that starts with `.`: `.DS_Store`, macOS's
//!   `._x.png` resource forks, marker files) are skipped, whatever their
//!   extension.
//! - **Only the folder itself**: subfolders are not entered, and an entry that
//!   is not a file (a folder named `x.png`) is skipped.
//! - **Symbolic links are followed**: a link to an image is listed under the
//!   link's own name (folders of links to frames picked elsewhere work). A
//!   link named like an image whose target is missing is an error naming it:
//!   leaving it out would shift every later frame.
//! - **Order**: natural order of the file names ([`natural_cmp`]): runs of
//!   digits compare by value, so `img2.png` comes before `img10.png`.
//! - **Errors**: a folder that is missing, not a folder or unreadable, and a
//!   folder that holds no image, are [`Error::Images`] naming the folder.
//!
//! [`read_list`] reads the other way to name a traversal's images, a text
//! file with one path per line.

use crate::error::{Error, Result};
use std::cmp::Ordering;
use std::path::{Path, PathBuf};

/// Extensions of the files listed as images (lower case; matched in any
/// case): the formats the workspace's `image` build decodes.
pub const IMAGE_EXTENSIONS: &[&str] = &["png", "jpg", "jpeg"];

/// True when the extension of `path` is one of [`IMAGE_EXTENSIONS`], in any
/// case. Looks at the name only (not at hidden files, nor at the contents).
pub fn is_image(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| IMAGE_EXTENSIONS.iter().any(|x| x.eq_ignore_ascii_case(e)))
}

/// Compares two names in natural order.
///
/// Both names are read as runs of ASCII digits and single other characters.
/// Digit runs compare by their numeric value, of any length (`img2` <
/// `img10`); two runs of equal value compare by length, so the one with fewer
/// leading zeros comes first (`img1` < `img01` < `img2`), and that decides
/// the order. Other characters compare by their bytes (case matters: `B` <
/// `a`; `.` sorts before digits and digits before letters). A name that is
/// a prefix of the other comes first. Names compare equal only when they are
/// identical, so sorting by this order does not depend on the input order.
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if a[i].is_ascii_digit() && b[j].is_ascii_digit() {
            let ra = digit_run(&a[i..]);
            let rb = digit_run(&b[j..]);
            let (va, vb) = (trim_leading_zeros(ra), trim_leading_zeros(rb));
            let ord = va
                .len()
                .cmp(&vb.len())
                .then_with(|| va.cmp(vb))
                .then_with(|| ra.len().cmp(&rb.len()));
            if ord != Ordering::Equal {
                return ord;
            }
            i += ra.len();
            j += rb.len();
        } else {
            let ord = a[i].cmp(&b[j]);
            if ord != Ordering::Equal {
                return ord;
            }
            i += 1;
            j += 1;
        }
    }
    (a.len() - i).cmp(&(b.len() - j))
}

/// The run of ASCII digits at the start of `s`.
fn digit_run(s: &[u8]) -> &[u8] {
    let n = s.iter().take_while(|c| c.is_ascii_digit()).count();
    &s[..n]
}

/// The digits of a run without its leading zeros (`0` stays `0`).
fn trim_leading_zeros(run: &[u8]) -> &[u8] {
    let zeros = run.iter().take_while(|&&c| c == b'0').count();
    &run[zeros.min(run.len().saturating_sub(1))..]
}

/// The images directly in `dir`, in natural order of their file names, by
/// the rules of this module: non-images and hidden files skipped, links
/// followed. Each path is `dir` joined with the file name.
///
/// # Errors
///
/// [`Error::Images`] naming `dir` when it is missing, not a folder, cannot be
/// read or holds no image, or naming a link whose target is missing.
pub fn list_images(dir: &Path) -> Result<Vec<PathBuf>> {
    let folder_error = |reason: String| Error::Images {
        path: dir.to_path_buf(),
        reason,
    };
    let entries = std::fs::read_dir(dir).map_err(|e| {
        folder_error(match e.kind() {
            std::io::ErrorKind::NotFound => "the folder of images does not exist".into(),
            std::io::ErrorKind::NotADirectory => {
                "not a folder (a folder of images expected)".into()
            }
            _ => format!("cannot read this folder of images: {e}"),
        })
    })?;
    let mut out = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| folder_error(format!("cannot read this folder: {e}")))?;
        let name = entry.file_name();
        if name.as_encoded_bytes().starts_with(b".") || !is_image(Path::new(&name)) {
            continue;
        }
        let path = entry.path();
        match std::fs::metadata(&path) {
            Ok(m) if m.is_file() => out.push(path),
            Ok(_) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                let target = std::fs::read_link(&path)
                    .map(|t| t.display().to_string())
                    .unwrap_or_else(|_| "?".into());
                return Err(folder_error(format!(
                    "{} is a link to {target}, which does not exist",
                    name.to_string_lossy()
                )));
            }
            Err(e) => return Err(Error::io(path, e)),
        }
    }
    if out.is_empty() {
        return Err(folder_error(format!(
            "no image files (.{}) in this folder",
            IMAGE_EXTENSIONS.join(", .")
        )));
    }
    out.sort_by(|a, b| {
        let (na, nb) = (
            a.file_name().unwrap_or_default(),
            b.file_name().unwrap_or_default(),
        );
        // Two names can only tie here when they are not valid UTF-8 and
        // read the same once made lossy: their bytes decide.
        natural_cmp(&na.to_string_lossy(), &nb.to_string_lossy()).then_with(|| na.cmp(nb))
    });
    Ok(out)
}

/// The image paths a list file names, one per line, in the order of the file.
///
/// Lines are trimmed; blank lines and lines that start with `#` are skipped;
/// a relative path is taken relative to the folder of the list. The paths are
/// not checked here (a missing image is reported by whoever reads it).
///
/// # Errors
///
/// An I/O error naming `list` when it cannot be read, and [`Error::Images`]
/// naming it when it names no image.
pub fn read_list(list: &Path) -> Result<Vec<PathBuf>> {
    let text = std::fs::read_to_string(list).map_err(|e| Error::io(list, e))?;
    let base = list.parent().unwrap_or(Path::new("."));
    let out: Vec<PathBuf> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| base.join(l))
        .collect();
    if out.is_empty() {
        return Err(Error::Images {
            path: list.to_path_buf(),
            reason: "the list names no image".into(),
        });
    }
    Ok(out)
}

/// The images of `path`: [`list_images`] when it is a folder, otherwise
/// [`read_list`] of the list file it is.
pub fn from_path(path: &Path) -> Result<Vec<PathBuf>> {
    if path.is_dir() {
        list_images(path)
    } else {
        read_list(path)
    }
}

/// One digest of a traversal's images, by name and content in frame order:
/// the SHA-256 of the lines `name:sha256(content)\n`, one per image. Two
/// listings have the same digest exactly when they hold the same files under
/// the same names in the same order, wherever they lie. `file_sha` gives each
/// file's hex SHA-256 ([`crate::sha256_file`], or a caller's cache of it).
///
/// `spl-weights fit` records it for the images it fitted on, and `spl
/// reproduce` / `spl run` compare it with every query traversal's (fitting
/// on a query's own images would make its numbers optimistic).
///
/// # Errors
///
/// Whatever `file_sha` returns for a file it cannot read.
pub fn digest<E>(
    paths: &[PathBuf],
    mut file_sha: impl FnMut(&Path) -> std::result::Result<String, E>,
) -> std::result::Result<String, E> {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    for p in paths {
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy())
            .unwrap_or_default();
        h.update(format!("{name}:{}\n", file_sha(p)?).as_bytes());
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sorted(mut v: Vec<&str>) -> Vec<&str> {
        v.sort_by(|a, b| natural_cmp(a, b));
        v
    }

    fn touch(dir: &Path, names: &[&str]) {
        for n in names {
            std::fs::write(dir.join(n), b"x").unwrap();
        }
    }

    fn names(paths: &[PathBuf]) -> Vec<String> {
        paths
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect()
    }

    #[test]
    fn natural_order_compares_numbers_by_value() {
        assert_eq!(
            sorted(vec!["img10.png", "img2.png", "img1.png", "img100.png"]),
            vec!["img1.png", "img2.png", "img10.png", "img100.png"]
        );
        assert_eq!(
            natural_cmp("images-00010.png", "images-00100.png"),
            Ordering::Less
        );
        // Longer than any integer type.
        assert_eq!(
            natural_cmp("f99999999999999999999999", "f100000000000000000000000"),
            Ordering::Less
        );
    }

    #[test]
    fn fewer_leading_zeros_first_among_equal_values() {
        assert_eq!(
            sorted(vec!["img02", "img2", "img001", "img1", "img01"]),
            vec!["img1", "img01", "img001", "img2", "img02"]
        );
        // The first run that differs decides, before what follows it.
        assert_eq!(natural_cmp("a1z", "a01b"), Ordering::Less);
    }

    #[test]
    fn natural_order_is_case_sensitive_and_bytewise_outside_numbers() {
        assert_eq!(
            sorted(vec!["img1", "Image020", "Image100", "img.png", "a"]),
            vec!["Image020", "Image100", "a", "img.png", "img1"]
        );
        assert_eq!(natural_cmp("img", "img1"), Ordering::Less);
    }

    #[test]
    fn natural_order_ties_only_identical_names() {
        let v = ["a1", "a01", "a001", "a1b", "a01b", "b", "a", "a0", "a00"];
        for x in v {
            for y in v {
                assert_eq!(natural_cmp(x, y) == Ordering::Equal, x == y, "{x} {y}");
                assert_eq!(natural_cmp(x, y), natural_cmp(y, x).reverse(), "{x} {y}");
            }
        }
    }

    #[test]
    fn extensions_match_in_any_case_and_only_decodable_formats() {
        for n in ["a.png", "a.PNG", "a.jpg", "a.JPG", "a.Jpeg", "a.jpeg"] {
            assert!(is_image(Path::new(n)), "{n}");
        }
        for n in [
            "a.tif",
            "a.webp",
            "a.bmp",
            "a.ppm",
            "a.txt",
            "png",
            "a.png.txt",
        ] {
            assert!(!is_image(Path::new(n)), "{n}");
        }
    }

    #[test]
    fn lists_images_in_natural_order_skipping_hidden_files_and_others() {
        let d = tempfile::tempdir().unwrap();
        touch(
            d.path(),
            &[
                "f10.jpg",
                "f2.PNG",
                "f1.png",
                ".DS_Store",
                "._f3.png",
                ".f4.jpg",
                "notes.txt",
                "f5.tif",
            ],
        );
        std::fs::create_dir(d.path().join("f6.png")).unwrap();
        std::fs::create_dir(d.path().join("sub")).unwrap();
        touch(&d.path().join("sub"), &["f0.png"]);
        let v = list_images(d.path()).unwrap();
        assert_eq!(names(&v), vec!["f1.png", "f2.PNG", "f10.jpg"]);
        assert_eq!(v[0], d.path().join("f1.png"));
    }

    #[test]
    fn follows_links_and_refuses_a_dangling_one() {
        let src = tempfile::tempdir().unwrap();
        touch(src.path(), &["a.png"]);
        let d = tempfile::tempdir().unwrap();
        std::os::unix::fs::symlink(src.path().join("a.png"), d.path().join("000001.png")).unwrap();
        // A hidden dangling link (an editor's lock file) is skipped.
        std::os::unix::fs::symlink("nowhere", d.path().join(".#000000.png")).unwrap();
        assert_eq!(names(&list_images(d.path()).unwrap()), vec!["000001.png"]);
        std::os::unix::fs::symlink(src.path().join("gone.png"), d.path().join("000002.png"))
            .unwrap();
        let e = list_images(d.path()).unwrap_err().to_string();
        assert!(
            e.contains(&d.path().display().to_string()) && e.contains("000002.png"),
            "{e}"
        );
    }

    #[test]
    fn a_folder_without_images_is_an_error_naming_it() {
        let d = tempfile::tempdir().unwrap();
        touch(d.path(), &[".hidden.png", "readme.txt"]);
        let e = list_images(d.path()).unwrap_err();
        assert!(matches!(e, Error::Images { ref path, .. } if path == d.path()));
        let e = e.to_string();
        assert!(e.contains("no image files (.png, .jpg, .jpeg)"), "{e}");
    }

    #[test]
    fn a_missing_folder_or_a_file_is_an_error_naming_it() {
        let d = tempfile::tempdir().unwrap();
        let missing = d.path().join("missing");
        let e = list_images(&missing).unwrap_err().to_string();
        assert!(
            e.contains(&missing.display().to_string()) && e.contains("does not exist"),
            "{e}"
        );
        touch(d.path(), &["a.png"]);
        let e = list_images(&d.path().join("a.png"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("a.png") && e.contains("not a folder"), "{e}");
    }

    #[test]
    fn a_list_resolves_relative_to_its_folder_and_skips_comments() {
        let d = tempfile::tempdir().unwrap();
        let l = d.path().join("list.txt");
        std::fs::write(&l, "# two images\r\na.jpg\n\n  sub/b.png  \n/abs/c.png\n").unwrap();
        assert_eq!(
            read_list(&l).unwrap(),
            vec![
                d.path().join("a.jpg"),
                d.path().join("sub/b.png"),
                PathBuf::from("/abs/c.png")
            ]
        );
        assert_eq!(from_path(&l).unwrap().len(), 3);
        std::fs::write(&l, "# nothing\n\n").unwrap();
        let e = read_list(&l).unwrap_err().to_string();
        assert!(
            e.contains("list.txt") && e.contains("names no image"),
            "{e}"
        );
    }

    #[test]
    fn from_path_lists_a_folder() {
        let d = tempfile::tempdir().unwrap();
        touch(d.path(), &["b2.jpg", "b10.jpg"]);
        assert_eq!(
            names(&from_path(d.path()).unwrap()),
            vec!["b2.jpg", "b10.jpg"]
        );
    }

    #[test]
    fn digest_follows_names_contents_and_order_not_folders() {
        let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        for d in [a.path(), b.path()] {
            std::fs::write(d.join("1.png"), b"one").unwrap();
            std::fs::write(d.join("2.png"), b"two").unwrap();
        }
        let sha = |p: &Path| crate::sha256_file(p);
        let da = digest(&list_images(a.path()).unwrap(), sha).unwrap();
        assert_eq!(da.len(), 64);
        // The same files elsewhere: the same digest.
        assert_eq!(digest(&list_images(b.path()).unwrap(), sha).unwrap(), da);
        // Another order, another content, another name: each another digest.
        let mut rev = list_images(a.path()).unwrap();
        rev.reverse();
        assert_ne!(digest(&rev, sha).unwrap(), da);
        std::fs::write(b.path().join("2.png"), b"TWO").unwrap();
        let changed = digest(&list_images(b.path()).unwrap(), sha).unwrap();
        assert_ne!(changed, da);
        std::fs::rename(b.path().join("2.png"), b.path().join("3.png")).unwrap();
        std::fs::write(b.path().join("3.png"), b"two").unwrap();
        assert_ne!(digest(&list_images(b.path()).unwrap(), sha).unwrap(), da);
        // An unreadable file is the caller's error.
        let gone = vec![a.path().join("missing.png")];
        assert!(digest(&gone, sha)
            .unwrap_err()
            .to_string()
            .contains("missing.png"));
    }
}
