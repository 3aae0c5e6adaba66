//! Keeping freed memory in the process.
//!
//! glibc's `malloc` serves every block above its mmap threshold (128 KiB at
//! first, raised as blocks are freed but never above 32 MiB) with a fresh
//! `mmap` and gives it back to the kernel on `free`. libtorch allocates each
//! layer's activations anew on every forward pass, and VGG16's at 224×224
//! are tens of MiB, so every batch page-faults its activations in again and
//! the kernel zeroes them: 32 Gardens Point images through spl-extract took
//! ~4.2 s of system time in 1.4 million page faults, against ~0.55 s and
//! 170,000 with the thresholds below, and ran 1.29× faster in wall time
//! (`scripts/compare-allocator.sh`, docs/benchmarks/encoder.md). Raising the
//! mmap threshold to 1 GiB and the trim threshold to 2 GiB − 1 lets freed
//! blocks be reused instead; the process keeps its high-water mark, which
//! it reaches anyway.

/// Raises glibc's mmap and trim thresholds (see the module's documentation);
/// returns whether they were set. Leaves them alone where the user set them
/// (`MALLOC_MMAP_THRESHOLD_`, `MALLOC_TRIM_THRESHOLD_`, `GLIBC_TUNABLES`)
/// and off glibc.
pub fn keep_freed_memory() -> bool {
    keep_unless_set(|v| std::env::var_os(v).is_some())
}

/// The user's own allocator settings, any one of which leaves glibc alone.
const USER_SETTINGS: [&str; 3] = [
    "MALLOC_MMAP_THRESHOLD_",
    "MALLOC_TRIM_THRESHOLD_",
    "GLIBC_TUNABLES",
];

fn keep_unless_set(is_set: impl Fn(&str) -> bool) -> bool {
    !USER_SETTINGS.iter().any(|v| is_set(v)) && set_thresholds()
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[allow(unsafe_code)]
fn set_thresholds() -> bool {
    // SAFETY: mallopt only changes the allocator's parameters; it is called
    // at start-up, before the binary starts threads of its own.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 1 << 30) == 1
            && libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX) == 1
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn set_thresholds() -> bool {
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_users_allocator_settings_win() {
        for v in USER_SETTINGS {
            assert!(
                !keep_unless_set(|name| name == v),
                "{v} set, thresholds changed anyway"
            );
        }
        let on_glibc = cfg!(all(target_os = "linux", target_env = "gnu"));
        assert_eq!(keep_unless_set(|_| false), on_glibc);
    }
}
