//! Table III Nordland summer→fall on full frames (beyond the mirror), at the
//! paper's 0.1 fps (SPEC §6: 3,577 frames, 1-fps frames 1, 11, …, 35,761),
//! GPS from `nordland_gps` as the learned models' positions, ground truth by
//! frame index.

use super::dataset::{projection, training_beyond, DatasetPlan};
use super::family::{self, Family, PairSpec};
use super::nordland_gps::{gps_disagreement, synchronised, synchronised_line};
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
    // The paper's protocol: both seasons at summer's time-aligned positions;
    // fall's own log (row-aligned) only for the report's measurement of it.
    let opts = synchronised(spl_data::nordland::FrameSet::Fps01);
    let mut own = LoadOptions::default();
    own.nordland.frame_set = spl_data::nordland::FrameSet::Fps01;
    let (summer, fall) = (load(ds, "summer", &opts)?, load(ds, "fall", &opts)?);
    let fall_own = load(ds, "fall", &own)?;
    summer
        .check_aligned(&fall)
        .context("Nordland summer and fall are not frame-aligned")?;
    let proj = projection(ds, &[&summer, &fall, &fall_own])?;
    let positions_line = synchronised_line(&summer, "fall");

    let su = prepare(p.cache, ds, "summer", summer, Some(&proj))?;
    let fa = prepare(p.cache, ds, "fall", fall, Some(&proj))?;
    // Only for the report's measurement: no positions file, no image folder.
    let fall_own_xy = fall_own
        .positions
        .as_ref()
        .context("Nordland fall's own GPS log gave no positions")?
        .to_metres(&proj)
        .context("Nordland fall's own GPS to metres")?
        .data;
    let n = su.images.len();
    p.plan.data.push(format!(
        "Nordland full frames summer/fall: {} ({n} frames each: the paper's 0.1 fps set, 1-fps frames 1, 11, …, 35,761 (SPEC §6: 3,577), not the mirror's 10, 20, …; VGG16-NetVLAD at 224×224 on every frame; GPS projected to local metres (transverse Mercator centred at {:.4}°N {:.4}°E); ground truth by frame index, the videos being synchronised)",
        root.display(),
        proj.lat0,
        proj.lon0
    ));
    p.plan.data.push(positions_line);
    p.plan
        .data
        .push(gps_disagreement(&su.xy, &fall_own_xy, ("summer", "fall")));
    let s = p.s;
    let f = Family {
        schedule: s.nordland_schedule,
        training: training_beyond(s, &s.nordland_schedule),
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
                positions_variant: false,
            }],
            s,
        )
    };
    family::plan(p, &f)?;
    Ok(Vec::new())
}
