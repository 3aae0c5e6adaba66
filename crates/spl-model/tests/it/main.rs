//! The one integration-test binary of spl-model: golden tests against
//! PyTorch, the binaries end to end, and training on real route data.

mod augment;
mod cli;
mod golden;
mod real_data;

use std::path::PathBuf;

/// Flushes denormals on the calling test thread (MXCSR is per thread, and
/// libtorch's worker threads inherit it from the thread that starts them;
/// SPEC §9: without it the backward pass on real descriptors is ~20× slower).
/// Every test calls this first.
pub fn init() {
    assert!(spl_torch::flush_denormals() || !cfg!(target_arch = "x86_64"));
}

/// This crate's test fixtures folder.
pub fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("fixtures")
}
