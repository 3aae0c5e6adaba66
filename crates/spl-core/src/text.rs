//! The rules every reader of a small comma-separated text file follows
//! (positions, ground-truth tables), so that they agree on what a file says:
//!
//! - UTF-8 text; a leading byte-order mark is not part of the first line.
//! - Lines end with `\n`, `\r\n` or a lone `\r`, even mixed in one file, and
//!   are numbered from 1 over every line of the file, as an editor numbers
//!   them (a `\r\n` is one line end).
//! - Blank lines and lines whose first non-blank character is `#` are
//!   skipped; fields are split at commas and trimmed.
//! - The first kept line is a header only when it has as many fields as a
//!   row and every field is a name ([`is_header`]): a first row with any
//!   number in it, or with a field that does not look like a column name
//!   (`2x`, `-`, empty), is data, so a typo in it is an error naming line 1
//!   rather than a row quietly dropped.

/// A line of a file and its fields.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Row<'a> {
    /// 1-based, as an editor shows it.
    pub line: usize,
    /// The comma-separated fields, trimmed.
    pub fields: Vec<&'a str>,
    /// The whole line, trimmed (for error messages).
    pub text: &'a str,
}

/// `bytes` as text without its byte-order mark, or the 1-based line of the
/// first byte that is not UTF-8.
pub fn decode(bytes: &[u8]) -> std::result::Result<&str, usize> {
    let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
    std::str::from_utf8(bytes).map_err(|e| line_of(&bytes[..e.valid_up_to()]))
}

/// The 1-based line that byte `bytes.len()` (just past `bytes`) lies on.
fn line_of(bytes: &[u8]) -> usize {
    let mut line = 1;
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'\n' => line += 1,
            b'\r' if bytes.get(i + 1) == Some(&b'\n') => {
                line += 1;
                i += 1;
            }
            b'\r' => line += 1,
            _ => {}
        }
        i += 1;
    }
    line
}

/// The lines of `text`, ended by `\n`, `\r\n` or a lone `\r`; a final line
/// end does not start an extra empty line.
pub fn lines(text: &str) -> Vec<&str> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let (mut start, mut i) = (0, 0);
    while i < b.len() {
        match b[i] {
            b'\n' => {
                out.push(&text[start..i]);
                i += 1;
                start = i;
            }
            b'\r' => {
                out.push(&text[start..i]);
                i += if b.get(i + 1) == Some(&b'\n') { 2 } else { 1 };
                start = i;
            }
            _ => i += 1,
        }
    }
    if start < b.len() {
        out.push(&text[start..]);
    }
    out
}

/// The kept lines of `text` (blank and `#` lines skipped), with their line
/// numbers and fields.
pub fn rows(text: &str) -> Vec<Row<'_>> {
    lines(text)
        .into_iter()
        .enumerate()
        .filter_map(|(i, l)| {
            let t = l.trim();
            (!t.is_empty() && !t.starts_with('#')).then(|| Row {
                line: i + 1,
                fields: t.split(',').map(str::trim).collect(),
                text: t,
            })
        })
        .collect()
}

/// Whether `fields`, the first kept line of a file whose rows have
/// `columns` fields, is a header: exactly `columns` fields, each a name —
/// it starts with a letter or `_`, holds only letters, digits, blanks and
/// `_ - . ( ) [ ] /`, and is not a number (`nan`, `inf`).
pub fn is_header(fields: &[&str], columns: usize) -> bool {
    fields.len() == columns && fields.iter().all(|f| is_name(f))
}

fn is_name(f: &str) -> bool {
    let mut chars = f.chars();
    let Some(first) = chars.next() else {
        return false;
    };
    (first.is_alphabetic() || first == '_')
        && chars.all(|c| c.is_alphanumeric() || " _-.()[]/".contains(c))
        && f.parse::<f64>().is_err()
}

/// The data rows of `text`: [`rows`] without the header, if the first is
/// one by [`is_header`].
pub fn data_rows(text: &str, columns: usize) -> Vec<Row<'_>> {
    let mut rows = rows(text);
    if rows.first().is_some_and(|r| is_header(&r.fields, columns)) {
        rows.remove(0);
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crlf_is_one_line_end_and_a_lone_cr_is_one_too() {
        let r = rows("a,b\r\n\r\n1,2\r3,4\n\n# c\r\n5,6");
        let lines: Vec<usize> = r.iter().map(|r| r.line).collect();
        assert_eq!(lines, vec![1, 3, 4, 7]);
        assert_eq!(r[3].fields, vec!["5", "6"]);
    }

    #[test]
    fn the_bom_is_stripped_and_bad_utf8_names_its_line() {
        assert_eq!(decode(b"\xef\xbb\xbf0,1\n").unwrap(), "0,1\n");
        assert_eq!(decode(b"0,1\r\n2,3\r\n4,\xff\n"), Err(3));
        assert_eq!(decode(b"\xff"), Err(1));
    }

    #[test]
    fn only_a_row_of_names_is_a_header() {
        assert!(is_header(&["x", "y"], 2));
        assert!(is_header(&["query", "reference"], 2));
        assert!(is_header(&["east (m)", "north_m"], 2));
        // A data row with a typo, numbers that Rust parses, a wrong count.
        assert!(!is_header(&["1a", "2b"], 2));
        assert!(!is_header(&["nan", "inf"], 2));
        assert!(!is_header(&["x", "1"], 2));
        assert!(!is_header(&["x", ""], 2));
        assert!(!is_header(&["-", "?"], 2));
        assert!(!is_header(&["x", "y", "z"], 2));
        assert!(!is_header(&["\u{feff}0", "1"], 2));
    }

    #[test]
    fn data_rows_drop_only_a_real_header() {
        assert_eq!(data_rows("x,y\n1,2\n", 2).len(), 1);
        let r = data_rows("1a,2b\n1,2\n", 2);
        assert_eq!((r.len(), r[0].line), (2, 1));
    }
}
