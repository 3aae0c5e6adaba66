//! The `.npy` reader (`spl_core::npy`): the header alone, and whole arrays
//! as `f32` and `f64`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let name = Path::new("fuzz.npy");
    if let Ok(h) = spl_core::npy::raw_header(name, data) {
        assert!(h.data_offset <= data.len());
    }
    if let Ok(a) = spl_core::npy::parse_f32(name, data) {
        assert!(a.len() <= data.len());
    }
    if let Ok(a) = spl_core::npy::parse_f64(name, data) {
        assert!(a.len() <= data.len());
    }
});
