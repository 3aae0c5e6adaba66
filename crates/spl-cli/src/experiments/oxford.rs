//! Table III Oxford RobotCar overcast→sunlight and overcast→night (beyond
//! the mirror): the overcast run sampled to 1,000 frames 2 m apart, each
//! query run synchronised to it by position, raw Bayer images demosaiced.

use super::dataset::{missing_folders, projection, DatasetPlan};
use super::family::{self, Family, PairSpec, Source};
use crate::inputs::prepare;
use crate::plan::{PaperDataset, PaperTable, Skipped};
use crate::planner::Planner;
use anyhow::{Context, Result};
use spl_data::{oxford, LoadOptions, RepairKind, Traversal};
use std::path::Path;

/// The dataset's entry in [`super::DATASETS`].
pub(crate) fn dataset() -> DatasetPlan {
    DatasetPlan {
        what: "Table III Oxford RobotCar overcast→sunlight and overcast→night",
        dataset: spl_data::Dataset::OxfordRobotCar,
        how: "get the three runs with `make data DATASET=oxford_robotcar` (see data/README.md; the RobotCar site needs a registered account)",
        required: false,
        left_out: |s| (!s.oxford).then_some("--skip-oxford"),
        incomplete: |root| {
            let queries: Vec<String> = oxford::RUNS[1..]
                .iter()
                .map(|(run, alias)| format!("{run} ({alias})"))
                .collect();
            missing_folders(root, (oxford::REFERENCE, "the overcast reference run"), &queries)
        },
        plan,
    }
}

fn sync_note(t: &Traversal) -> String {
    t.repairs
        .iter()
        .rev()
        .find(|r| r.kind == RepairKind::Synchronised)
        .map(|r| r.message.clone())
        .unwrap_or_else(|| "no synchronisation note".into())
}

/// Oxford RobotCar: the overcast run (reference) sampled to 1,000 frames 2 m
/// apart along its track, each query run synchronised to it frame by frame
/// by position (SPEC §6: "1,000 synchronised frames"), so ground truth is by
/// frame index as on the other aligned datasets.
fn plan(p: &mut Planner, root: &Path) -> Result<Vec<Skipped>> {
    let opts = LoadOptions {
        oxford: oxford::OxfordOptions::paper_reference(),
        ..LoadOptions::default()
    };
    let mut reference: Option<Traversal> = None;
    let mut queries = Vec::new();
    let mut skipped = Vec::new();
    for &(run, alias) in &oxford::RUNS[1..] {
        if !root.join(run).is_dir() {
            skipped.push(Skipped {
                what: format!("Table III Oxford RobotCar overcast→{alias}"),
                why: format!(
                    "data missing: {} has no {run}/ ({alias}); get it with `make data DATASET=oxford_robotcar` (see data/README.md)",
                    root.display()
                ),
            });
            continue;
        }
        let pair = spl_data::load_pair(oxford::NAME, oxford::REFERENCE, run, &opts)
            .with_context(|| format!("loading Oxford RobotCar overcast→{alias} ({run})"))?;
        reference.get_or_insert(pair.reference);
        queries.push((alias, pair.query));
    }
    let reference = reference.context("no Oxford RobotCar query run")?;
    let mut all = vec![&reference];
    all.extend(queries.iter().map(|(_, q)| q));
    let proj = projection(oxford::NAME, &all)?;
    let notes: Vec<String> = queries
        .iter()
        .map(|(alias, q)| format!("{alias}: {}", sync_note(q)))
        .collect();
    let n = reference.len();
    let mut traversals = vec![(
        "overcast".to_string(),
        prepare(p.cache, oxford::NAME, "overcast", reference, Some(&proj))?,
    )];
    for (alias, q) in queries {
        traversals.push((
            alias.to_string(),
            prepare(p.cache, oxford::NAME, alias, q, Some(&proj))?,
        ));
    }
    p.plan.data.push(format!(
        "Oxford RobotCar: {} — reference overcast {}: {n} frames 2 m apart along its track from its first frame (SPEC §6 says 1,000 synchronised frames; the paper does not say which, the 2 m spacing is our choice); each query run synchronised to it, the query frame nearest in position to each reference frame, searching forward, at most 25 m off ({}); centre Bumblebee XB3 images as recorded (1280×960 raw Bayer GBRG, not undistorted), demosaiced by spl-extract `--bayer gbrg` (bilinear at full resolution: each missing colour the mean of its 3×3 neighbours of that colour) before the 224×224 resize; positions from INS (else GPS) interpolated to the image times, projected to local metres, each query with its own positions; ground truth by frame index, ±tolerance frames",
        root.display(),
        oxford::REFERENCE,
        notes.join("; ")
    ));
    let pairs = traversals[1..]
        .iter()
        .map(|(q, _)| PairSpec {
            id: format!("oxford-overcast-{q}"),
            reference: "overcast".into(),
            query: q.clone(),
            title: format!("Oxford RobotCar overcast→{q} ({n} frames)"),
            tables: vec![PaperTable::III],
            hook: None,
            positions_variant: false,
        })
        .collect();
    let f = Family {
        source: Source::Cnn {
            bayer: Some(crate::tools::Bayer::Gbrg),
            model: None,
        },
        ..Family::cnn(
            "oxford",
            PaperDataset::OxfordRobotCar,
            traversals,
            vec!["overcast".into()],
            pairs,
            p.s,
        )
    };
    family::plan(p, &f)?;
    Ok(skipped)
}
