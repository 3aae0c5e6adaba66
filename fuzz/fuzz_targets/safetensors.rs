//! The safetensors reader that checks a weights file before libtorch sees
//! it (`spl_core::safetensors::parse`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(tensors) = spl_core::safetensors::parse(data) {
        let mut used = 0usize;
        for t in &tensors {
            let n: usize = t.shape.iter().product();
            assert_eq!(n * t.dtype.size(), t.data.len());
            used += t.data.len();
        }
        assert!(used <= data.len());
    }
});
