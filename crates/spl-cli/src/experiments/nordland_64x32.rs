//! Nordland 64×32 summer→winter (offline mirror): pixel descriptors (the
//! frames are too small for the CNN), SPL, BL and both ablations trained on
//! summer, the classical methods on pixels, both seasons at summer's
//! time-aligned GPS positions (the paper's protocol) and a variant whose
//! query gets winter's own log, the query-perturbation sweeps in metres
//! around those positions, and the Table VI timing.

use super::dataset::DatasetPlan;
use super::family::{self, Classical, Costs, Family, MatchOn, Model, PairSpec, Pairing, Source};
use super::nordland_gps::{gps_disagreement, synchronised, synchronised_line};
use super::sweeps;
use crate::graph::{MethodKind, TimingInputs};
use crate::inputs::{load, prepare};
use crate::plan::{PaperDataset, PaperTable, Skipped, TimingRun};
use crate::planner::Planner;
use crate::settings::Settings;
use crate::sweep;
use crate::tools::{Arch, Distance, MatchArgs, NoiseUnit};
use anyhow::{Context, Result};
use serde_json::json;
use std::path::Path;

/// The dataset's entry in [`super::DATASETS`].
pub(crate) fn dataset() -> DatasetPlan {
    DatasetPlan {
        what: "Nordland 64×32 summer→winter (Tables III, V, VI)",
        dataset: spl_data::Dataset::Nordland64x32,
        how: "Nordland 64×32 is needed (`make data-nordland_64x32 data-nordland_gps`)",
        required: true,
        left_out: |s| (!s.nordland).then_some("--skip-nordland"),
        incomplete: |_| None,
        plan,
    }
}

const FRONT_END: &str = "no CNN: pixel descriptors (64×32 grey, 8×8 patch-normalised, centred, L2-normalised); SeqSLAM/HMM on OpenSeqSLAM's SAD pixel front-end";

/// A count with thousands separators (`3,576`).
fn thousands(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, ch) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(ch);
    }
    out
}

fn describe(s: &Settings, pair: &PairSpec, m: &Model) -> String {
    format!(
        "trained on {} pixel descriptors ({}), {}, TW {}",
        pair.reference,
        m.inputs.as_arg(),
        if pair.positions_variant {
            "winter's own GPS log (row-aligned) as query positions"
        } else {
            "summer's time-aligned GPS as both seasons' positions"
        },
        s.tw
    )
}

fn classical(tw: usize) -> Vec<Classical> {
    let c = |label, args, on, description: String, in_sweeps, on_resampled| Classical {
        label,
        args,
        on,
        description,
        in_sweeps,
        on_resampled,
        reads_positions: false,
    };
    use MatchOn::{Descriptors, Images};
    vec![
        c("Pairwise", MatchArgs::Pairwise { metric: Distance::Cosine }, Descriptors, "cosine similarity of pixel descriptors".into(), true, None),
        c(
            "SeqSLAM-SAD-pixels",
            MatchArgs::SeqSlam { difference: None, resize: None, ds: Some(tw) },
            Images,
            format!("OpenSeqSLAM on its pixel front-end (64×32 grey, 8×8 patch normalisation, SAD), ds {tw}"),
            true,
            // SAD on the pixel descriptors: the resampled query has no image folder.
            Some(MatchArgs::SeqSlam { difference: Some(Distance::Sad), resize: None, ds: Some(tw) }),
        ),
        c("DD", MatchArgs::Delta { l: 16 }, Descriptors, "Delta Descriptors on pixel descriptors, L 16".into(), true, None),
        c("HMM-SAD-pixels", MatchArgs::Hmm { difference: None, length: tw }, Images, format!("HMM/Viterbi on the SAD pixel difference matrix, length {tw}"), false, None),
    ]
    .into_iter()
    .chain(super::family::fusion_methods("the pixel descriptors"))
    .collect()
}

/// The variant pair's id: the query gets winter's own GPS log.
pub(crate) const OWN_GPS_PAIR: &str = "nordland-summer-winter-own-gps";

fn plan(p: &mut Planner, root: &Path) -> Result<Vec<Skipped>> {
    let s = p.s;
    let nl = spl_data::nordland::NAME_64X32;
    // The paper's protocol (`synchronised`), and the variant: winter's own
    // log, row-aligned (DeepSeqSLAM's code).
    let synced = synchronised(spl_data::nordland::FrameSet::Fps01Mirror);
    let own = spl_data::LoadOptions::default();
    let (summer, winter) = (load(nl, "summer", &synced)?, load(nl, "winter", &synced)?);
    let winter_own = load(nl, "winter", &own)?;
    let positions_line = synchronised_line(&summer, "winter");
    // GPS in local metres (one transverse-Mercator projection for every
    // log), so position noise and drift have units; spl-train standardises
    // them per axis on summer (SPEC §2).
    let all: Vec<&spl_data::Positions> = [&summer, &winter, &winter_own]
        .iter()
        .filter_map(|t| t.positions.as_ref())
        .collect();
    let proj =
        spl_data::LocalProjection::fit(&all).context("Nordland positions are not GPS degrees")?;
    let su = prepare(p.cache, nl, "summer", summer, Some(&proj))?;
    let wi = prepare(p.cache, nl, "winter", winter, Some(&proj))?;
    let wo = prepare(p.cache, nl, "winter-own-gps", winter_own, Some(&proj))?;
    let n = thousands(su.images.len());
    p.plan.data.push(format!(
        "Nordland 64×32 summer/winter: {} ({n} frames each, every 10th frame of the 1-fps extraction), projected to local metres (transverse Mercator centred at {:.4}°N {:.4}°E), standardised per axis on summer by spl-train",
        root.display(),
        proj.lat0,
        proj.lon0
    ));
    p.plan.data.push(positions_line);
    p.plan
        .data
        .push(gps_disagreement(&su.xy, &wo.xy, ("summer", "winter")));
    let f = Family {
        tag: "nordland".into(),
        dataset: PaperDataset::Nordland,
        traversals: vec![
            ("summer".into(), su),
            ("winter".into(), wi),
            ("winter-own-gps".into(), wo),
        ],
        references: vec!["summer".into()],
        pairs: vec![
            PairSpec {
                id: "nordland-summer-winter".into(),
                reference: "summer".into(),
                query: "winter".into(),
                title: format!("Nordland 0.1 fps summer→winter (64×32 mirror, {n} frames)"),
                tables: vec![PaperTable::III],
                hook: Some(extras),
                positions_variant: false,
            },
            PairSpec {
                id: OWN_GPS_PAIR.into(),
                reference: "summer".into(),
                query: "winter-own-gps".into(),
                title: format!(
                    "Nordland summer→winter, the query given winter's own GPS log (row-aligned; 64×32 mirror, {n} frames)"
                ),
                tables: Vec::new(),
                hook: None,
                positions_variant: true,
            },
        ],
        source: Source::Pixels {
            line: FRONT_END.into(),
        },
        models: vec![
            family::SPL,
            family::BL,
            family::SPL_DESCRIPTORS,
            family::SPL_POSITIONS,
        ],
        describe,
        classical: classical(s.tw),
        extra: Vec::new(),
        epochs: s.nordland_epochs,
        schedule: s.nordland_schedule,
        truth: family::Truth::Frames,
        training: format!(
            "{}, plateau on top-1, TW {}, GPS standardised {}, seed 0{}",
            s.nordland_schedule
                .describe(&format!("{} epochs", s.nordland_epochs)),
            s.tw,
            s.nordland_schedule.weight(),
            if s.nordland_schedule.differs_from_paper() {
                " (not the paper's full batch, lr 1e-3 and × 500, with which 20 epochs leave every model near chance: docs/results/nordland-training.md)"
            } else {
                ""
            }
        ),
        costs: Costs {
            learned: [3.0, 10.0, 18.0],
            localize: 20.0,
            classical: 30.0,
            evaluate: 2.0,
            per_200_frames: false,
        },
    };
    family::plan(p, &f)?;
    Ok(Vec::new())
}

/// The sweeps and the Table VI timing.
fn extras(p: &mut Planner, c: &Pairing) -> Result<()> {
    if p.s.sweeps {
        plan_sweeps(p, c)?;
    }
    if p.s.timing {
        timing(p, c)?;
    }
    Ok(())
}

/// The query-perturbation sweeps on the real GPS: the learned models but BL
/// against the classical methods.
fn plan_sweeps(p: &mut Planner, c: &Pairing) -> Result<()> {
    let r = &c.pair.reference;
    let learned = c
        .methods
        .iter()
        .filter_map(|m| match m.kind {
            MethodKind::Learned { arch, .. } if arch != Arch::DeepSeqSlam => {
                Some(sweeps::Learned {
                    label: m.label.clone(),
                    train: c.models[&(r.clone(), m.label.clone())].clone(),
                    description: m.description.clone(),
                    kind: m.kind,
                })
            }
            _ => None,
        })
        .collect();
    // Noise in metres around the synchronised positions (GPS-like: 5 m is
    // a good receiver, 500 m a lost one); fewer drift and speed levels than
    // on Gardens Point: each Nordland localisation scores 3,576 × 3,567
    // places.
    let mut kinds = sweep::kinds(
        NoiseUnit::Native,
        vec![0.0, 5.0, 20.0, 100.0, 500.0],
        vec![0.0, 0.5, 2.0],
        vec![0.5, 1.0, 2.0],
    );
    kinds.push(super::relocalisation::kind(vec![1.0, 4.0]));
    sweeps::plan_for(
        p,
        c,
        "Nordland 0.1 fps summer→winter".into(),
        learned,
        kinds,
    )
}

/// Table VI on this pair: SPL, SeqSLAM on the image folders, Delta
/// Descriptors and the fusion filter, each alone with every core.
fn timing(p: &mut Planner, c: &Pairing) -> Result<()> {
    let Some(model) = c.models.get(&(c.pair.reference.clone(), "SPL".into())) else {
        return Ok(());
    };
    let ((rd, rin), (qd, qin)) = (c.reference, c.query);
    let frames = rin.images.len();
    let inputs = json!({"model": model.key, "descriptors": [rd.key, qd.key],
        "images": [rin.images_sha, qin.images_sha]});
    let timing = TimingInputs {
        model: model.path("run"),
        query_descriptors: qd.file.clone(),
        query_positions: qin.positions_file("Table VI timing")?.path.clone(),
        reference_positions: rin
            .positions_file("Table VI timing")
            .ok()
            .map(|p| p.path.clone()),
        reference_descriptors: rd.file.clone(),
        reference_images: rin.image_folder("Table VI timing")?.clone(),
        query_images: qin.image_folder("Table VI timing")?.clone(),
        frames,
        data: format!(
            "Nordland 64×32 summer→winter, {} frames (real)",
            thousands(frames)
        ),
    };
    let st = p.timing(&format!("timing-nordland-{frames}"), timing, inputs);
    use crate::timing::TimedMethod;
    let labels = vec![
        (TimedMethod::Spl, "SPL".to_string()),
        (TimedMethod::SeqSlam, "SeqSLAM-SAD-pixels".to_string()),
        (TimedMethod::Dd, "DD".to_string()),
        (TimedMethod::Fusion, "Fusion".to_string()),
    ];
    p.plan.timing.push(TimingRun {
        stage: st,
        experiment: Some((c.pair.id.clone(), labels)),
    });
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn thousands_groups_digits() {
        assert_eq!(super::thousands(3576), "3,576");
        assert_eq!(super::thousands(35768), "35,768");
        assert_eq!(super::thousands(200), "200");
        assert_eq!(super::thousands(1_000_000), "1,000,000");
    }
}
