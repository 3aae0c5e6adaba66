//! The positions file every tool reads and writes: one `x,y` row per frame
//! of a traversal, in frame order (synthetic positions, odometry, or GPS
//! projected to metres).
//!
//! # Reading ([`read`], [`read_f32`])
//!
//! A path ending in `.npy` (any case) is a `[frames, 2]` array of any dtype
//! [`crate::npy`] reads. Anything else is a CSV, read by these rules:
//!
//! - UTF-8 text (a leading byte-order mark is ignored); lines end with `\n`,
//!   `\r\n` or a lone `\r`, even mixed in one file. Lines are numbered from 1
//!   over every line of the file, so an error's line is the one an editor
//!   shows.
//! - Blank lines and lines whose first non-blank character is `#` are skipped
//!   wherever they are.
//! - An optional **header**: the first line that is kept is a header when it
//!   has two fields and both are names (`x,y`, `east,north`: a letter or `_`
//!   first, and not `nan` or `inf`; [`crate::text::is_header`]); it is
//!   skipped. Any other first line is data, so a typo in the first row
//!   (`1a,2b`) is an error naming line 1, not a header.
//! - Every other line is one row of exactly two comma-separated values,
//!   `x,y`, each with blanks around it allowed; more or fewer fields are an
//!   error.
//! - Values are decimal numbers as Rust parses them (`1`, `-0.5`, `2.5e-3`)
//!   and must be finite: `nan` and `inf` are errors.
//! - At least one row.
//!
//! Errors name the file and, for a CSV, the line and the text at fault
//! ([`Error::Csv`]).
//!
//! # Writing ([`write`], [`to_csv`])
//!
//! `x,y` rows, no header, each `"{x},{y}\n"` with Rust's `{}` formatting of
//! `f64`, which is the shortest text that parses back to the same value: a
//! file written here reads back bit for bit. The file is replaced atomically
//! ([`crate::write_atomic`]).

use crate::error::{Error, Result};
use ndarray::{Array2, ArrayView2};
use std::path::Path;

/// Reads positions `[frames × 2]` from a CSV or a `.npy` file, by the rules
/// of this module.
pub fn read(path: &Path) -> Result<Array2<f64>> {
    let a = if is_npy(path) {
        two_columns(path, crate::npy::read_f64(path)?)?
    } else {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        return parse_csv_bytes(path, &bytes);
    };
    check(path, a.view())?;
    Ok(a)
}

/// [`read`] in single precision, as the networks take them. CSV values are
/// parsed straight to the nearest `f32` (not through `f64`); one that
/// overflows `f32` is an error.
pub fn read_f32(path: &Path) -> Result<Array2<f32>> {
    let a = if is_npy(path) {
        two_columns(path, crate::npy::read_f32(path)?)?
    } else {
        read_csv(path, |s| s.parse::<f32>().ok().filter(|v| v.is_finite()))?
    };
    check(path, a.view())?;
    Ok(a)
}

/// The text [`write`] writes: one `"{x},{y}\n"` row per frame, no header.
///
/// # Errors
///
/// [`Error::Shape`] unless `positions` is `[frames ≥ 1, 2]`, and
/// [`Error::NonFinite`] for a NaN or infinite value (the reader would refuse
/// either).
pub fn to_csv(positions: ArrayView2<f64>) -> Result<String> {
    format_rows(Path::new("positions to write"), positions)
}

/// Writes `positions` atomically to `path` as [`to_csv`] formats them; an
/// error names `path`.
pub fn write(path: &Path, positions: ArrayView2<f64>) -> Result<()> {
    let text = format_rows(path, positions)?;
    crate::write_atomic(path, |w| w.write_all(text.as_bytes()))
}

/// [`to_csv`], its errors naming `what`.
fn format_rows(what: &Path, positions: ArrayView2<f64>) -> Result<String> {
    check(what, positions)?;
    let mut s = String::with_capacity(positions.nrows() * 40);
    for row in positions.rows() {
        // `{}` prints the shortest text that parses back to the same f64.
        s.push_str(&format!("{},{}\n", row[0], row[1]));
    }
    Ok(s)
}

fn is_npy(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"))
}

/// A `.npy` array as `[frames, 2]`, or a shape error naming the file.
fn two_columns<T>(path: &Path, a: ndarray::ArrayD<T>) -> Result<Array2<T>> {
    let got = format!("{:?}", a.shape());
    a.into_dimensionality::<ndarray::Ix2>()
        .ok()
        .filter(|a| a.ncols() == 2)
        .ok_or_else(|| Error::Shape {
            what: path.display().to_string(),
            expected: "positions [frames, 2]".into(),
            got,
        })
}

/// At least one row of two columns, every value finite.
fn check<T: Copy + Into<f64>>(path: &Path, a: ArrayView2<T>) -> Result<()> {
    if a.nrows() == 0 || a.ncols() != 2 {
        return Err(Error::Shape {
            what: path.display().to_string(),
            expected: "positions [frames ≥ 1, 2] (one x,y row per frame)".into(),
            got: if a.nrows() == 0 {
                "no rows".into()
            } else {
                format!("{:?}", a.shape())
            },
        });
    }
    for ((row, col), &v) in a.indexed_iter() {
        let v: f64 = v.into();
        if !v.is_finite() {
            return Err(Error::NonFinite {
                what: path.display().to_string(),
                row,
                col,
                value: v as f32,
            });
        }
    }
    Ok(())
}

/// The CSV rows of `path`, each value parsed by `parse` (`None`: not a
/// finite number of that type).
fn read_csv<T>(path: &Path, parse: impl Fn(&str) -> Option<T>) -> Result<Array2<T>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_csv(path, &bytes, parse)
}

/// [`read_csv`] of the bytes of a file, `path` naming it in errors.
fn parse_csv<T>(path: &Path, bytes: &[u8], parse: impl Fn(&str) -> Option<T>) -> Result<Array2<T>> {
    let text = crate::text::decode(bytes).map_err(|line| Error::Csv {
        path: path.to_path_buf(),
        line,
        reason: "not valid UTF-8 text".into(),
    })?;
    let mut values = Vec::new();
    for row in crate::text::data_rows(text, 2) {
        let bad = |reason: String| Error::Csv {
            path: path.to_path_buf(),
            line: row.line,
            reason,
        };
        if row.fields.len() != 2 {
            return Err(bad(format!(
                "expected 2 comma-separated values x,y, found {}: `{}`",
                row.fields.len(),
                row.text
            )));
        }
        for f in row.fields {
            values.push(parse(f).ok_or_else(|| bad(format!("`{f}` is not a finite number")))?);
        }
    }
    Ok(Array2::from_shape_vec((values.len() / 2, 2), values).expect("two values per row"))
}

/// Positions from the bytes of a CSV (`name` naming it in errors), by the
/// rules of this module and with [`read`]'s checks: what `read` does after
/// reading a CSV file, for callers (and the fuzz harness) that hold bytes.
pub fn parse_csv_bytes(name: &Path, bytes: &[u8]) -> Result<Array2<f64>> {
    let a = parse_csv(name, bytes, |s| {
        s.parse::<f64>().ok().filter(|v| v.is_finite())
    })?;
    check(name, a.view())?;
    Ok(a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    fn file(name: &str, bytes: &[u8]) -> (tempfile::TempDir, std::path::PathBuf) {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        (d, p)
    }

    #[test]
    fn reads_rows_without_a_header() {
        let (_d, p) = file("p.csv", b"1,2\n3.5,-4\n");
        assert_eq!(read(&p).unwrap(), array![[1.0, 2.0], [3.5, -4.0]]);
    }

    #[test]
    fn skips_a_header_of_names() {
        let (_d, p) = file("p.csv", b"x,y\n1,2\n");
        assert_eq!(read(&p).unwrap(), array![[1.0, 2.0]]);
        let (_d, p) = file("p.csv", b"# made by hand\n\n east , north \n1,2\n");
        assert_eq!(read(&p).unwrap(), array![[1.0, 2.0]]);
    }

    #[test]
    fn a_first_row_with_a_number_is_data_not_a_header() {
        let (_d, p) = file("p.csv", b"1,2x\n3,4\n");
        let e = read(&p).unwrap_err().to_string();
        assert!(e.contains("line 1") && e.contains("`2x`"), "{e}");
    }

    /// A header-less file whose first row is all typos was taken for a
    /// header and lost that row with exit 0.
    #[test]
    fn a_first_row_of_bad_values_is_an_error_not_a_header() {
        for text in ["1a,2b\n3,4\n", "-,?\n3,4\n", "x,y,z\n3,4\n", "1,2,\n3,4\n"] {
            let (_d, p) = file("p.csv", text.as_bytes());
            let e = read(&p).unwrap_err();
            assert!(matches!(e, Error::Csv { line: 1, .. }), "{text:?}: {e:?}");
        }
        // A BOM before a header-less first row keeps the row.
        let (_d, p) = file("p.csv", b"\xef\xbb\xbf1,2\r\n3,4\r\n");
        assert_eq!(read(&p).unwrap(), array![[1.0, 2.0], [3.0, 4.0]]);
        assert_eq!(
            parse_csv_bytes(Path::new("b.csv"), b"\xef\xbb\xbfx,y\r\n3,4\r\n").unwrap(),
            array![[3.0, 4.0]]
        );
    }

    #[test]
    fn accepts_cr_lf_crlf_blanks_comments_and_a_bom() {
        let (_d, p) = file(
            "p.csv",
            "\u{feff}0.1, 0.2\r0.3,0.4\r\n\n  # note\n\t0.5 ,0.6\n\n".as_bytes(),
        );
        assert_eq!(
            read(&p).unwrap(),
            array![[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]]
        );
    }

    #[test]
    fn a_bad_value_names_the_file_the_line_and_the_value() {
        // CRLF ends count one line each.
        let (_d, p) = file("pos.csv", b"x,y\r\n1,2\r\n3,abc\r\n");
        let e = read(&p).unwrap_err();
        assert!(matches!(e, Error::Csv { line: 3, .. }), "{e:?}");
        let e = e.to_string();
        assert!(
            e.contains(&p.display().to_string()) && e.contains("line 3") && e.contains("`abc`"),
            "{e}"
        );
        let (_d, p) = file("pos.csv", b"1,2\nnan,3\n");
        let e = read(&p).unwrap_err().to_string();
        assert!(
            e.contains("line 2") && e.contains("`nan` is not a finite number"),
            "{e}"
        );
    }

    #[test]
    fn more_or_fewer_than_two_columns_is_an_error() {
        for text in ["1,2,3\n", "1\n", "1,2\n3,4,\n"] {
            let (_d, p) = file("p.csv", text.as_bytes());
            let e = read(&p).unwrap_err().to_string();
            assert!(
                e.contains("expected 2 comma-separated values"),
                "{text:?}: {e}"
            );
        }
    }

    #[test]
    fn a_file_without_rows_is_an_error() {
        for text in ["", "x,y\n", "# nothing\n\n"] {
            let (_d, p) = file("p.csv", text.as_bytes());
            let e = read(&p).unwrap_err().to_string();
            assert!(
                e.contains("p.csv") && e.contains("no rows"),
                "{text:?}: {e}"
            );
        }
    }

    #[test]
    fn invalid_utf8_names_its_line() {
        let (_d, p) = file("p.csv", b"1,2\n3,\xff\n");
        let e = read(&p).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("UTF-8"), "{e}");
    }

    #[test]
    fn reads_npy_of_two_columns_only() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("p.NPY");
        crate::npy::write_f64(&p, &array![[1.0, 2.0], [3.0, 4.0]]).unwrap();
        assert_eq!(read(&p).unwrap(), array![[1.0, 2.0], [3.0, 4.0]]);
        assert_eq!(read_f32(&p).unwrap(), array![[1.0f32, 2.0], [3.0, 4.0]]);
        crate::npy::write_f64(&p, &array![[1.0, 2.0, 3.0]]).unwrap();
        let e = read(&p).unwrap_err().to_string();
        assert!(e.contains("p.NPY") && e.contains("[1, 3]"), "{e}");
        crate::npy::write_f64(&p, &array![[1.0, f64::NAN]]).unwrap();
        assert!(matches!(
            read(&p).unwrap_err(),
            Error::NonFinite { row: 0, col: 1, .. }
        ));
    }

    #[test]
    fn f32_values_are_parsed_directly_and_must_fit() {
        let (_d, p) = file("p.csv", b"0.1,-2.5e-3\n");
        assert_eq!(read_f32(&p).unwrap(), array![[0.1f32, -2.5e-3]]);
        let (_d, p) = file("p.csv", b"1e39,0\n");
        let e = read_f32(&p).unwrap_err().to_string();
        assert!(e.contains("line 1") && e.contains("`1e39`"), "{e}");
    }

    #[test]
    fn writes_x_y_rows_without_header_that_read_back_exactly() {
        let p = array![
            [0.1, 1.0 / 3.0],
            [-0.0, 1e-300],
            [123_456_789.123_456_79, -2.5e17],
            [f64::MIN_POSITIVE, f64::MAX]
        ];
        let d = tempfile::tempdir().unwrap();
        let path = d.path().join("positions.csv");
        write(&path, p.view()).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let want: String = p
            .rows()
            .into_iter()
            .map(|r| format!("{},{}\n", r[0], r[1]))
            .collect();
        assert_eq!(bytes, want.as_bytes());
        assert_eq!(to_csv(p.view()).unwrap(), want);
        assert!(bytes.starts_with(b"0.1,0.3333333333333333\n-0,0.000"));
        let back = read(&path).unwrap();
        for (a, b) in back.iter().zip(p.iter()) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
    }

    #[test]
    fn refuses_to_write_what_it_would_not_read() {
        let d = tempfile::tempdir().unwrap();
        let path = d.path().join("positions.csv");
        let e = write(&path, array![[1.0, f64::NAN]].view()).unwrap_err();
        assert!(
            matches!(&e, Error::NonFinite { what, row: 0, col: 1, .. } if what.contains("positions.csv")),
            "{e:?}"
        );
        assert!(write(&path, Array2::<f64>::zeros((0, 2)).view()).is_err());
        assert!(write(&path, Array2::<f64>::zeros((2, 3)).view()).is_err());
        assert!(!path.exists());
    }
}
