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

/// Data rows of a CSV: comment (`#`) and blank lines skipped, fields trimmed;
/// a first row that does not parse as numbers is taken as a header.
fn csv_rows(path: &Path) -> Result<Vec<(usize, Vec<String>)>> {
    let text = std::fs::read_to_string(path).map_err(|e| spl_core::Error::io(path, e))?;
    let mut rows = Vec::new();
    // Accept CR, LF and CRLF line endings.
    for (i, line) in text.split(['\n', '\r']).enumerate() {
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        rows.push((i + 1, t.split(',').map(|f| f.trim().to_string()).collect()));
    }
    Ok(rows)
}

fn is_header(fields: &[String]) -> bool {
    fields
        .iter()
        .any(|f| !f.is_empty() && f.parse::<f64>().is_err())
}

/// Reads a `query,reference` table (header optional). A query may have
/// several rows, one per correct reference (as VPR-Bench's ground truth
/// lists several); a row with an empty reference, or a query not listed,
/// means "no true reference". Each query's references come back sorted and
/// deduplicated. Errors on out-of-range queries and unparsable fields.
pub fn read_query_map(path: &Path, n_query: usize) -> Result<Vec<Vec<usize>>> {
    query_map(path, Some(n_query))
}

/// Reads a `query,reference` table keyed by original query frame, for a
/// query whose rows skip frames (`spl-extract --skip-bad`): its number of
/// frames is not known, so any query index is accepted; the table is as
/// long as its largest query index + 1.
pub fn read_query_map_by_frame(path: &Path) -> Result<Vec<Vec<usize>>> {
    query_map(path, None)
}

fn query_map(path: &Path, n_query: Option<usize>) -> Result<Vec<Vec<usize>>> {
    let mut rows = csv_rows(path)?;
    if rows.first().is_some_and(|r| is_header(&r.1)) {
        rows.remove(0);
    }
    let mut map: Vec<Vec<usize>> = vec![Vec::new(); n_query.unwrap_or(0)];
    for (line, f) in &rows {
        if f.len() != 2 {
            return Err(parse_err(path, *line, "expected query,reference"));
        }
        let q: usize = f[0]
            .parse()
            .map_err(|_| parse_err(path, *line, format!("bad query index {:?}", f[0])))?;
        match n_query {
            Some(n) if q >= n => {
                return Err(parse_err(
                    path,
                    *line,
                    format!("query {q} out of range (n_query = {n})"),
                ))
            }
            None if q >= map.len() => map.resize(q + 1, Vec::new()),
            _ => {}
        }
        if !f[1].is_empty() {
            map[q].push(
                f[1].parse().map_err(|_| {
                    parse_err(path, *line, format!("bad reference index {:?}", f[1]))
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
/// (original) query frame, each query's true references sorted.
pub fn read_ground_truth(path: &Path) -> Result<Vec<Vec<usize>>> {
    let is_npy = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    if is_npy {
        crate::pickle::read_vpr_bench(path)
    } else {
        read_query_map_by_frame(path)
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
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        if let Some((a, b)) = part.split_once("..=") {
            let (a, b): (usize, usize) = (
                a.trim().parse().map_err(|_| bad(part))?,
                b.trim().parse().map_err(|_| bad(part))?,
            );
            v.extend(a..=b);
        } else if let Some((a, b)) = part.split_once("..") {
            let (a, b): (usize, usize) = (
                a.trim().parse().map_err(|_| bad(part))?,
                b.trim().parse().map_err(|_| bad(part))?,
            );
            v.extend(a..b);
        } else {
            v.push(part.parse().map_err(|_| bad(part))?);
        }
    }
    Ok(v)
}

/// Reads one query index per line (or comma-separated ranges) from a file.
pub fn read_query_list(path: &Path) -> Result<Vec<usize>> {
    let text = std::fs::read_to_string(path).map_err(|e| spl_core::Error::io(path, e))?;
    let mut v = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        v.extend(parse_query_list(t).map_err(|e| parse_err(path, i + 1, e.to_string()))?);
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
    let rows = csv_rows(path)?;
    let Some((hl, header)) = rows.first() else {
        return Err(parse_err(path, 1, "empty file"));
    };
    let want = ["method", x_column, "auc"];
    if header.iter().map(String::as_str).ne(want) {
        return Err(parse_err(
            path,
            *hl,
            format!("expected header {}", want.join(",")),
        ));
    }
    let mut out = Vec::new();
    for (line, f) in &rows[1..] {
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
        let auc = num(&f[2])?;
        if !(0.0..=1.0).contains(&auc) {
            return Err(parse_err(
                path,
                *line,
                format!("AUC {auc} is not a fraction in [0, 1]"),
            ));
        }
        out.push(Point {
            method: f[0].clone(),
            x: num(&f[1])?,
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
