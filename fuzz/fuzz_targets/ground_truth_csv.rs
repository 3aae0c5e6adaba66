//! The `query,reference` ground-truth CSV (`spl_eval::io::parse_query_map`),
//! with and without a query count.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let name = Path::new("fuzz.csv");
    for n_query in [None, Some(data.len() % 64)] {
        if let Ok(map) = spl_eval::io::parse_query_map(name, data, n_query) {
            match n_query {
                Some(n) => assert_eq!(map.len(), n),
                None => assert!(map.len() <= spl_eval::pickle::MAX_QUERY_FRAMES),
            }
        }
    }
    // The query list reader shares the same lines.
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = spl_eval::io::parse_query_list(text);
    }
});
