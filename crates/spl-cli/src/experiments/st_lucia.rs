//! The St Lucia table (beyond the mirror): reference 190809_0845 against
//! each of the paper's eight query traversals that is present, the first
//! 4,000 frames of each, ground truth by position within 20 m.

use super::dataset::{missing_folders, projection, DatasetPlan};
use super::family::{self, Family, PairSpec};
use crate::inputs::{load, prepare, TraversalInputs};
use crate::plan::{PaperDataset, Skipped};
use crate::planner::Planner;
use anyhow::Result;
use spl_data::{st_lucia, LoadOptions};
use std::path::Path;

/// The dataset's entry in [`super::DATASETS`].
pub(crate) fn dataset() -> DatasetPlan {
    DatasetPlan {
        what: "St Lucia table (8 query traversals, 20 m)",
        dataset: spl_data::Dataset::StLucia,
        how: "get St Lucia Multiple Times of Day with `make data DATASET=st_lucia` (see data/README.md)",
        required: false,
        left_out: |s| (!s.st_lucia).then_some("--skip-st-lucia"),
        incomplete: |root| {
            let queries: Vec<String> = st_lucia::QUERIES.iter().map(|q| q.to_string()).collect();
            missing_folders(root, (st_lucia::REFERENCE, "the reference traversal"), &queries)
        },
        plan,
    }
}

/// St Lucia: reference 190809_0845 against each of the paper's eight query
/// traversals that is present, the first 4,000 frames of each (SPEC §6),
/// each with its own GPS; ground truth by position within 20 m (SPEC §5),
/// since the traversals differ in speed.
fn plan(p: &mut Planner, root: &Path) -> Result<Vec<Skipped>> {
    let opts = LoadOptions::default();
    let ds = st_lucia::NAME;
    let (present, absent): (Vec<&str>, Vec<&str>) = st_lucia::QUERIES
        .iter()
        .copied()
        .partition(|q| root.join(q).is_dir());
    let mut loaded = vec![(st_lucia::REFERENCE, load(ds, st_lucia::REFERENCE, &opts)?)];
    for &q in &present {
        loaded.push((q, load(ds, q, &opts)?));
    }
    let proj = projection(ds, &loaded.iter().map(|(_, t)| t).collect::<Vec<_>>())?;
    let mut traversals: Vec<(String, TraversalInputs)> = Vec::new();
    for (name, t) in loaded {
        traversals.push((
            name.to_string(),
            prepare(p.cache, ds, name, t, Some(&proj))?,
        ));
    }
    let n = traversals[0].1.images.len();
    p.plan.data.push(format!(
        "St Lucia Multiple Times of Day: {} — reference {}, queries {} (the paper's eight query traversals that are present; 100909_0845 is not among them); the first {n} frames of each (SPEC §6: 4,000, 640×480 at 15 fps); positions: each traversal's own GPS (fGPS.txt, one fix per frame, latitude sign restored), projected to local metres (transverse Mercator centred at {:.4}°N {:.4}°E); the learned models get the query's own GPS as positions; ground truth by position, a match correct within {} m of the query (SPEC §5), not by frame index: the traversals differ in speed",
        root.display(),
        st_lucia::REFERENCE,
        present.join(", "),
        proj.lat0,
        proj.lon0,
        st_lucia::TOLERANCE_M
    ));
    let pairs = present
        .iter()
        .map(|q| PairSpec {
            id: format!("st-lucia-{q}"),
            reference: st_lucia::REFERENCE.into(),
            query: q.to_string(),
            title: format!("St Lucia {}→{q}", st_lucia::REFERENCE),
            tables: Vec::new(),
            hook: None,
            positions_variant: false,
        })
        .collect();
    let f = Family {
        truth: family::Truth::Metres(st_lucia::TOLERANCE_M),
        ..Family::cnn(
            "st-lucia",
            PaperDataset::StLucia,
            traversals,
            vec![st_lucia::REFERENCE.into()],
            pairs,
            p.s,
        )
    };
    family::plan(p, &f)?;
    let mut skipped = Vec::new();
    if !absent.is_empty() {
        skipped.push(Skipped {
            what: format!("St Lucia table: queries {}", absent.join(", ")),
            why: format!(
                "data missing: {} has no {}; get them with `make data DATASET=st_lucia` (see data/README.md)",
                root.display(),
                absent
                    .iter()
                    .map(|q| format!("{q}/"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        });
    }
    Ok(skipped)
}
