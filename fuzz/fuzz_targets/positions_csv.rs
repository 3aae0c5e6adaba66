//! The positions CSV (`spl_core::positions::parse_csv_bytes`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    if let Ok(p) = spl_core::positions::parse_csv_bytes(Path::new("fuzz.csv"), data) {
        assert!(p.nrows() >= 1 && p.ncols() == 2);
        assert!(p.iter().all(|v| v.is_finite()));
    }
});
