//! The set of query frames a comparison evaluates.
//!
//! Every method in a comparison is evaluated on the same queries (SPEC §5):
//! sequence methods cannot match the first frames of a traversal, so by
//! default the set is the queries that *every* compared method matched
//! ([`QuerySelection::Common`]). An explicit set is also accepted; a query
//! of an explicit set that a method left unmatched is never accepted for
//! that method (it can lower recall, never precision).

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use spl_core::Matches;

/// How to choose the evaluated queries.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum QuerySelection {
    /// Queries with a best match (not `None`) in every compared method.
    Common,
    /// Every query frame `0..n_query`.
    All,
    /// These query indices (each once, in range).
    Explicit(Vec<usize>),
}

/// The evaluated queries, sorted, with a description for reports.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct QuerySet {
    /// Sorted query indices (columns of the score matrices).
    pub indices: Vec<usize>,
    /// How the set was chosen (`common`, `all`, `explicit`).
    pub rule: String,
    /// Number of queries (columns) in the traversal.
    pub n_query: usize,
    /// The original frame of each of `indices`, when the query's rows are not
    /// all its frames (`spl-extract --skip-bad`); reports then name frames.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames: Option<Vec<usize>>,
}

impl QuerySet {
    /// Chooses the queries for `methods` (all of length `n_query`).
    ///
    /// Errors: a method whose length is not `n_query`, an explicit index out
    /// of range or repeated, or an empty result.
    pub fn select(
        selection: &QuerySelection,
        methods: &[(&str, &Matches)],
        n_query: usize,
    ) -> Result<QuerySet> {
        for (label, m) in methods {
            if m.len() != n_query {
                return Err(Error::Shape {
                    what: format!("{label}: matches"),
                    expected: format!("{n_query} queries"),
                    got: format!("{} queries", m.len()),
                });
            }
        }
        let (indices, rule) = match selection {
            QuerySelection::All => ((0..n_query).collect::<Vec<_>>(), "all"),
            QuerySelection::Common => (
                (0..n_query)
                    .filter(|&q| methods.iter().all(|(_, m)| m.best[q].is_some()))
                    .collect(),
                "common",
            ),
            QuerySelection::Explicit(list) => {
                let mut v = list.clone();
                v.sort_unstable();
                if let Some(&bad) = v.iter().find(|&&q| q >= n_query) {
                    return Err(Error::param(
                        "query index",
                        bad,
                        format!("out of range: the query traversal has {n_query} frames"),
                    ));
                }
                if let Some(w) = v.windows(2).find(|w| w[0] == w[1]) {
                    return Err(Error::param("query index", w[0], "listed more than once"));
                }
                (v, "explicit")
            }
        };
        if indices.is_empty() {
            return Err(Error::Empty(match selection {
                QuerySelection::Common => format!(
                    "no query of {n_query} is matched by every method ({})",
                    methods
                        .iter()
                        .map(|(l, _)| *l)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                _ => "the query set is empty".into(),
            }));
        }
        Ok(QuerySet {
            indices,
            rule: rule.into(),
            n_query,
            frames: None,
        })
    }

    /// Records the original frame of each query column (`None`: columns are
    /// frames), for reports.
    pub fn with_query_frames(mut self, frames: Option<&[usize]>) -> Self {
        self.frames = frames.map(|f| self.indices.iter().map(|&q| f[q]).collect());
        self
    }

    /// Number of evaluated queries.
    pub fn len(&self) -> usize {
        self.indices.len()
    }

    /// Always false for a set made by [`QuerySet::select`].
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }

    /// The indices (original frames when [`QuerySet::frames`] is set) as
    /// compact ranges, e.g. `9..=199` or `0..=3, 7, 9..=12`.
    pub fn ranges(&self) -> String {
        let mut out: Vec<String> = Vec::new();
        let mut i = 0;
        let v = self.frames.as_ref().unwrap_or(&self.indices);
        while i < v.len() {
            let mut j = i;
            while j + 1 < v.len() && v[j + 1] == v[j] + 1 {
                j += 1;
            }
            out.push(if j == i {
                v[i].to_string()
            } else {
                format!("{}..={}", v[i], v[j])
            });
            i = j + 1;
        }
        out.join(", ")
    }

    /// One line for reports: rule, count and ranges.
    pub fn describe(&self) -> String {
        let mut d = self.summary();
        if self.rule == "common" && self.len() < self.n_query {
            d.push_str(&format!(
                "; {} queries left out because a method did not match them (a sequence method \
                 has no match for its first frames); --queries all keeps them, unmatched ones \
                 counting as misses",
                self.n_query - self.len()
            ));
        }
        d
    }

    /// The set alone, e.g. `97 queries of 111 (common): 14..=110`, for captions.
    pub fn summary(&self) -> String {
        match &self.frames {
            None => format!(
                "{} queries of {} ({}): {}",
                self.len(),
                self.n_query,
                self.rule,
                self.ranges()
            ),
            Some(_) => format!(
                "{} queries of {} rows ({}; some query frames were skipped at extraction, \
                 so these are original frame numbers): {}",
                self.len(),
                self.n_query,
                self.rule,
                self.ranges()
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use spl_core::Match;

    fn m(v: &[Option<usize>]) -> Matches {
        Matches {
            best: v
                .iter()
                .map(|r| {
                    r.map(|reference| Match {
                        reference,
                        score: 1.0,
                    })
                })
                .collect(),
        }
    }

    #[test]
    fn common_set_is_the_queries_every_method_matched() {
        let a = m(&[None, Some(1), Some(2), Some(3)]);
        let b = m(&[Some(0), None, Some(2), Some(3)]);
        let s = QuerySet::select(&QuerySelection::Common, &[("a", &a), ("b", &b)], 4).unwrap();
        assert_eq!(s.indices, vec![2, 3]);
        assert_eq!(s.ranges(), "2..=3");
        // Issue 19: the cut is said, with the way to keep every query.
        let d = s.describe();
        assert!(
            d.starts_with("2 queries of 4 (common): 2..=3; 2 queries left out"),
            "{d}"
        );
        assert!(d.contains("--queries all"), "{d}");
        let all = QuerySet::select(&QuerySelection::All, &[("a", &a)], 4).unwrap();
        assert!(!all.describe().contains("left out"));
    }

    #[test]
    fn explicit_set_is_sorted_and_checked() {
        let a = m(&[Some(0); 5]);
        let s =
            QuerySet::select(&QuerySelection::Explicit(vec![4, 0, 1]), &[("a", &a)], 5).unwrap();
        assert_eq!(s.indices, vec![0, 1, 4]);
        assert_eq!(s.ranges(), "0..=1, 4");
        assert!(QuerySet::select(&QuerySelection::Explicit(vec![5]), &[("a", &a)], 5).is_err());
        let dup = QuerySet::select(&QuerySelection::Explicit(vec![1, 1]), &[("a", &a)], 5)
            .unwrap_err()
            .to_string();
        assert!(dup.contains("more than once"), "{dup}");
    }

    #[test]
    fn empty_common_set_is_an_error_naming_the_methods() {
        let a = m(&[None, Some(1)]);
        let b = m(&[Some(0), None]);
        let err = QuerySet::select(&QuerySelection::Common, &[("SPL", &a), ("SeqSLAM", &b)], 2)
            .unwrap_err()
            .to_string();
        assert!(err.contains("SPL, SeqSLAM"), "{err}");
    }

    #[test]
    fn rejects_methods_of_different_lengths() {
        let a = m(&[Some(0); 3]);
        let b = m(&[Some(0); 4]);
        let err = QuerySet::select(&QuerySelection::All, &[("a", &a), ("b", &b)], 3);
        assert!(matches!(err, Err(Error::Shape { .. })));
    }
}
