//! Reading the small text inputs of the evaluator: query→reference tables,
//! query lists, and the point lists of the TW and latency figures. Positions
//! are read with [`spl_core::positions::read`].

use crate::error::{Error, Result};
use std::path::Path;

fn parse_err(path: &Path, line: usize, reason: impl Into<String>) -> Error {
    Error::Parse {
        path: path.into(),
        line,
        reason: reason.into(),
    }
}

/// The text of `bytes` (read from `path`) by [`spl_core::text::decode`]'s
/// rules: UTF-8, its byte-order mark dropped.
fn text_of<'a>(path: &Path, bytes: &'a [u8]) -> Result<&'a str> {
    spl_core::text::decode(bytes).map_err(|line| parse_err(path, line, "not valid UTF-8 text"))
}

fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| spl_core::Error::io(path, e).into())
}

/// Reads a `query,reference` table (header optional). A query may have
/// several rows, one per correct reference (as VPR-Bench's ground truth
/// lists several); a row with an empty reference, or a query not listed,
/// means "no true reference". Each query's references come back sorted and
/// deduplicated. Errors on out-of-range queries and unparsable fields.
pub fn read_query_map(path: &Path, n_query: usize) -> Result<Vec<Vec<usize>>> {
    parse_query_map(path, &read_bytes(path)?, Some(n_query))
}

/// Reads a `query,reference` table keyed by original query frame, for a
/// query whose rows skip frames (`spl-extract --skip-bad`): its number of
/// frames is not known, so any query index below
/// [`crate::pickle::MAX_QUERY_FRAMES`] is accepted; the table is as long as
/// its largest query index + 1.
pub fn read_query_map_by_frame(path: &Path) -> Result<Vec<Vec<usize>>> {
    parse_query_map(path, &read_bytes(path)?, None)
}

/// A `query,reference` table from the bytes of a file (`path` names it in
/// errors), by the rules of [`spl_core::text`]: the first row is a header
/// only if both its fields are names, so a header-less file keeps its first
/// row, and lines are numbered as an editor numbers them. A query index
/// must be below `n_query`, or below [`crate::pickle::MAX_QUERY_FRAMES`]
/// when it is `None`; it is checked before the table grows to it.
pub fn parse_query_map(
    path: &Path,
    bytes: &[u8],
    n_query: Option<usize>,
) -> Result<Vec<Vec<usize>>> {
    let text = text_of(path, bytes)?;
    let mut map: Vec<Vec<usize>> = vec![Vec::new(); n_query.unwrap_or(0)];
    for row in spl_core::text::data_rows(text, 2) {
        let (line, f) = (row.line, &row.fields);
        if f.len() != 2 {
            return Err(parse_err(
                path,
                line,
                format!(
                    "expected query,reference, found {} field(s): `{}`",
                    f.len(),
                    row.text
                ),
            ));
        }
        let q: usize = f[0]
            .parse()
            .map_err(|_| parse_err(path, line, format!("bad query index {:?}", f[0])))?;
        match n_query {
            Some(n) if q >= n => {
                return Err(parse_err(
                    path,
                    line,
                    format!("query {q} out of range (n_query = {n})"),
                ))
            }
            None if q >= crate::pickle::MAX_QUERY_FRAMES => {
                return Err(parse_err(
                    path,
                    line,
                    format!(
                        "query {q} is past any traversal's frames (at most {})",
                        crate::pickle::MAX_QUERY_FRAMES
                    ),
                ))
            }
            None if q >= map.len() => map.resize(q + 1, Vec::new()),
            _ => {}
        }
        if !f[1].is_empty() {
            map[q].push(
                f[1].parse().map_err(|_| {
                    parse_err(path, line, format!("bad reference index {:?}", f[1]))
                })?,
            );
        }
    }
    for refs in &mut map {
        refs.sort_unstable();
        refs.dedup();
    }
    Ok(map)
}

/// Reads ground truth from `path` by its form: a VPR-Bench `.npy` (pickled
/// `[query, [references]]` rows, [`crate::pickle::read_vpr_bench`]) or a
/// `query,reference` CSV ([`read_query_map_by_frame`]); either way keyed by
/// (original) query frame, each query's true references sorted. Query
/// indices are bounded by [`crate::pickle::MAX_QUERY_FRAMES`];
/// [`read_ground_truth_for`] bounds them by the query's own frames.
pub fn read_ground_truth(path: &Path) -> Result<Vec<Vec<usize>>> {
    read_ground_truth_for(path, None)
}

/// [`read_ground_truth`] of a query of `n_query` frames (when known): a
/// query index of `n_query` or more is an error naming it, found before
/// anything is allocated for it.
pub fn read_ground_truth_for(path: &Path, n_query: Option<usize>) -> Result<Vec<Vec<usize>>> {
    parse_ground_truth(path, &read_bytes(path)?, n_query)
}

/// [`read_ground_truth_for`] of the bytes of a file, `path` naming it in
/// errors and choosing the form (`.npy` or CSV).
pub fn parse_ground_truth(
    path: &Path,
    bytes: &[u8],
    n_query: Option<usize>,
) -> Result<Vec<Vec<usize>>> {
    let is_npy = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    if is_npy {
        crate::pickle::parse_vpr_bench(path, bytes, n_query)
    } else {
        parse_query_map(path, bytes, n_query)
    }
}

/// Parses `3,5,9..=12,20..25` (inclusive `a..=b`, half-open `a..b`).
pub fn parse_query_list(s: &str) -> Result<Vec<usize>> {
    let bad = |p: &str| {
        Error::param(
            "query list",
            p,
            "expected N, A..B or A..=B, comma-separated",
        )
    };
    let mut v = Vec::new();
    // A range may not list more queries than any traversal has.
    let check = |v: &[usize], part: &str, len: usize| {
        if v.len().saturating_add(len) > crate::pickle::MAX_QUERY_FRAMES {
            return Err(Error::param(
                "query list",
                part,
                format!(
                    "lists more than {} queries, more than any traversal has",
                    crate::pickle::MAX_QUERY_FRAMES
                ),
            ));
        }
        Ok(())
    };
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        if let Some((a, b)) = part.split_once("..=") {
            let (a, b): (usize, usize) = (
                a.trim().parse().map_err(|_| bad(part))?,
                b.trim().parse().map_err(|_| bad(part))?,
            );
            check(&v, part, b.saturating_sub(a).saturating_add(1))?;
            v.extend(a..=b);
        } else if let Some((a, b)) = part.split_once("..") {
            let (a, b): (usize, usize) = (
                a.trim().parse().map_err(|_| bad(part))?,
                b.trim().parse().map_err(|_| bad(part))?,
            );
            check(&v, part, b.saturating_sub(a))?;
            v.extend(a..b);
        } else {
            v.push(part.parse().map_err(|_| bad(part))?);
        }
    }
    Ok(v)
}

/// Reads one query index per line (or comma-separated ranges) from a file.
pub fn read_query_list(path: &Path) -> Result<Vec<usize>> {
    let bytes = read_bytes(path)?;
    let mut v = Vec::new();
    for row in spl_core::text::rows(text_of(path, &bytes)?) {
        v.extend(parse_query_list(row.text).map_err(|e| parse_err(path, row.line, e.to_string()))?);
    }
    Ok(v)
}

/// A point of the AUC-vs-TW or AUC-vs-latency figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    pub method: String,
    /// TW, or deployment latency in seconds.
    pub x: f64,
    /// AUC as a fraction (0…1).
    pub auc: f64,
}

/// Reads `method,X,auc` points (header required: `method,tw,auc` or
/// `method,latency_s,auc`; AUC as a fraction).
pub fn read_points(path: &Path, x_column: &str) -> Result<Vec<Point>> {
    let bytes = read_bytes(path)?;
    let rows = spl_core::text::rows(text_of(path, &bytes)?);
    let Some(spl_core::text::Row {
        line: hl,
        fields: header,
        ..
    }) = rows.first()
    else {
        return Err(parse_err(path, 1, "empty file"));
    };
    let want = ["method", x_column, "auc"];
    if header.iter().copied().ne(want) {
        return Err(parse_err(
            path,
            *hl,
            format!("expected header {}", want.join(",")),
        ));
    }
    let mut out = Vec::new();
    for spl_core::text::Row {
        line, fields: f, ..
    } in &rows[1..]
    {
        if f.len() != 3 {
            return Err(parse_err(
                path,
                *line,
                format!("expected 3 fields, got {}", f.len()),
            ));
        }
        let num = |s: &str| -> Result<f64> {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| parse_err(path, *line, format!("bad number {s:?}")))
        };
        let auc = num(f[2])?;
        if !(0.0..=1.0).contains(&auc) {
            return Err(parse_err(
                path,
                *line,
                format!("AUC {auc} is not a fraction in [0, 1]"),
            ));
        }
        out.push(Point {
            method: f[0].to_string(),
            x: num(f[1])?,
            auc,
        });
    }
    if out.is_empty() {
        return Err(parse_err(path, *hl, "no points"));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str, text: &str) -> (tempfile::TempDir, std::path::PathBuf) {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join(name);
        std::fs::write(&p, text).unwrap();
        (d, p)
    }

    #[test]
    fn query_map_with_gaps_and_empty_references() {
        let (_d, p) = tmp("m.csv", "query,reference\n0,5\n2,\n");
        assert_eq!(
            read_query_map(&p, 3).unwrap(),
            vec![vec![5], vec![], vec![]]
        );
        let (_d2, p2) = tmp("m.csv", "0,9\n0,2\n0,9\n");
        assert_eq!(read_query_map(&p2, 1).unwrap(), vec![vec![2, 9]]);
        let (_d3, p3) = tmp("m.csv", "3,1\n");
        assert!(read_query_map(&p3, 3)
            .unwrap_err()
            .to_string()
            .contains("out of range"));
        assert_eq!(read_ground_truth(&p3).unwrap().len(), 4);
    }

    fn line_of(e: Error) -> usize {
        match e {
            Error::Parse { line, .. } => line,
            other => panic!("not a parse error: {other}"),
        }
    }

    /// A header-less file whose first row had a bad field lost that row
    /// (taken for a header) and exited 0; so did one with a BOM.
    #[test]
    fn a_first_row_is_a_header_only_if_it_is_names() {
        let p = Path::new("gt.csv");
        for text in ["0,x5\n1,2\n", "1a,5b\n1,2\n", "0;5\n1,2\n", "0,5,\n1,2\n"] {
            let e = parse_query_map(p, text.as_bytes(), Some(3)).unwrap_err();
            assert_eq!(line_of(e), 1, "{text:?}");
        }
        // A BOM, then data: the first row is kept.
        let got = parse_query_map(p, b"\xef\xbb\xbf0,5\r\n1,2\r\n", Some(2)).unwrap();
        assert_eq!(got, vec![vec![5], vec![2]]);
        // A BOM, then a header of names: skipped.
        let got = parse_query_map(p, b"\xef\xbb\xbfquery,reference\n1,2\n", Some(2)).unwrap();
        assert_eq!(got, vec![vec![], vec![2]]);
    }

    /// CRLF line ends counted twice, so errors named the wrong line.
    #[test]
    fn errors_name_the_line_an_editor_shows() {
        let p = Path::new("gt.csv");
        let e = parse_query_map(p, b"query,reference\r\n0,1\r\n\r\n1,x\r\n", Some(2)).unwrap_err();
        assert_eq!(line_of(e), 4);
        let e = parse_query_map(p, b"0,1\r1,2\r2,y\r", Some(3)).unwrap_err();
        assert_eq!(line_of(e), 3);
        let e = parse_query_map(p, b"0,1\n\xff,2\n", Some(3)).unwrap_err();
        assert_eq!(line_of(e), 2);
    }

    /// A query index of 10^15 in a CSV read by frame allocated 10^15 rows.
    #[test]
    fn a_huge_query_index_is_an_error_before_any_allocation() {
        let p = Path::new("gt.csv");
        let e = parse_query_map(p, b"1000000000000000,1\n", None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("gt.csv") && e.contains("past any traversal"),
            "{e}"
        );
        let e = parse_ground_truth(p, b"5,1\n", Some(5))
            .unwrap_err()
            .to_string();
        assert!(e.contains("query 5 out of range"), "{e}");
        let e = parse_query_list("0..18446744073709551615")
            .unwrap_err()
            .to_string();
        assert!(e.contains("more than any traversal"), "{e}");
    }

    #[test]
    fn query_lists_and_ranges() {
        assert_eq!(
            parse_query_list("1, 3..5,7..=8").unwrap(),
            vec![1, 3, 4, 7, 8]
        );
        assert!(parse_query_list("a..b").is_err());
    }

    #[test]
    fn points_need_the_right_header_and_fractions() {
        let (_d, p) = tmp("tw.csv", "method,tw,auc\nSPL,10,0.9\n");
        assert_eq!(read_points(&p, "tw").unwrap()[0].x, 10.0);
        let (_d2, p2) = tmp("tw.csv", "method,tw,auc\nSPL,10,90\n");
        assert!(read_points(&p2, "tw")
            .unwrap_err()
            .to_string()
            .contains("fraction"));
        assert!(read_points(&p, "latency_s").is_err());
    }
}
