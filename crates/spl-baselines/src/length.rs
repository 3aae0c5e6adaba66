//! The shortest traversals a sequence method can run on, as one value that
//! both the matcher's own check and a planner (`spl run`, which must list a
//! method that a short route cannot feed as not run, before any work) read.

use crate::validate;
use spl_core::Result;

/// The frames a method's parameters need on each side, and the parameter
/// that sets them (`ds = 10` needs 11 query frames).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MinFrames {
    /// The parameter's name, as the matcher's errors write it.
    pub param: &'static str,
    /// Its value.
    pub value: usize,
    pub reference: usize,
    pub query: usize,
}

impl MinFrames {
    /// A sequence of `value` frames on both sides.
    pub(crate) fn both(param: &'static str, value: usize, frames: usize) -> Self {
        MinFrames {
            param,
            value,
            reference: frames,
            query: frames,
        }
    }

    /// An error naming the parameter and the side that is too short (the
    /// query first), or `Ok` when both traversals are long enough.
    pub fn check(&self, n_reference: usize, n_query: usize) -> Result<()> {
        validate::long_enough(self.param, self.value, self.query, "query", n_query)?;
        validate::long_enough(
            self.param,
            self.value,
            self.reference,
            "reference",
            n_reference,
        )
    }
}
