//! The run record every tool writes beside its outputs (filled in by
//! issue 18's file contract).
