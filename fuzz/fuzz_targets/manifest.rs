//! The encoder weights manifest (`NAME.json`, `spl_encoder::manifest`).
//! spl-encoder links libtorch; its manifest module is plain data and
//! checks, written to compile on its own, and is included here by path so
//! that the fuzzer builds without libtorch.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../../crates/spl-encoder/src/manifest.rs"]
#[allow(dead_code)]
mod manifest;

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = manifest::Manifest::parse(data) {
        // A checked architecture computes its sizes without overflow.
        let keys = m.architecture.expected_keys();
        assert!(!keys.is_empty());
        assert!(m.architecture.descriptor_dim() >= 1);
    }
});
