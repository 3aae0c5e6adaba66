//! The integration tests of `spl-baselines`, one binary (as ripgrep does):
//! the real `spl-match` binary on small fixtures ([`cli`]), ISM against its
//! authors' code ([`ism`]), MCN against the Python ports of its model
//! ([`mcn`]), VPR against its authors' C++ code ([`vpr`]) and the methods on real Nordland data from the offline mirror
//! ([`nordland`]), and the output folder as one unit ([`outputs`]); the
//! helpers they share are here.

mod cli;
mod ism;
mod mcn;
mod nordland;
mod outputs;
mod vpr;

use std::process::{Command, Output};

/// Runs the real `spl-match` with `args`.
fn spl_match(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spl-match"))
        .args(args)
        .output()
        .expect("spl-match runs")
}

/// A run's standard error as text.
fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// splitmix64: a well-mixed hash, so that fixture frames have no periodic structure.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E3779B97F4A7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
    z ^ (z >> 31)
}
