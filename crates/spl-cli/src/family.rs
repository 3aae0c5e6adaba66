//! The paper's experiments on the datasets beyond the offline mirror:
//! Table III Nordland summer→fall on full frames, Table III Oxford RobotCar
//! overcast→sunlight and overcast→night, and the St Lucia table
//! (190809_0845 → the paper's eight query traversals, 20 m). Each is a
//! NetVLAD-front-end [`Family`], planned when its data is present; when it
//! is not, a skipped line says what is missing and how to get it.
//!
//! Where the paper leaves a choice open, SPEC §5/§6 decides, and the
//! report's Data section says what was chosen.

use crate::plan::{inputs, load, netvlad_family, Family, Inputs, PairSpec, Planner, Skipped};
use anyhow::{Context, Result};
use spl_data::{oxford, st_lucia, Dataset, LoadOptions, LocalProjection, RepairKind, Traversal};
use std::path::Path;

/// Plans one dataset found at `root`; returns skipped lines for the parts
/// of it that are absent (a query traversal, say).
type PlanFn = fn(&mut Planner, &Path) -> Result<Vec<Skipped>>;

/// A dataset beyond the mirror.
struct Beyond {
    /// The paper's experiment (the skipped line's subject).
    what: &'static str,
    dataset: Dataset,
    /// How to get the data.
    how: &'static str,
    /// What the dataset folder must hold before anything is loaded; `Some`
    /// says what is missing.
    incomplete: fn(&Path) -> Option<String>,
    /// The option that leaves it out, and whether it was given.
    flag: (&'static str, bool),
    plan: PlanFn,
}

/// Plans every dataset beyond the mirror that is present, and says for each
/// one that is not (or could not be planned) why, in `plan.skipped`.
pub(crate) fn beyond_mirror(p: &mut Planner) {
    let s = p.s;
    let all = [
        Beyond {
            what: "Table III Nordland summer→fall (full frames, NetVLAD front-end)",
            dataset: Dataset::Nordland,
            how: "get the full Nordland frames with `make data DATASET=nordland` (see data/README.md); the mirror has only 64×32 summer/winter",
            incomplete: |root| {
                (!root.join("fall").is_dir())
                    .then(|| format!("{} has no fall/ folder", root.display()))
            },
            flag: ("--skip-nordland", !s.nordland),
            plan: nordland_fall,
        },
        Beyond {
            what: "Table III Oxford RobotCar overcast→sunlight and overcast→night",
            dataset: Dataset::OxfordRobotCar,
            how: "get the three runs with `make data DATASET=oxford_robotcar` (see data/README.md; the RobotCar site needs a registered account)",
            incomplete: |root| {
                let queries: Vec<String> = oxford::RUNS[1..]
                    .iter()
                    .map(|(run, alias)| format!("{run} ({alias})"))
                    .collect();
                missing_folders(root, (oxford::REFERENCE, "the overcast reference run"), &queries)
            },
            flag: ("--skip-oxford", !s.oxford),
            plan: oxford_robotcar,
        },
        Beyond {
            what: "St Lucia table (8 query traversals, 20 m)",
            dataset: Dataset::StLucia,
            how: "get St Lucia Multiple Times of Day with `make data DATASET=st_lucia` (see data/README.md)",
            incomplete: |root| {
                let queries: Vec<String> = st_lucia::QUERIES.iter().map(|q| q.to_string()).collect();
                missing_folders(root, (st_lucia::REFERENCE, "the reference traversal"), &queries)
            },
            flag: ("--skip-st-lucia", !s.st_lucia),
            plan: st_lucia_table,
        },
    ];
    for b in all {
        let why = match spl_data::locate(b.dataset) {
            Err(e) => Some(format!("data missing: {e}; {}", b.how)),
            Ok(root) => match (b.incomplete)(&root) {
                Some(e) => Some(format!("data missing: {e}; {}", b.how)),
                None if b.flag.1 => Some(format!(
                    "present ({}), but not run: `{}` was given",
                    root.display(),
                    b.flag.0
                )),
                None => {
                    // A dataset that fails to load leaves no stage behind.
                    let (stages, experiments, data) = (
                        p.plan.stages.len(),
                        p.plan.experiments.len(),
                        p.plan.data.len(),
                    );
                    match (b.plan)(p, &root) {
                        Ok(parts) => {
                            p.plan.skipped.extend(parts);
                            None
                        }
                        Err(e) => {
                            p.plan.stages.truncate(stages);
                            p.plan.experiments.truncate(experiments);
                            p.plan.data.truncate(data);
                            Some(format!(
                                "present ({}), but it could not be planned: {e:#}; see data/README.md ({}) for the layout",
                                root.display(),
                                b.dataset.name()
                            ))
                        }
                    }
                }
            },
        };
        if let Some(why) = why {
            p.plan.skipped.push(Skipped {
                what: b.what.into(),
                why,
            });
        }
    }
}

/// What `root` lacks of a reference folder and at least one query folder
/// (`queries`: `name` or `name (what)`); `None` when it has them.
fn missing_folders(root: &Path, reference: (&str, &str), queries: &[String]) -> Option<String> {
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
fn projection(dataset: &str, ts: &[&Traversal]) -> Result<LocalProjection> {
    let all: Vec<&spl_data::Positions> = ts.iter().filter_map(|t| t.positions.as_ref()).collect();
    if all.len() != ts.len() {
        anyhow::bail!("{dataset}: a traversal has no positions");
    }
    LocalProjection::fit(&all).with_context(|| format!("{dataset}: positions are not GPS degrees"))
}

/// The training line of the families beyond the mirror.
fn training(p: &Planner, batch: Option<usize>) -> String {
    format!(
        "{} epochs (`--large-epochs`), {}, Adam lr 1e-3, plateau on top-1, TW {}, GPS in local metres standardised × 500, seed 0",
        p.s.large_epochs,
        match batch {
            Some(b) => format!("mini-batches of {b} windows"),
            None => "full batch (all windows)".into(),
        },
        p.s.tw
    )
}

/// The families beyond the mirror need no hook.
fn no_hook(_: &mut Planner, _: &crate::plan::Pairing) -> Result<()> {
    Ok(())
}

/// Nordland summer→fall on full frames at the paper's 0.1 fps (SPEC §6:
/// 3,577 frames, 1-fps frames 1, 11, …, 35,761), GPS from `nordland_gps` as
/// the learned models' positions, ground truth by frame index.
fn nordland_fall(p: &mut Planner, root: &Path) -> Result<Vec<Skipped>> {
    let ds = spl_data::nordland::NAME;
    let mut opts = LoadOptions::default();
    opts.nordland.frame_set = spl_data::nordland::FrameSet::Fps01;
    let (summer, fall) = (load(ds, "summer", &opts)?, load(ds, "fall", &opts)?);
    summer
        .check_aligned(&fall)
        .context("Nordland summer and fall are not frame-aligned")?;
    let proj = projection(ds, &[&summer, &fall])?;
    let su = inputs(p.ws, ds, "summer", summer, Some(&proj))?;
    let fa = inputs(p.ws, ds, "fall", fall, Some(&proj))?;
    let n = su.images.len();
    p.plan.data.push(format!(
        "Nordland full frames summer/fall: {} ({n} frames each: the paper's 0.1 fps set, 1-fps frames 1, 11, …, 35,761 (SPEC §6: 3,577), not the mirror's 10, 20, …; VGG16-NetVLAD at 224×224 on every frame; GPS from nordland_gps, row-aligned and tail-padded as DeepSeqSLAM does, projected to local metres (transverse Mercator centred at {:.4}°N {:.4}°E); ground truth by frame index, the videos being synchronised)",
        root.display(),
        proj.lat0,
        proj.lon0
    ));
    p.plan.data.push(crate::plan::gps_disagreement(
        &su.xy,
        &fa.xy,
        ("summer", "fall"),
    ));
    let family = Family {
        tag: "nordland-full".into(),
        dataset: "nordland".into(),
        traversals: vec![("summer".into(), su), ("fall".into(), fa)],
        references: vec!["summer".into()],
        pairs: vec![PairSpec {
            id: "nordland-full-summer-fall".into(),
            reference: "summer".into(),
            query: "fall".into(),
            title: format!("Nordland 0.1 fps summer→fall (full frames, {n} frames)"),
        }],
        epochs: p.s.large_epochs,
        batch: p.s.nordland_batch,
        metres: None,
        extra: Vec::new(),
        bayer: None,
        training: training(p, p.s.nordland_batch),
    };
    netvlad_family(p, &family, &mut no_hook)?;
    Ok(Vec::new())
}

/// The query's synchronisation note (median and largest distance to the
/// reference frame it was picked for).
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
fn oxford_robotcar(p: &mut Planner, root: &Path) -> Result<Vec<Skipped>> {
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
        inputs(p.ws, oxford::NAME, "overcast", reference, Some(&proj))?,
    )];
    for (alias, q) in queries {
        traversals.push((
            alias.to_string(),
            inputs(p.ws, oxford::NAME, alias, q, Some(&proj))?,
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
        })
        .collect();
    let family = Family {
        tag: "oxford".into(),
        dataset: oxford::NAME.into(),
        traversals,
        references: vec!["overcast".into()],
        pairs,
        epochs: p.s.large_epochs,
        batch: None,
        metres: None,
        extra: Vec::new(),
        bayer: Some("gbrg"),
        training: training(p, None),
    };
    netvlad_family(p, &family, &mut no_hook)?;
    Ok(skipped)
}

/// St Lucia: reference 190809_0845 against each of the paper's eight query
/// traversals that is present, the first 4,000 frames of each (SPEC §6),
/// each with its own GPS; ground truth by position within 20 m (SPEC §5),
/// since the traversals differ in speed.
fn st_lucia_table(p: &mut Planner, root: &Path) -> Result<Vec<Skipped>> {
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
    let mut traversals: Vec<(String, Inputs)> = Vec::new();
    for (name, t) in loaded {
        traversals.push((name.to_string(), inputs(p.ws, ds, name, t, Some(&proj))?));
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
        })
        .collect();
    let family = Family {
        tag: "st-lucia".into(),
        dataset: ds.into(),
        traversals,
        references: vec![st_lucia::REFERENCE.into()],
        pairs,
        epochs: p.s.large_epochs,
        batch: None,
        metres: Some(st_lucia::TOLERANCE_M),
        extra: Vec::new(),
        bayer: None,
        training: training(p, None),
    };
    netvlad_family(p, &family, &mut no_hook)?;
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
