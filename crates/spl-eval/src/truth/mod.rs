//! Ground truth as it is asked for ([`GroundTruthChoice`], what `spl-eval
//! evaluate`'s flags say) and as it is built for the methods' rows
//! ([`build`], or [`listed`] and [`by_positions`] for lists and positions
//! already in memory).

mod build;
mod choice;

pub use build::{build, by_positions, listed, Rows};
pub use choice::{GroundTruthChoice, DEFAULT_TOLERANCE};
