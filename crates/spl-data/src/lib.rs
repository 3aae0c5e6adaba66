//! Traversals of the paper's datasets: ordered image lists, positions (GPS in
//! degrees or metres, or synthetic), dataset layouts, and the record of every
//! repair made while loading.
//!
//! One loader per dataset ([`gardens_point`], [`nordland`], [`oxford`],
//! [`st_lucia`]) returns a [`Traversal`]; [`resolve::load`] finds a dataset by
//! name (the repository's `data/cache/` first, then the offline mirror) and
//! loads a traversal ready for feature extraction and training. Loaders never
//! misalign silently: a missing or extra frame, a length mismatch or an
//! unparsable row is an [`Error`] naming the file (and line), and every
//! documented repair (Nordland's corrupt GPS rows, tail padding, St Lucia's
//! latitude sign, Oxford's absent chunks) is a [`Repair`] in the result.
//! [`geo`] converts latitude/longitude to local metres for metre tolerances;
//! [`fetch`] verifies checksums and fills `data/cache/`; [`shards`] joins the
//! descriptor files of `spl-extract --shard I/N` run on many machines.
//!
//! This crate must not depend on libtorch, on image decoding, or on any
//! workspace crate other than `spl-core`.

pub mod error;
pub mod fetch;
pub mod fixtures;
pub mod frames;
pub mod gardens_point;
pub mod geo;
pub mod nordland;
pub mod oxford;
pub mod resolve;
pub mod shards;
pub mod st_lucia;
pub mod text;
pub mod traversal;

pub use error::{Error, Result};
pub use geo::{haversine_m, LocalProjection, Utm};
pub use resolve::{load, load_pair, locate, Dataset, LoadOptions, Pair};
pub use traversal::{PositionUnit, Positions, Repair, RepairKind, Traversal};
