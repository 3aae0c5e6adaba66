//! Table III Nordland summer→fall on full frames (beyond the mirror), at the
//! paper's 0.1 fps (SPEC §6: 3,577 frames, 1-fps frames 1, 11, …, 35,761),
//! GPS from `nordland_gps` as the learned models' positions, ground truth by
//! frame index.

use super::dataset::{projection, training_beyond, DatasetPlan};
use super::family::{self, Family, PairSpec};
use super::nordland_gps::gps_disagreement;
use crate::inputs::{load, prepare};
use crate::plan::{PaperDataset, PaperTable, Skipped};
use crate::planner::Planner;
use anyhow::{Context, Result};
use spl_data::LoadOptions;
use std::path::Path;

/// The dataset's entry in [`super::DATASETS`].
pub(crate) fn dataset() -> DatasetPlan {
    DatasetPlan {
        what: "Table III Nordland summer→fall (full frames, NetVLAD front-end)",
        dataset: spl_data::Dataset::Nordland,
        how: "get the full Nordland frames with `make data DATASET=nordland` (see data/README.md); the mirror has only 64×32 summer/winter",
        required: false,
        left_out: |s| (!s.nordland).then_some("--skip-nordland"),
        incomplete: |root| {
            (!root.join("fall").is_dir()).then(|| format!("{} has no fall/ folder", root.display()))
        },
        plan,
    }
}

fn plan(p: &mut Planner, root: &Path) -> Result<Vec<Skipped>> {
    let ds = spl_data::nordland::NAME;
    let mut opts = LoadOptions::default();
    opts.nordland.frame_set = spl_data::nordland::FrameSet::Fps01;
    let (summer, fall) = (load(ds, "summer", &opts)?, load(ds, "fall", &opts)?);
    summer
        .check_aligned(&fall)
        .context("Nordland summer and fall are not frame-aligned")?;
    let proj = projection(ds, &[&summer, &fall])?;
    let su = prepare(p.cache, ds, "summer", summer, Some(&proj))?;
    let fa = prepare(p.cache, ds, "fall", fall, Some(&proj))?;
    let n = su.images.len();
    p.plan.data.push(format!(
        "Nordland full frames summer/fall: {} ({n} frames each: the paper's 0.1 fps set, 1-fps frames 1, 11, …, 35,761 (SPEC §6: 3,577), not the mirror's 10, 20, …; VGG16-NetVLAD at 224×224 on every frame; GPS from nordland_gps, row-aligned and tail-padded as DeepSeqSLAM does, projected to local metres (transverse Mercator centred at {:.4}°N {:.4}°E); ground truth by frame index, the videos being synchronised)",
        root.display(),
        proj.lat0,
        proj.lon0
    ));
    p.plan
        .data
        .push(gps_disagreement(&su.xy, &fa.xy, ("summer", "fall")));
    let s = p.s;
    let f = Family {
        batch: s.nordland_batch,
        training: training_beyond(s, s.nordland_batch),
        ..Family::cnn(
            "nordland-full",
            PaperDataset::Nordland,
            vec![("summer".into(), su), ("fall".into(), fa)],
            vec!["summer".into()],
            vec![PairSpec {
                id: "nordland-full-summer-fall".into(),
                reference: "summer".into(),
                query: "fall".into(),
                title: format!("Nordland 0.1 fps summer→fall (full frames, {n} frames)"),
                tables: vec![PaperTable::III],
                hook: None,
            }],
            s,
        )
    };
    family::plan(p, &f)?;
    Ok(Vec::new())
}
