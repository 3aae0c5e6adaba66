//! What every dataset file of this folder declares ([`DatasetPlan`]), and
//! the helpers they share.

use crate::plan::Skipped;
use crate::planner::Planner;
use crate::settings::Settings;
use crate::tools::Schedule;
use anyhow::{Context, Result};
use spl_data::{LocalProjection, Traversal};
use std::path::Path;

/// One dataset's experiments in `spl reproduce`.
pub(crate) struct DatasetPlan {
    /// The paper's experiments on it, as a skipped line names them.
    pub what: &'static str,
    /// Where its data is found (`spl_data::locate`).
    pub dataset: spl_data::Dataset,
    /// How to get the data when it is missing.
    pub how: &'static str,
    /// Part of the offline default: missing data is an error (saying
    /// `how`), not a skipped line, and a dataset that fails to plan stops
    /// the run.
    pub required: bool,
    /// The option that leaves it out, when this run gave it.
    pub left_out: fn(&Settings) -> Option<&'static str>,
    /// What the data folder lacks before anything is loaded (`None`: nothing).
    pub incomplete: fn(&Path) -> Option<String>,
    /// Plans its experiments from the data at `root`; returns skipped lines
    /// for the parts of it that are absent (a query traversal, say).
    pub plan: fn(&mut Planner, &Path) -> Result<Vec<Skipped>>,
}

/// What `root` lacks of a reference folder and at least one query folder
/// (`queries`: `name` or `name (what)`); `None` when it has them.
pub(crate) fn missing_folders(
    root: &Path,
    reference: (&str, &str),
    queries: &[String],
) -> Option<String> {
    if !root.join(reference.0).is_dir() {
        return Some(format!(
            "{} has no {}/ ({})",
            root.display(),
            reference.0,
            reference.1
        ));
    }
    let folder = |q: &String| q.split(' ').next().unwrap_or("").to_string();
    (!queries.iter().any(|q| root.join(folder(q)).is_dir())).then(|| {
        format!(
            "{} has none of the query folders {}",
            root.display(),
            queries.join(", ")
        )
    })
}

/// One transverse-Mercator projection for every traversal of a dataset, so
/// their GPS positions become comparable local metres.
pub(crate) fn projection(dataset: &str, ts: &[&Traversal]) -> Result<LocalProjection> {
    let all: Vec<&spl_data::Positions> = ts.iter().filter_map(|t| t.positions.as_ref()).collect();
    if all.len() != ts.len() {
        anyhow::bail!("{dataset}: a traversal has no positions");
    }
    LocalProjection::fit(&all).with_context(|| format!("{dataset}: positions are not GPS degrees"))
}

/// The training line of the datasets beyond the mirror.
pub(crate) fn training_beyond(s: &Settings, schedule: &Schedule) -> String {
    format!(
        "{}, plateau on top-1, TW {}, GPS in local metres standardised {}, seed 0",
        schedule.describe(&format!("{} epochs (`--large-epochs`)", s.large_epochs)),
        s.tw,
        schedule.weight()
    )
}
