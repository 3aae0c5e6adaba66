//! Minimal, strict `.npy` reading and writing for the arrays spl exchanges.
//!
//! Reads little-endian `float32`, `float64`, `int32`, `int64` and `uint8`
//! arrays of any rank in C or Fortran order (format versions 1, 2 and 3) into
//! `f32` or `f64`; writes C-order `float32`/`float64` arrays atomically. Other
//! tools (numpy, MATLAB's readers, Julia's NPZ) read the output as is.

use crate::atomic::write_atomic;
use crate::error::{Error, Result};
use ndarray::{Array, Array1, Array2, ArrayD, IxDyn};
use std::path::Path;

const MAGIC: &[u8] = b"\x93NUMPY";

#[derive(Debug, Clone, Copy, PartialEq)]
enum Dtype {
    F4,
    F8,
    I4,
    I8,
    U1,
}

impl Dtype {
    fn size(self) -> usize {
        match self {
            Dtype::F4 | Dtype::I4 => 4,
            Dtype::F8 | Dtype::I8 => 8,
            Dtype::U1 => 1,
        }
    }
}

struct Header {
    dtype: Dtype,
    fortran: bool,
    shape: Vec<usize>,
    data_offset: usize,
}

fn bad(path: &Path, reason: impl Into<String>) -> Error {
    Error::Npy {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// The header of a `.npy` file, of any dtype: what [`raw_header`] returns.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawHeader {
    /// The dtype string as written, such as `<f4` or `|O` (pickled objects).
    pub descr: String,
    pub fortran_order: bool,
    pub shape: Vec<usize>,
    /// Where the data (or the pickle of an object array) starts.
    pub data_offset: usize,
}

/// Parses the header of the `.npy` bytes `bytes` (read from `path`, named in
/// errors) without judging its dtype: for readers of other dtypes, such as
/// the pickled object arrays that `spl-eval` reads as ground truth.
pub fn raw_header(path: &Path, bytes: &[u8]) -> Result<RawHeader> {
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err(bad(path, "missing the \\x93NUMPY magic"));
    }
    let major = bytes[6];
    let (hlen, start) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err(bad(path, "truncated header"));
            }
            (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            )
        }
        v => return Err(bad(path, format!("unsupported format version {v}"))),
    };
    let end = start + hlen;
    if bytes.len() < end {
        return Err(bad(path, "truncated header"));
    }
    let text =
        std::str::from_utf8(&bytes[start..end]).map_err(|_| bad(path, "header is not text"))?;
    let descr = dict_value(text, "descr").ok_or_else(|| bad(path, "header has no 'descr'"))?;
    let descr = descr.trim().trim_matches(|c| c == '\'' || c == '"');
    let fortran_order = match dict_value(text, "fortran_order").map(str::trim) {
        Some("False") => false,
        Some("True") => true,
        _ => return Err(bad(path, "header has no valid 'fortran_order'")),
    };
    let shape_text = dict_value(text, "shape").ok_or_else(|| bad(path, "header has no 'shape'"))?;
    let inner = shape_text
        .trim()
        .strip_prefix('(')
        .and_then(|s| s.strip_suffix(')'))
        .ok_or_else(|| bad(path, format!("bad shape {shape_text:?}")))?;
    let mut shape = Vec::new();
    for part in inner.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        shape.push(
            part.parse::<usize>()
                .map_err(|_| bad(path, format!("bad shape {shape_text:?}")))?,
        );
        if shape.len() > MAX_RANK {
            return Err(bad(
                path,
                format!("shape has more than {MAX_RANK} dimensions"),
            ));
        }
    }
    element_count(path, &shape)?;
    Ok(RawHeader {
        descr: descr.to_string(),
        fortran_order,
        shape,
        data_offset: end,
    })
}

/// numpy's own limit on the number of dimensions (`NPY_MAXDIMS` of numpy 2).
const MAX_RANK: usize = 64;

/// The number of elements of `shape`, refusing a shape whose product (or
/// that of its non-zero dimensions, which an array of zero elements still
/// indexes by) overflows.
fn element_count(path: &Path, shape: &[usize]) -> Result<usize> {
    let overflow = || {
        bad(
            path,
            format!("shape {shape:?} holds more elements than any file can"),
        )
    };
    let nonzero = shape
        .iter()
        .filter(|&&d| d != 0)
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .filter(|&n| n <= isize::MAX as usize)
        .ok_or_else(overflow)?;
    Ok(if shape.contains(&0) { 0 } else { nonzero })
}

fn parse_header(path: &Path, bytes: &[u8]) -> Result<Header> {
    let h = raw_header(path, bytes)?;
    let dtype = match h.descr.as_str() {
        "<f4" => Dtype::F4,
        "<f8" => Dtype::F8,
        "<i4" => Dtype::I4,
        "<i8" => Dtype::I8,
        "|u1" | "<u1" => Dtype::U1,
        other => {
            return Err(bad(
                path,
                format!("unsupported dtype {other:?} (need <f4, <f8, <i4, <i8 or |u1)"),
            ))
        }
    };
    Ok(Header {
        dtype,
        fortran: h.fortran_order,
        shape: h.shape,
        data_offset: h.data_offset,
    })
}

/// Returns the raw text of a value in the header's Python dict literal.
fn dict_value<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    let pos = text
        .find(&format!("'{key}'"))
        .or_else(|| text.find(&format!("\"{key}\"")))?;
    let rest = &text[pos + key.len() + 2..];
    let rest = rest.trim_start().strip_prefix(':')?.trim_start();
    let end = if rest.starts_with('(') {
        rest.find(')')? + 1
    } else {
        rest.find([',', '}']).unwrap_or(rest.len())
    };
    Some(&rest[..end])
}

/// The data bytes of the array that `h` describes: exactly as many as its
/// shape needs, neither fewer (a truncated file) nor more (a file with
/// something after its array, or a header that understates its shape).
fn data_of<'a>(path: &Path, bytes: &'a [u8], h: &Header) -> Result<&'a [u8]> {
    let data = &bytes[h.data_offset..];
    let need = element_count(path, &h.shape)?
        .checked_mul(h.dtype.size())
        .ok_or_else(|| {
            bad(
                path,
                format!("shape {:?} holds more bytes than any file can", h.shape),
            )
        })?;
    if data.len() != need {
        return Err(bad(
            path,
            format!(
                "data holds {} bytes, shape {:?} needs {need}",
                data.len(),
                h.shape
            ),
        ));
    }
    Ok(data)
}

fn decode_any(path: &Path, bytes: &[u8]) -> Result<(Vec<usize>, Vec<f64>)> {
    let h = parse_header(path, bytes)?;
    let data = data_of(path, bytes, &h)?;
    let values: Vec<f64> = match h.dtype {
        Dtype::F4 => data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64)
            .collect(),
        Dtype::F8 => data
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect(),
        Dtype::I4 => data
            .chunks_exact(4)
            .map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64)
            .collect(),
        Dtype::I8 => data
            .chunks_exact(8)
            .map(|c| i64::from_le_bytes(c.try_into().unwrap()) as f64)
            .collect(),
        Dtype::U1 => data.iter().map(|&b| b as f64).collect(),
    };
    if h.fortran && h.shape.len() > 1 {
        // Fortran order: reverse the shape, read in C order, then transpose back.
        let rev: Vec<usize> = h.shape.iter().rev().copied().collect();
        let a =
            ArrayD::from_shape_vec(IxDyn(&rev), values).map_err(|e| bad(path, e.to_string()))?;
        let t = a.reversed_axes();
        let std = t.as_standard_layout().into_owned();
        Ok((h.shape, std.into_raw_vec_and_offset().0))
    } else {
        Ok((h.shape, values))
    }
}

/// Reads a `.npy` array of any supported dtype and rank as `f32`.
pub fn read_f32(path: &Path) -> Result<ArrayD<f32>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_f32(path, &bytes)
}

/// [`read_f32`] of the bytes of a `.npy` file, `path` naming it in errors.
pub fn parse_f32(path: &Path, bytes: &[u8]) -> Result<ArrayD<f32>> {
    // Fast path: C-order float32 is decoded straight into f32.
    let h = parse_header(path, bytes)?;
    if h.dtype == Dtype::F4 && (!h.fortran || h.shape.len() < 2) {
        let v: Vec<f32> = data_of(path, bytes, &h)?
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        return Array::from_shape_vec(IxDyn(&h.shape), v).map_err(|e| bad(path, e.to_string()));
    }
    let (shape, v) = decode_any(path, bytes)?;
    Array::from_shape_vec(IxDyn(&shape), v.into_iter().map(|x| x as f32).collect())
        .map_err(|e| bad(path, e.to_string()))
}

/// [`read_f64`] of the bytes of a `.npy` file, `path` naming it in errors.
pub fn parse_f64(path: &Path, bytes: &[u8]) -> Result<ArrayD<f64>> {
    let (shape, v) = decode_any(path, bytes)?;
    Array::from_shape_vec(IxDyn(&shape), v).map_err(|e| bad(path, e.to_string()))
}

/// Reads a `.npy` array of any supported dtype and rank as `f64`.
pub fn read_f64(path: &Path) -> Result<ArrayD<f64>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_f64(path, &bytes)
}

/// Reads a 2-D `.npy` array as `f32` (`float64` input is converted).
pub fn read_f32_2d(path: &Path) -> Result<Array2<f32>> {
    let a = read_f32(path)?;
    let got = format!("{:?}", a.shape());
    a.into_dimensionality().map_err(|_| Error::Shape {
        what: path.display().to_string(),
        expected: "2-D [rows, columns]".into(),
        got,
    })
}

/// Reads a 1-D `.npy` array as `f64`.
pub fn read_f64_1d(path: &Path) -> Result<Array1<f64>> {
    let a = read_f64(path)?;
    let got = format!("{:?}", a.shape());
    a.into_dimensionality().map_err(|_| Error::Shape {
        what: path.display().to_string(),
        expected: "1-D".into(),
        got,
    })
}

fn header_bytes(descr: &str, shape: &[usize]) -> Vec<u8> {
    let shape_txt = match shape.len() {
        1 => format!("({},)", shape[0]),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut dict =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_txt}, }}");
    // Pad so that magic + version + length + dict + newline is a multiple of 64.
    let total = MAGIC.len() + 2 + 2 + dict.len() + 1;
    let pad = (64 - total % 64) % 64;
    dict.push_str(&" ".repeat(pad));
    dict.push('\n');
    let mut out = Vec::with_capacity(10 + dict.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out
}

/// Writes a C-order `float32` array of any rank atomically.
pub fn write_f32<S, D>(path: &Path, a: &ndarray::ArrayBase<S, D>) -> Result<()>
where
    S: ndarray::Data<Elem = f32>,
    D: ndarray::Dimension,
{
    let header = header_bytes("<f4", a.shape());
    write_atomic(path, |w| {
        w.write_all(&header)?;
        let mut buf = Vec::with_capacity(a.len() * 4);
        for &x in a.iter() {
            buf.extend_from_slice(&x.to_le_bytes());
        }
        w.write_all(&buf)
    })
}

/// Writes a C-order `float64` array of any rank atomically.
pub fn write_f64<S, D>(path: &Path, a: &ndarray::ArrayBase<S, D>) -> Result<()>
where
    S: ndarray::Data<Elem = f64>,
    D: ndarray::Dimension,
{
    let header = header_bytes("<f8", a.shape());
    write_atomic(path, |w| {
        w.write_all(&header)?;
        let mut buf = Vec::with_capacity(a.len() * 8);
        for &x in a.iter() {
            buf.extend_from_slice(&x.to_le_bytes());
        }
        w.write_all(&buf)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn round_trips_f32_matrix() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        let a = array![[1.0f32, 2.0, 3.0], [4.0, 5.0, -6.5]];
        write_f32(&p, &a).unwrap();
        let b = read_f32_2d(&p).unwrap();
        assert_eq!(a, b);
        let bytes = std::fs::read(&p).unwrap();
        let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0, "header must be 64-byte aligned");
    }

    #[test]
    fn reads_fortran_order_as_c_order() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f.npy");
        // [[1,2,3],[4,5,6]] stored column-major: 1 4 2 5 3 6.
        let mut bytes = header_bytes("<f8", &[2, 3]);
        let text = String::from_utf8(bytes[10..].to_vec())
            .unwrap()
            .replace("False", "True ");
        bytes.truncate(10);
        bytes.extend_from_slice(text.as_bytes());
        for x in [1.0f64, 4.0, 2.0, 5.0, 3.0, 6.0] {
            bytes.extend_from_slice(&x.to_le_bytes());
        }
        std::fs::write(&p, bytes).unwrap();
        let a = read_f32_2d(&p).unwrap();
        assert_eq!(a, array![[1.0f32, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    }

    #[test]
    fn rejects_truncated_data_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("short.npy");
        let mut bytes = header_bytes("<f4", &[4, 4]);
        bytes.extend_from_slice(&[0u8; 12]);
        std::fs::write(&p, bytes).unwrap();
        let err = read_f32_2d(&p).unwrap_err().to_string();
        assert!(err.contains("short.npy"), "{err}");
        assert!(err.contains("needs 64"), "{err}");
    }

    /// The header's bytes followed by `data` bytes of zeros.
    fn npy(descr: &str, shape_text: &str, data: usize) -> Vec<u8> {
        let dict =
            format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_text}, }}\n");
        let mut b = MAGIC.to_vec();
        b.extend_from_slice(&[1, 0]);
        b.extend_from_slice(&(dict.len() as u16).to_le_bytes());
        b.extend_from_slice(dict.as_bytes());
        b.resize(b.len() + data, 0);
        b
    }

    /// A shape whose product overflows panicked (debug) or wrapped to a small
    /// count (release); now it is an error naming the shape.
    #[test]
    fn a_shape_whose_product_overflows_is_an_error() {
        let p = Path::new("big.npy");
        for shape in [
            "(4611686018427387904, 4)",
            "(0, 9223372036854775808)",
            "(4294967296, 4294967296, 0)",
        ] {
            let b = npy("<f4", shape, 0);
            for e in [
                parse_f32(p, &b).unwrap_err().to_string(),
                parse_f64(p, &b).unwrap_err().to_string(),
            ] {
                assert!(
                    e.contains("big.npy") && e.contains("more elements"),
                    "{shape}: {e}"
                );
            }
        }
        // Zero elements with sane dimensions are an empty array.
        assert_eq!(
            parse_f32(p, &npy("<f4", "(0, 3)", 0)).unwrap().shape(),
            &[0, 3]
        );
    }

    /// Bytes after the array were ignored: a concatenated or mislabelled
    /// file was read as its first part.
    #[test]
    fn data_longer_than_the_shape_is_an_error() {
        let b = npy("<f4", "(2,)", 12);
        let e = parse_f32(Path::new("x.npy"), &b).unwrap_err().to_string();
        assert!(e.contains("data holds 12 bytes, shape [2] needs 8"), "{e}");
        let b = npy("<i8", "(2,)", 17);
        assert!(parse_f64(Path::new("x.npy"), &b).is_err());
    }

    #[test]
    fn too_many_dimensions_or_a_short_header_are_errors() {
        let shape = format!("({})", vec!["1"; 65].join(", "));
        let e = parse_f32(Path::new("r.npy"), &npy("<f4", &shape, 4))
            .unwrap_err()
            .to_string();
        assert!(e.contains("more than 64 dimensions"), "{e}");
        // A header length past the end of the file, in versions 1 and 2.
        for v in [1u8, 2] {
            let mut b = MAGIC.to_vec();
            b.extend_from_slice(&[v, 0, 0xff, 0xff, 0xff, 0x7f]);
            let e = parse_f32(Path::new("h.npy"), &b).unwrap_err().to_string();
            assert!(e.contains("truncated header"), "{e}");
        }
    }

    #[test]
    fn rejects_big_endian() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("be.npy");
        let mut bytes = header_bytes(">f4", &[1]);
        bytes.extend_from_slice(&[0u8; 4]);
        std::fs::write(&p, bytes).unwrap();
        assert!(read_f32(&p).unwrap_err().to_string().contains(">f4"));
    }

    #[test]
    fn rejects_wrong_rank_for_matrix() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("v.npy");
        write_f32(&p, &array![1.0f32, 2.0]).unwrap();
        assert!(matches!(read_f32_2d(&p), Err(Error::Shape { .. })));
    }
}
