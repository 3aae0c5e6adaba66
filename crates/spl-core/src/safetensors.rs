//! A strict reader of the safetensors format, free of libtorch: what a
//! `.safetensors` file declares is checked here, against the file's own
//! length, before any tensor is made from it (`spl-encoder` hands the
//! checked byte ranges to libtorch).
//!
//! The format: 8 bytes, the little-endian length `N` of a JSON header; `N`
//! bytes of header, an object mapping each tensor's name to `{"dtype",
//! "shape", "data_offsets": [begin, end]}` (offsets into the data that
//! follows the header), and optionally `"__metadata__"`, an object of
//! strings. Refused: a header longer than the file or than
//! [`MAX_HEADER`], one that is not such an object, a name given twice, an
//! unknown dtype, a shape whose size overflows, offsets outside the data or
//! that disagree with the shape, and tensors that overlap or leave bytes of
//! the data unused.

use serde::de::{Deserializer, MapAccess, Visitor};
use std::fmt;

/// The longest header accepted (as the reference implementation's).
pub const MAX_HEADER: usize = 100_000_000;

/// The element types of the format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dtype {
    Bool,
    U8,
    I8,
    U16,
    I16,
    F16,
    BF16,
    U32,
    I32,
    F32,
    U64,
    I64,
    F64,
}

impl Dtype {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "BOOL" => Dtype::Bool,
            "U8" => Dtype::U8,
            "I8" => Dtype::I8,
            "U16" => Dtype::U16,
            "I16" => Dtype::I16,
            "F16" => Dtype::F16,
            "BF16" => Dtype::BF16,
            "U32" => Dtype::U32,
            "I32" => Dtype::I32,
            "F32" => Dtype::F32,
            "U64" => Dtype::U64,
            "I64" => Dtype::I64,
            "F64" => Dtype::F64,
            _ => return None,
        })
    }

    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            Dtype::Bool | Dtype::U8 | Dtype::I8 => 1,
            Dtype::U16 | Dtype::I16 | Dtype::F16 | Dtype::BF16 => 2,
            Dtype::U32 | Dtype::I32 | Dtype::F32 => 4,
            Dtype::U64 | Dtype::I64 | Dtype::F64 => 8,
        }
    }
}

/// One tensor of a file: its name, element type, shape and bytes
/// (little-endian, C order), borrowed from the file.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorView<'a> {
    pub name: String,
    pub dtype: Dtype,
    pub shape: Vec<usize>,
    pub data: &'a [u8],
}

/// The header's entries in file order, a name given twice kept twice (a
/// map would keep one of them silently).
struct Entries(Vec<(String, serde_json::Value)>);

impl<'de> serde::Deserialize<'de> for Entries {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Entries;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object of tensors")
            }
            fn visit_map<A: MapAccess<'de>>(
                self,
                mut m: A,
            ) -> std::result::Result<Entries, A::Error> {
                let mut out = Vec::new();
                while let Some(entry) = m.next_entry()? {
                    out.push(entry);
                }
                Ok(Entries(out))
            }
        }
        d.deserialize_map(V)
    }
}

/// The tensors of the safetensors file `bytes`, in the order of their data,
/// or why the file is not one (a reason, for the caller to name the file).
pub fn parse(bytes: &[u8]) -> std::result::Result<Vec<TensorView<'_>>, String> {
    let (len, rest) = bytes.split_first_chunk::<8>().ok_or_else(|| {
        format!(
            "{} bytes, shorter than the 8-byte header length",
            bytes.len()
        )
    })?;
    let n = u64::from_le_bytes(*len);
    if n > rest.len() as u64 || n > MAX_HEADER as u64 {
        return Err(format!(
            "the header length {n} is past the end of the file ({} bytes after it) or over {MAX_HEADER}",
            rest.len()
        ));
    }
    let (header, data) = rest.split_at(n as usize);
    let header = std::str::from_utf8(header).map_err(|_| "the header is not UTF-8".to_string())?;
    let Entries(entries) = serde_json::from_str(header)
        .map_err(|e| format!("the header is not a JSON object of tensors: {e}"))?;
    let mut names = std::collections::HashSet::new();
    let mut out = Vec::new();
    let mut spans = Vec::new();
    for (name, v) in entries {
        if !names.insert(name.clone()) {
            return Err(format!("tensor {name:?} is named twice in the header"));
        }
        if name == "__metadata__" {
            let ok = v
                .as_object()
                .is_some_and(|m| m.values().all(|x| x.is_string()));
            if !ok {
                return Err("__metadata__ is not an object of strings".into());
            }
            continue;
        }
        let bad = |r: String| format!("tensor {name:?}: {r}");
        let obj = v.as_object().ok_or_else(|| bad("not an object".into()))?;
        if let Some(k) = obj
            .keys()
            .find(|k| !matches!(k.as_str(), "dtype" | "shape" | "data_offsets"))
        {
            return Err(bad(format!("unknown field {k:?}")));
        }
        let dtype = obj
            .get("dtype")
            .and_then(|d| d.as_str())
            .ok_or_else(|| bad("no dtype".into()))?;
        let dtype = Dtype::parse(dtype).ok_or_else(|| bad(format!("unknown dtype {dtype:?}")))?;
        let shape: Vec<usize> = obj
            .get("shape")
            .and_then(|s| s.as_array())
            .ok_or_else(|| bad("no shape".into()))?
            .iter()
            .map(|d| d.as_u64().and_then(|d| usize::try_from(d).ok()))
            .collect::<Option<_>>()
            .ok_or_else(|| bad("a shape that is not a list of sizes".into()))?;
        // Checked over the non-zero dimensions too: a tensor of no elements
        // is still indexed by them.
        let size = shape
            .iter()
            .filter(|&&d| d != 0)
            .try_fold(dtype.size(), |acc, &d| acc.checked_mul(d))
            .filter(|&n| n <= isize::MAX as usize)
            .map(|n| if shape.contains(&0) { 0 } else { n })
            .ok_or_else(|| {
                bad(format!(
                    "shape {shape:?} holds more bytes than any file can"
                ))
            })?;
        let offsets = obj
            .get("data_offsets")
            .and_then(|o| o.as_array())
            .and_then(|o| match o.as_slice() {
                [b, e] => Some((b.as_u64()?, e.as_u64()?)),
                _ => None,
            })
            .ok_or_else(|| bad("data_offsets is not [begin, end]".into()))?;
        let (begin, end) = offsets;
        if begin > end || end > data.len() as u64 {
            return Err(bad(format!(
                "data_offsets [{begin}, {end}] are not within the {} bytes of data",
                data.len()
            )));
        }
        let (begin, end) = (begin as usize, end as usize);
        if end - begin != size {
            return Err(bad(format!(
                "data_offsets [{begin}, {end}] hold {} bytes, shape {shape:?} of {dtype:?} needs {size}",
                end - begin
            )));
        }
        spans.push((begin, end, out.len()));
        out.push(TensorView {
            name,
            dtype,
            shape,
            data: &data[begin..end],
        });
    }
    // The tensors tile the data: in order of offset, each begins where the
    // last ended, and the last ends at the end of the file.
    spans.sort_unstable();
    let mut at = 0;
    for &(begin, end, i) in &spans {
        if begin != at {
            return Err(format!(
                "tensor {:?} begins at byte {begin} of the data, expected {at} (tensors overlap or leave a gap)",
                out[i].name
            ));
        }
        at = end;
    }
    if at != data.len() {
        return Err(format!(
            "the tensors use {at} of the {} bytes of data after the header",
            data.len()
        ));
    }
    let mut out: Vec<Option<TensorView>> = out.into_iter().map(Some).collect();
    Ok(spans
        .iter()
        .filter_map(|&(_, _, i)| out[i].take())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(header: &str, data: &[u8]) -> Vec<u8> {
        let mut b = (header.len() as u64).to_le_bytes().to_vec();
        b.extend_from_slice(header.as_bytes());
        b.extend_from_slice(data);
        b
    }

    #[test]
    fn reads_tensors_in_the_order_of_their_data() {
        let h = r#"{"__metadata__":{"a":"b"},"w":{"dtype":"F32","shape":[2],"data_offsets":[4,12]},"b":{"dtype":"U8","shape":[4],"data_offsets":[0,4]}}"#;
        let data: Vec<u8> = (0..12).collect();
        let b = file(h, &data);
        let t = parse(&b).unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(
            (t[0].name.as_str(), t[0].dtype, t[0].data),
            ("b", Dtype::U8, &data[..4])
        );
        assert_eq!((t[1].name.as_str(), t[1].shape.clone()), ("w", vec![2]));
        assert_eq!(parse(&file("{}", b"")).unwrap(), vec![]);
    }

    #[test]
    fn what_a_header_declares_is_checked_against_the_file() {
        let one = |h: &str, data: &[u8]| parse(&file(h, data)).unwrap_err();
        let t = |dtype: &str, shape: &str, offsets: &str| {
            format!(r#"{{"t":{{"dtype":"{dtype}","shape":{shape},"data_offsets":{offsets}}}}}"#)
        };
        // A header length past the file, and a huge one.
        let mut b = u64::MAX.to_le_bytes().to_vec();
        b.extend_from_slice(b"{}");
        assert!(parse(&b).unwrap_err().contains("past the end"));
        assert!(parse(b"\x01\x00").unwrap_err().contains("shorter"));
        // Shapes whose size overflows; offsets past the data or reversed.
        for shape in ["[4611686018427387904,4]", "[0,9223372036854775808]"] {
            let e = one(&t("F64", shape, "[0,0]"), b"");
            assert!(e.contains("more bytes than any file"), "{e}");
        }
        let e = one(&t("F32", "[1]", "[0,18446744073709551615]"), b"abcd");
        assert!(e.contains("not within the 4 bytes"), "{e}");
        let e = one(&t("F32", "[1]", "[4,0]"), b"abcd");
        assert!(e.contains("not within"), "{e}");
        let e = one(&t("F32", "[2]", "[0,4]"), b"abcd");
        assert!(e.contains("needs 8"), "{e}");
        // Unknown dtype, a name twice, overlap, a gap, unused bytes.
        assert!(one(&t("Q8", "[1]", "[0,1]"), b"a").contains("unknown dtype"));
        let e = one(
            r#"{"t":{"dtype":"U8","shape":[1],"data_offsets":[0,1]},"t":{"dtype":"U8","shape":[1],"data_offsets":[0,1]}}"#,
            b"a",
        );
        assert!(e.contains("named twice"), "{e}");
        let e = one(
            r#"{"a":{"dtype":"U8","shape":[2],"data_offsets":[0,2]},"b":{"dtype":"U8","shape":[2],"data_offsets":[1,3]}}"#,
            b"abc",
        );
        assert!(e.contains("overlap or leave a gap"), "{e}");
        let e = one(&t("U8", "[1]", "[1,2]"), b"ab");
        assert!(e.contains("expected 0"), "{e}");
        let e = one(&t("U8", "[1]", "[0,1]"), b"ab");
        assert!(e.contains("use 1 of the 2 bytes"), "{e}");
        // Not an object; metadata that is not strings; negative sizes.
        assert!(one("[1,2]", b"").contains("not a JSON object"));
        assert!(one(r#"{"__metadata__":{"a":1}}"#, b"").contains("__metadata__"));
        assert!(one(&t("U8", "[-1]", "[0,0]"), b"").contains("list of sizes"));
        assert!(one("{\"t\":", b"").contains("not a JSON object"));
    }
}
