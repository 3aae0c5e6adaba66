//! Small experiments, settings and evaluations for the sections' tests.

use crate::graph::{MethodKind, MethodRef};
use crate::plan::{Experiment, FrontEnd, PaperDataset};
use crate::settings::Settings;
use crate::stage::StageCache;
use crate::sweep::Sweep;
use crate::tools::{Arch, GroundTruth, LearnedInputs};
use ndarray::Array2;
use spl_eval::{MethodInput, Report};

/// An experiment of `dataset` with no methods, its evaluation stage under a
/// cache that does not exist.
pub(super) fn experiment(id: &str, dataset: PaperDataset, metres: Option<f64>) -> Experiment {
    let ws = StageCache::new("/nonexistent".into(), "/nonexistent/cache".into());
    Experiment {
        id: id.into(),
        dataset,
        reference: "reference".into(),
        query: "query".into(),
        title: id.into(),
        methods: Vec::new(),
        eval: ws.stage("eval", serde_json::json!({ "id": id })),
        front_end: FrontEnd {
            line: "VGG16-NetVLAD".into(),
            cnn: true,
        },
        training: String::new(),
        ground_truth: match metres {
            Some(metres) => {
                GroundTruth::by_position(metres, "reference.csv".into(), "query.csv".into())
            }
            None => GroundTruth::frames(2),
        },
        tables: Vec::new(),
    }
}

/// A Gardens Point experiment with SPL, BL, the two ablations and Pairwise.
pub(super) fn experiment_with_methods() -> Experiment {
    let mut e = experiment("gp-dl-nr", PaperDataset::GardensPoint, None);
    let learned = |label: &str, arch, inputs| MethodRef {
        label: label.into(),
        dir: format!("/nonexistent/{label}").into(),
        description: String::new(),
        kind: MethodKind::Learned {
            arch,
            inputs,
            augmented: false,
        },
    };
    e.methods = vec![
        learned("SPL", Arch::Spl, LearnedInputs::Both),
        learned("BL-DeepSeqSLAM", Arch::DeepSeqSlam, LearnedInputs::Both),
        learned(
            "SPL-descriptors-only",
            Arch::Spl,
            LearnedInputs::Descriptors,
        ),
        learned("SPL-positions-only", Arch::Spl, LearnedInputs::Positions),
        MethodRef {
            label: "Pairwise".into(),
            dir: "/nonexistent/pairwise".into(),
            description: String::new(),
            kind: MethodKind::Classical(crate::tools::Matcher::Pairwise),
        },
    ];
    e
}

/// A sweep with no levels whose learned models are `learned`.
pub(super) fn sweep(learned: &[(&str, MethodKind)]) -> Sweep {
    Sweep {
        id: "x".into(),
        title: "X".into(),
        kind: crate::sweep::kinds(
            crate::tools::NoiseUnit::Steps,
            vec![0.0],
            vec![0.0],
            vec![1.0],
        )
        .remove(0),
        points: Vec::new(),
        classical: Vec::new(),
        learned: learned.iter().map(|(l, k)| (l.to_string(), *k)).collect(),
        fusion: Vec::new(),
    }
}

/// Settings of a one-epoch run at TW 10, ±2 frames.
pub(super) fn settings() -> Settings {
    Settings::example()
}

/// An evaluation of up to three methods on 10 reference and 10 query
/// places 10 m apart, correct within 20 m: the first always right, the
/// second one place (10 m) off, the third at least 30 m off.
pub(super) fn report(labels: &[&str]) -> Report {
    let pos = Array2::from_shape_fn((10, 2), |(i, c)| if c == 0 { 10.0 * i as f64 } else { 0.0 });
    let gt = spl_eval::GroundTruth::positions(
        pos.clone(),
        pos,
        20.0,
        spl_eval::Coordinates::PlanarMetres,
    )
    .unwrap();
    let methods: Vec<MethodInput> =
        labels
            .iter()
            .enumerate()
            .map(|(k, l)| {
                // Right; one place (10 m) back; three or more places on (≥ 30 m).
                let best = |q: usize| [q, q.saturating_sub(1), (q + 3) % 10][k];
                let s = Array2::from_shape_fn((10, 10), |(r, q)| {
                    if r == best(q) {
                        1.0 + q as f32
                    } else {
                        0.0
                    }
                });
                MethodInput::new(l, Some(spl_core::ScoreMatrix::new(s)), None).unwrap()
            })
            .collect();
    let settings = spl_eval::EvalSettings::paper(&gt);
    let evaluation =
        spl_eval::evaluate(&methods, &gt, &spl_eval::QuerySelection::All, &settings).unwrap();
    Report {
        provenance: spl_eval::Provenance::new(Vec::new(), Vec::new(), Default::default()),
        evaluation,
    }
}

/// The methods of `make reproduce`'s report, in its order (the sweeps add
/// the two augmented SPLs).
pub(super) const REPORT_METHODS: [&str; 18] = [
    "SPL",
    "BL-DeepSeqSLAM",
    "SPL-descriptors-only",
    "SPL-positions-only",
    "SPL-noise-aug",
    "SPL-speed-aug",
    "Fusion",
    "Pairwise",
    "SeqSLAM-cosine",
    "SeqSLAM-SAD-pixels",
    "DD",
    "HMM",
    "ABLE",
    "OPR",
    "ISM",
    "MCN",
    "VPR",
    "Fusion-descriptors-only",
];

/// An evaluation of `labels` on 60 aligned places, ±2 frames, at a
/// perturbation's `level`: method k is wrong (30 places off) on the
/// queries q with (7q + 13k) mod 60 below its share; a learned model's
/// share grows with the level, the others' does not (they read no
/// positions), so their AUC is the same at every level.
pub(super) fn report_at_level(labels: &[&str], level: usize) -> Report {
    let n = 60;
    let gt = spl_eval::GroundTruth::frames(n, n, 2, spl_eval::QueryToReference::Identity).unwrap();
    let methods: Vec<MethodInput> = labels
        .iter()
        .enumerate()
        .map(|(k, l)| {
            let learned = l.starts_with("SPL") || l.starts_with("BL") || *l == "Fusion";
            let share = if learned {
                (level * 6 + k).min(n - 1)
            } else {
                (3 * k) % n
            };
            let best = |q: usize| {
                if (7 * q + 13 * k) % n < share {
                    (q + 30) % n
                } else {
                    q
                }
            };
            let s = Array2::from_shape_fn((n, n), |(r, q)| {
                if r == best(q) {
                    1.0 + ((q * 17 + k) % n) as f32
                } else {
                    0.0
                }
            });
            MethodInput::new(l, Some(spl_core::ScoreMatrix::new(s)), None).unwrap()
        })
        .collect();
    let settings = spl_eval::EvalSettings::paper(&gt);
    let evaluation =
        spl_eval::evaluate(&methods, &gt, &spl_eval::QuerySelection::All, &settings).unwrap();
    let mut provenance = spl_eval::Provenance::new(Vec::new(), Vec::new(), Default::default());
    let e = &mut provenance.experiment;
    e.dataset = Some("gardens_point".into());
    e.reference = Some("day_left".into());
    e.query = Some("night_right".into());
    e.tw = Some(10);
    e.weights = Some(
        "offline-imagenet-vgg16-netvlad8-gp-dayright (sha256 1393ea963746…), NOT the paper's"
            .into(),
    );
    Report {
        provenance,
        evaluation,
    }
}
