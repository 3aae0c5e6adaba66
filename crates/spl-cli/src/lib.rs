//! `spl reproduce`: the paper's experiments end to end on the data present,
//! ending in one report (`<out>/<run>/REPORT.md`).
//!
//! The orchestration runs the other binaries of the workspace (`spl-extract`,
//! `spl-train`, `spl-localize`, `spl-match`, `spl-eval`, found next to `spl`)
//! as subprocesses, so this crate does not link libtorch. Every stage is
//! cached under `<out>/cache/<stage>-<key>/` by the hash of its inputs
//! ([`stage`]). The plan ([`plan`]: stages of the experiment graph
//! ([`graph`]), each carrying its tool's typed options ([`tools`])) is built
//! by [`experiments`], one file per dataset, before anything runs, which
//! gives `--dry-run`; [`run`] executes it phase by phase on a pool of jobs;
//! [`run_report`] writes the paper-shaped tables (`REPORT.md`).
//!
//! Layering (no file imports one above it): `settings`, `stage`, `tools` →
//! `graph` → `plan`, `inputs` → `planner`, `sweep` → `experiments` →
//! `run`, `timing` → `run_report`.
//!
//! It depends on `spl-core`, `spl-data` (loaders), `spl-baselines` (the pixel
//! front-end) and `spl-eval` (the paper's numbers, metrics files); it must
//! not depend on libtorch.

pub mod experiments;
pub mod graph;
mod inputs;
pub mod pixels;
pub mod plan;
mod planner;
pub mod run;
pub mod run_report;
pub mod settings;
pub mod stage;
pub mod sweep;
pub mod timing;
pub mod tools;
