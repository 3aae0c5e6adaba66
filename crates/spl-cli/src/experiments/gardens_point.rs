//! Gardens Point Walking (offline mirror): day_left, day_right and
//! night_right on the CNN front-end, models trained on day_left and
//! day_right, D-L→N-R, D-R→D-L and D-R→N-R; on D-L→N-R the paper's
//! AUC-against-TW figure and the query-perturbation sweeps.

use super::dataset::DatasetPlan;
use super::family::{self, ExtraModel, Family, PairSpec, Pairing, MODELS};
use super::sweeps;
use crate::graph::{MethodKind, MethodRef};
use crate::inputs::{load, prepare};
use crate::plan::{PaperDataset, PaperTable, Skipped};
use crate::planner::Planner;
use crate::sweep;
use crate::tools::{Arch, Augment, EvalArgs, LearnedInputs, NoiseUnit, TrainArgs};
use anyhow::Result;
use std::path::Path;

/// The dataset's entry in [`super::DATASETS`].
pub(crate) fn dataset() -> DatasetPlan {
    DatasetPlan {
        what: "Gardens Point (Tables III–V)",
        dataset: spl_data::Dataset::GardensPoint,
        how: "Gardens Point is needed (`make data-gardens_point`)",
        required: true,
        left_out: |s| (!s.gardens_point).then_some("--skip-gardens-point"),
        incomplete: |_| None,
        plan,
    }
}

/// The robustness-trained SPL models (issue 7), trained on day_left for the
/// sweeps: label and the robustness options.
fn robust() -> [(&'static str, Augment); 2] {
    [
        (
            "SPL-noise-aug",
            Augment::Noise {
                sigma: 2.0,
                unit: NoiseUnit::Steps,
            },
        ),
        ("SPL-speed-aug", Augment::Speed { min: 0.5, max: 2.0 }),
    ]
}

fn plan(p: &mut Planner, root: &Path) -> Result<Vec<Skipped>> {
    let s = p.s;
    p.weights()?;
    let gp = spl_data::gardens_point::NAME;
    p.plan.data.push(format!(
        "Gardens Point Walking: {} (day_left, day_right, night_right; 200 frames each; synthetic positions `positions_synthetic.csv`, the same for all three, as the paper's protocol)",
        root.display()
    ));
    let opts = spl_data::LoadOptions::default();
    let mut traversals = Vec::new();
    for t in ["day_left", "day_right", "night_right"] {
        traversals.push((
            t.to_string(),
            prepare(p.cache, gp, t, load(gp, t, &opts)?, None)?,
        ));
    }
    let extra = if s.sweeps {
        robust()
            .into_iter()
            .map(|(label, aug)| ExtraModel {
                reference: "day_left".into(),
                label: label.to_string(),
                args: TrainArgs {
                    arch: None,
                    inputs: None,
                    augment: vec![aug],
                    ..TrainArgs::model(Arch::Spl, LearnedInputs::Both, s.tw, s.gp_epochs)
                },
                cost: 2.0 * s.gp_epochs as f64,
            })
            .collect()
    } else {
        Vec::new()
    };
    let both = vec![PaperTable::III, PaperTable::IV];
    let pair = |id: &str, r: &str, q: &str, title: &str, tables: Vec<PaperTable>, hook| PairSpec {
        id: id.into(),
        reference: r.into(),
        query: q.into(),
        title: title.into(),
        tables,
        hook,
        positions_variant: false,
    };
    let f = Family {
        extra,
        epochs: s.gp_epochs,
        training: format!(
            "{} epochs, full batch (all windows), Adam lr 1e-3, plateau on top-1, TW {}, positions standardised × 500, seed 0",
            s.gp_epochs, s.tw
        ),
        ..Family::cnn(
            "gp",
            PaperDataset::GardensPoint,
            traversals,
            vec!["day_left".into(), "day_right".into()],
            vec![
                pair("gp-dl-nr", "day_left", "night_right", "Gardens Point D-L→N-R", both.clone(), Some(extras)),
                pair("gp-dr-dl", "day_right", "day_left", "Gardens Point D-R→D-L", both, None),
                pair("gp-dr-nr", "day_right", "night_right", "Gardens Point D-R→N-R", vec![PaperTable::IV], None),
            ],
            s,
        )
    };
    family::plan(p, &f)?;
    Ok(Vec::new())
}

/// On D-L→N-R: the TW figure and the query-perturbation sweeps.
fn extras(p: &mut Planner, c: &Pairing) -> Result<()> {
    if !p.s.tw_sweep.is_empty() {
        tw_figure(p, c);
    }
    if p.s.sweeps {
        plan_sweeps(p, c)?;
    }
    Ok(())
}

/// The paper's AUC-against-TW figure: SPL and SPL on descriptors alone,
/// trained on the pair's reference at each TW, localising its query.
fn tw_figure(p: &mut Planner, c: &Pairing) {
    let s = p.s;
    let (id, r) = (c.pair.id.as_str(), c.pair.reference.as_str());
    let ((rd, rin), (qd, qin)) = (c.reference, c.query);
    for &tw in &s.tw_sweep {
        for (label, inputs) in [
            ("SPL", LearnedInputs::Both),
            ("SPL-descriptors-only", LearnedInputs::Descriptors),
        ] {
            let targs = TrainArgs {
                arch: None,
                ..TrainArgs::model(Arch::Spl, inputs, tw, s.gp_epochs)
            };
            let tag = format!("{}-tw{tw}", label.to_lowercase());
            let cost = s.gp_epochs as f64 * tw as f64 / 10.0;
            let (rp, qp) = (rin.positions_input(), qin.positions_input());
            let tst = p.train(&format!("train-gp-{r}-{tag}"), rd, rp.as_ref(), targs, cost);
            let lst = p.localize(&format!("localize-{id}-{tag}"), &tst, qd, qp.as_ref(), 1.0);
            let method = MethodRef {
                label: label.to_string(),
                dir: lst.dir.clone(),
                description: String::new(),
                kind: MethodKind::Learned {
                    arch: Arch::Spl,
                    inputs,
                    augmented: false,
                },
            };
            let eargs = EvalArgs {
                images: None,
                tw,
                ..c.eval.clone()
            };
            let est = p.evaluate(&format!("eval-{id}-{tag}"), &[method], eargs, 0.5);
            p.plan.tw_points.push((label.to_string(), tw, est));
        }
    }
}

/// The query-perturbation sweeps: the learned models (with the
/// robustness-trained ones) against the classical methods.
fn plan_sweeps(p: &mut Planner, c: &Pairing) -> Result<()> {
    let s = p.s;
    let r = c.pair.reference.as_str();
    let model = |label: &str| c.models[&(r.to_string(), label.to_string())].clone();
    let mut learned: Vec<sweeps::Learned> = MODELS
        .iter()
        .map(|m| sweeps::Learned {
            label: m.label.to_string(),
            train: model(m.label),
            description: format!("trained on {r} ({}), TW {}", m.inputs.as_arg(), s.tw),
            kind: m.kind(),
        })
        .collect();
    for (label, aug) in robust() {
        learned.push(sweeps::Learned {
            label: label.to_string(),
            train: model(label),
            description: format!(
                "SPL trained on {r} with `{}` (robustness option), TW {}",
                aug.to_args().join(" "),
                s.tw
            ),
            kind: MethodKind::Learned {
                arch: Arch::Spl,
                inputs: LearnedInputs::Both,
                augmented: true,
            },
        });
    }
    let mut kinds = sweep::kinds(
        NoiseUnit::Steps,
        vec![0.0, 1.0, 2.0, 5.0, 10.0, 20.0],
        sweep::DRIFT_LEVELS.to_vec(),
        sweep::SPEED_LEVELS.to_vec(),
    );
    kinds.push(super::relocalisation::kind(vec![1.0, 2.0, 4.0, 8.0]));
    sweeps::plan_for(p, c, c.pair.title.clone(), learned, kinds)
}
