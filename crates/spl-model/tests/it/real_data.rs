//! Training on real route data: Gardens Point Walking from the offline mirror.
//!
//! Stand-in descriptors until the NetVLAD front-end's are available: each
//! image is converted to grey, resized to 32×16 and patch-normalised over
//! 8×8 patches (OpenSeqSLAM's front-end, SPEC §4, as floats; 512-d), then
//! L2-normalised by the model's preprocessing. Reference day_right, query
//! day_left (the paper's D-R→D-L), the shared synthetic positions, TW 10, 200
//! epochs (the paper's setting for ~200 frames), 64 hidden units instead of
//! 512 to keep the test short. The evaluation is SPEC §5's (best match per
//! query, exact PR curve over the scores starting at (0, 1), trapezoid AUC,
//! recall at 100 % precision) on query frames 9…199, all methods on that set.

use ndarray::{Array2, ArrayView2};
use spl_model::localize::score_traversal;
use spl_model::optim::{AdamParams, PlateauParams};
use spl_model::{
    Arch, Config, Engine, Inputs, PositionMode, PositionTransform, Preprocess, ScoreKind,
    TrainParams, Trainer,
};
use std::path::Path;
use tch::Device;

const W: u32 = 32;
const H: u32 = 16;
/// Hidden units (the paper's 512 would make this test minutes long).
const HIDDEN: usize = 64;
const TW: usize = 10;

fn mirror() -> std::path::PathBuf {
    spl_core::data_mirror().expect(
        "the offline data mirror is missing: set SPL_DATA_MIRROR to the folder holding gardens_point/ \
         (or place it at ../shared/data beside the repository)",
    )
}

/// Grey 64×32, 8×8 patch-normalised pixels, one row per image.
fn pixel_descriptors(dir: &Path, n: usize) -> Array2<f32> {
    let mut out = Array2::<f32>::zeros((n, (W * H) as usize));
    for i in 0..n {
        let p = dir.join(format!("Image{i:03}.jpg"));
        let img = image::open(&p)
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
            .to_luma8();
        let small = image::imageops::resize(&img, W, H, image::imageops::FilterType::Triangle);
        for py in (0..H).step_by(8) {
            for px in (0..W).step_by(8) {
                let vals: Vec<f32> = (0..64)
                    .map(|k| small.get_pixel(px + k % 8, py + k / 8)[0] as f32)
                    .collect();
                let m = vals.iter().sum::<f32>() / 64.0;
                let s = (vals.iter().map(|v| (v - m).powi(2)).sum::<f32>() / 63.0).sqrt();
                for k in 0..64u32 {
                    let (x, y) = (px + k % 8, py + k / 8);
                    let v = if s > 0.0 {
                        (vals[k as usize] - m) / s
                    } else {
                        0.0
                    };
                    out[[i, (y * W + x) as usize]] = v;
                }
            }
        }
    }
    out
}

/// SPEC §5 on best matches `(reference, score)` of queries `first..`.
/// Returns (AUC, recall at 100 % precision).
fn evaluate(best: &[(usize, usize, f32)], tol: usize) -> (f64, f64) {
    let mut v: Vec<(f32, bool)> = best
        .iter()
        .map(|&(q, r, s)| (s, q.abs_diff(r) <= tol))
        .collect();
    v.sort_by(|a, b| b.0.total_cmp(&a.0));
    let total = v.len() as f64;
    let (mut tp, mut fp) = (0.0, 0.0);
    let mut curve = vec![(0.0, 1.0)];
    let mut i = 0;
    while i < v.len() {
        let s = v[i].0;
        while i < v.len() && v[i].0 == s {
            if v[i].1 {
                tp += 1.0
            } else {
                fp += 1.0
            }
            i += 1;
        }
        curve.push((tp / total, tp / (tp + fp)));
    }
    let auc = curve
        .windows(2)
        .map(|w| (w[1].0 - w[0].0) * (w[1].1 + w[0].1) / 2.0)
        .sum();
    let r100 = curve
        .iter()
        .filter(|c| c.1 >= 1.0)
        .map(|c| c.0)
        .fold(0.0, f64::max);
    (auc, r100)
}

fn best_of(scores: ArrayView2<f32>) -> Vec<(usize, usize, f32)> {
    let m = spl_core::ScoreMatrix::new(scores.to_owned()).best_matches();
    m.best
        .iter()
        .enumerate()
        .filter_map(|(q, b)| b.map(|b| (q, b.reference, b.score)))
        .collect()
}

fn run(
    name: &str,
    arch: Arch,
    inputs: Inputs,
    r: ArrayView2<f32>,
    q: ArrayView2<f32>,
    pos: ArrayView2<f32>,
) -> [(f64, f64); 3] {
    let mode = if inputs.positions() {
        PositionMode::Standardize
    } else {
        PositionMode::None
    };
    let pre = Preprocess {
        l2_normalize: true,
        positions: PositionTransform::fit(mode, 500.0, Some(pos)).unwrap(),
    };
    let cfg = Config {
        arch,
        inputs,
        descriptor_dim: r.ncols(),
        hidden: HIDDEN,
        n_places: r.nrows() - TW + 1,
    };
    let p = TrainParams {
        tw: TW,
        epochs: 200,
        adam: AdamParams::default(),
        plateau: PlateauParams::default(),
        batch_size: None,
        batch_block: None,
        seed: 0,
        checkpoint_every: 0,
        engine: Engine::Fast,
        augment: Default::default(),
        stop_at_top1: None,
    };
    let rf = pre.frames(&cfg, r, Some(pos), "day_right").unwrap();
    let mut t = Trainer::new(cfg.clone(), p, rf, Device::Cpu).unwrap();
    let mut last = None;
    for _ in 0..200 {
        last = Some(t.epoch());
    }
    let qf = pre.frames(&cfg, q, Some(pos), "day_left").unwrap();
    let s = score_traversal(&t.model, &qf, TW, ScoreKind::Softmax, 1024).unwrap();
    let best = best_of(s.view());
    assert_eq!(best.len(), q.nrows() - TW + 1);
    let res = [2, 10, 50].map(|tol| evaluate(&best, tol));
    let l = last.unwrap();
    eprintln!(
        "{name:<22} train top-1 {:.3}  AUC@2/10/50 {:.3}/{:.3}/{:.3}  R@100P@2/10/50 {:.3}/{:.3}/{:.3}",
        l.top1, res[0].0, res[1].0, res[2].0, res[0].1, res[1].1, res[2].1
    );
    res
}

#[test]
fn gardens_point_day_right_to_day_left_all_variants() {
    super::init();
    let gp = mirror().join("gardens_point");
    let r = pixel_descriptors(&gp.join("day_right"), 200);
    let q = pixel_descriptors(&gp.join("day_left"), 200);
    let pos = spl_core::positions::read_f32(&gp.join("positions_synthetic.csv")).unwrap();
    assert_eq!(pos.nrows(), 200);

    // Single-frame cosine matching on the same descriptors and query set, for context.
    let rn = spl_core::l2_normalize_rows(r.view());
    let qn = spl_core::l2_normalize_rows(q.view());
    let mut cos = rn.dot(&qn.t());
    for j in 0..TW - 1 {
        cos.column_mut(j).fill(f32::NAN);
    }
    let pw = best_of(cos.view());
    let pr = [2, 10, 50].map(|tol| evaluate(&pw, tol));
    eprintln!(
        "{:<22} AUC@2/10/50 {:.3}/{:.3}/{:.3}",
        "pairwise cosine", pr[0].0, pr[1].0, pr[2].0
    );

    let spl = run(
        "SPL (desc + pos)",
        Arch::Spl,
        Inputs::Both,
        r.view(),
        q.view(),
        pos.view(),
    );
    let bl = run(
        "DeepSeqSLAM (desc+pos)",
        Arch::Deepseqslam,
        Inputs::Both,
        r.view(),
        q.view(),
        pos.view(),
    );
    let spl_d = run(
        "SPL descriptors only",
        Arch::Spl,
        Inputs::Descriptors,
        r.view(),
        q.view(),
        pos.view(),
    );
    let spl_p = run(
        "SPL positions only",
        Arch::Spl,
        Inputs::Positions,
        r.view(),
        q.view(),
        pos.view(),
    );
    // Chance level for a best match within ±tol of 191 places is about
    // (2·tol+1)/191: 0.03 / 0.11 / ~0.45 (edges) at tolerances 2 / 10 / 50.
    // Positions are shared by both traversals (the paper's protocol), so
    // every model that sees them must localise almost perfectly.
    for (name, r) in [
        ("SPL", spl),
        ("DeepSeqSLAM", bl),
        ("SPL positions only", spl_p),
    ] {
        assert!(
            r[0].0 >= 0.6 && r[1].0 >= 0.9 && r[2].0 >= 0.95,
            "{name}: AUC {r:?}"
        );
        assert!(
            r[2].1 >= 0.9,
            "{name}: recall at 100 % precision (tolerance 50) {}",
            r[2].1
        );
    }
    // Descriptors alone (weak pixel descriptors, day right → day left) must
    // still be clearly above chance at tolerances 2 and 10.
    assert!(
        spl_d[0].0 >= 0.08 && spl_d[1].0 >= 0.18,
        "SPL descriptors only: AUC {spl_d:?}"
    );
    assert!(
        pr[1].0 > 0.11,
        "pairwise cosine at chance: descriptors broken? {pr:?}"
    );
}
