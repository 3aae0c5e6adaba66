//! Reading the pickled object arrays that numpy writes with
//! `np.save(..., allow_pickle=True)`, without Python: enough of the pickle
//! machine (protocols 2–5, as numpy and Python 2's `cPickle` write them) to
//! rebuild nested lists, tuples, integers and numpy arrays and scalars.
//!
//! The one use here is VPR-Bench's ground truth (`ground_truth_new.npy`): an
//! object array of rows `[query index, list of correct reference indices]`,
//! read by [`read_vpr_bench`]. Nothing is executed: a global other than the
//! handful numpy's own pickles name (array reconstruction, dtypes, scalars,
//! `range`, `_codecs.encode`) is an error.

use crate::error::{Error, Result};
use std::path::Path;

mod machine;
mod plain;

use machine::Machine;
use plain::{as_index, Plain, Reader};

/// The most query frames a ground-truth table may name when the caller does
/// not say how many the query has: no traversal has a million frames, and a
/// table that long (24 MB) is the most a file can make this reader allocate.
pub const MAX_QUERY_FRAMES: usize = 1 << 20;

/// Reads a VPR-Bench ground-truth file: [`parse_vpr_bench`] of its bytes.
pub fn read_vpr_bench(path: &Path, n_query: Option<usize>) -> Result<Vec<Vec<usize>>> {
    let bytes = std::fs::read(path).map_err(|e| spl_core::Error::io(path, e))?;
    parse_vpr_bench(path, &bytes, n_query)
}

/// Reads the bytes of a VPR-Bench ground-truth file (`path` names it in
/// errors): a `.npy` object array whose rows are `[query index, correct
/// reference index or list of them]` (numpy's pickle, from Python 2 or 3,
/// numpy 1 or 2). Returns, per query index, its sorted, deduplicated
/// correct reference indices; the vector is as long as the largest query
/// index + 1, and a query not listed has none.
///
/// A query index must be below `n_query` (the query's frames) when it is
/// given, below [`MAX_QUERY_FRAMES`] when not; it is checked before
/// anything is allocated for it.
///
/// Errors name the file and the row: not a pickled object array, a row that
/// is not a pair, a query listed twice or out of range, negative or
/// fractional indices; and anything in the pickle that is malformed or
/// declares more than the file holds.
pub fn parse_vpr_bench(
    path: &Path,
    bytes: &[u8],
    n_query: Option<usize>,
) -> Result<Vec<Vec<usize>>> {
    let bad = |reason: String| Error::Parse {
        path: path.into(),
        line: 0,
        reason,
    };
    let h = spl_core::npy::raw_header(path, bytes)?;
    if h.descr != "|O" {
        return Err(bad(format!(
            "dtype {:?}: a VPR-Bench ground truth is an object array ('|O', saved with allow_pickle=True)",
            h.descr
        )));
    }
    let pickle = &bytes[h.data_offset..];
    let (arena, root) = Machine::new(pickle)
        .run()
        .map_err(|e| bad(format!("reading its pickle: {e}")))?;
    let table = Reader::new(&arena, pickle.len())
        .plain(root, 0)
        .map_err(|e| bad(format!("reading its pickle: {e}")))?;
    let Plain::Seq(rows) = table else {
        return Err(bad("the array is not a table of rows".into()));
    };
    let limit = n_query.unwrap_or(MAX_QUERY_FRAMES);
    let mut out: Vec<Option<Vec<usize>>> = Vec::new();
    for (i, row) in rows.iter().enumerate() {
        let row_err = |r: String| bad(format!("row {i}: {r}"));
        let Plain::Seq(pair) = row else {
            return Err(row_err("expected [query, references]".into()));
        };
        let [q, refs] = pair.as_slice() else {
            return Err(row_err(format!(
                "expected [query, references], got {} items",
                pair.len()
            )));
        };
        let q = as_index(q).map_err(|e| row_err(format!("query: {e}")))?;
        if q >= limit {
            return Err(row_err(match n_query {
                Some(n) => format!("query {q} is listed, but the query has {n} frames (0..{n})"),
                None => {
                    format!("query {q} is past any traversal's frames (at most {MAX_QUERY_FRAMES})")
                }
            }));
        }
        let mut refs: Vec<usize> = match refs {
            Plain::Seq(v) => v
                .iter()
                .map(as_index)
                .collect::<std::result::Result<_, _>>()
                .map_err(|e| row_err(format!("references: {e}")))?,
            one => vec![as_index(one).map_err(|e| row_err(format!("reference: {e}")))?],
        };
        refs.sort_unstable();
        refs.dedup();
        if q >= out.len() {
            out.resize(q + 1, None);
        }
        if out[q].replace(refs).is_some() {
            return Err(row_err(format!("query {q} listed twice")));
        }
    }
    Ok(out.into_iter().map(Option::unwrap_or_default).collect())
}

#[cfg(test)]
mod tests;
