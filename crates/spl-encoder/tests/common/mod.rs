//! Inputs shared by the integration tests that run on real data: the offline
//! default weights (`make weights`; NOT the paper's weights) and the Gardens
//! Point folder of the offline data mirror.

use std::path::{Path, PathBuf};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The offline default weights' manifest (or `SPL_WEIGHTS`); panics with
/// what to run when it is missing.
pub fn default_weights() -> PathBuf {
    let p = std::env::var_os("SPL_WEIGHTS")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            repo_root().join("models/built/offline-imagenet-vgg16-netvlad8-gp-dayright.json")
        });
    assert!(
        p.is_file(),
        "{} not found: run `make weights` first",
        p.display()
    );
    p
}

/// The mirror's Gardens Point folder; panics with what to do when missing.
pub fn gardens_point() -> PathBuf {
    let m = spl_core::data_mirror()
        .expect("offline data mirror not found: set SPL_DATA_MIRROR or run `make data`");
    let gp = m.join("gardens_point");
    assert!(gp.is_dir(), "{} missing", gp.display());
    gp
}
