//! VPR-Bench's pickled ground truth (`spl_eval::pickle::parse_vpr_bench`).
//! An input that is not a `.npy` file is taken for the pickle itself and
//! put behind an object array's header, so that the fuzzer spends its time
//! on the pickle machine rather than on finding numpy's magic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let file = if data.starts_with(b"\x93NUMPY") {
        data.to_vec()
    } else {
        let dict = "{'descr': '|O', 'fortran_order': False, 'shape': (1,), }\n";
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend_from_slice(&(dict.len() as u16).to_le_bytes());
        b.extend_from_slice(dict.as_bytes());
        b.extend_from_slice(data);
        b
    };
    let name = Path::new("fuzz.npy");
    for n_query in [None, Some(data.len() % 64)] {
        if let Ok(map) = spl_eval::pickle::parse_vpr_bench(name, &file, n_query) {
            assert!(map.len() <= n_query.unwrap_or(spl_eval::pickle::MAX_QUERY_FRAMES));
        }
    }
});
