//! Issue 3, "What must be shown": SPL, the DeepSeqSLAM baseline and both
//! ablations, trained on Gardens Point day_right and localising day_left
//! (the paper's D-R→D-L), end to end from the images.
//!
//! - Descriptors: every one of the 200 frames of day_right and day_left
//!   through the encoder's library API (`extract::extract`), the offline
//!   default weights (`make weights`; NOT the paper's weights, see
//!   `models/README.md`), 224×224 exact resize, fp32, on the CPU.
//! - Positions: the shared synthetic positions (`positions_synthetic.csv`,
//!   one file for every traversal, SPEC §6); a query gets the reference's own
//!   positions, as in the paper's protocol.
//! - Training: TW 10, 512 hidden units, Adam lr 1e-3, full batch,
//!   reduce-on-plateau on top-1 (the paper's settings, SPEC §2), seed 0,
//!   positions standardised × 500, descriptors L2-normalised; but 30 epochs
//!   instead of the paper's 200 (`make reproduce`: 50). 30 is the fewest at
//!   which training top-1 is ≈ 1 for SPL (0.98–1.00 over seeds 0/1/2) and
//!   positions-only SPL (0.90–0.97 over the same seeds; it hovers there up to
//!   50 epochs). The baseline's top-1 is still 0.71 at 30 (0.96 at 50, ≈ 1
//!   from ~65), although its localisation is already at AUC ≥ 0.99: every
//!   model gets the same epochs, so it is compared as trained.
//! - Evaluation: SPEC §5 through `spl_eval::evaluate` (query j ↔ reference
//!   j; single best match per query; exact PR curve; trapezoid AUC at
//!   tolerances 2/10/50 frames; recall at 100 % precision at tolerance 2) on
//!   the common query set: frames 9…199, the 191 queries every method scores.
//!
//! Thresholds come from the problem, not from one run. Chance is measured in
//! the test: the mean AUC of 200 seeded uniformly random score matrices with
//! the learned models' layout (191 places, frames 9…199). With one best
//! match per query, recall tops out at the fraction `a_t` of correct best
//! matches, so random scores give a flat PR curve at precision ≈ `a_t` up to
//! recall ≈ `a_t`: AUC ≈ `a_t²` (0.001 / 0.014 / 0.21 at tolerances
//! 2/10/50), not `a_t` ≈ (2t+1)/191. Single-frame cosine matching on the same
//! descriptors is the cheap reference. Writing `c_t` for chance:
//!
//! - models that see positions: AUC ≥ 0.9 at every tolerance and recall at
//!   100 % precision ≥ 0.5 at tolerance 2 (positions alone give ~1.0 under
//!   this protocol, SPEC §9); a model with chance scores would need ~95
//!   correct matches in a row at the top of its ranking for the second;
//! - descriptors-only SPL: at least a third of the way from chance to
//!   perfect (`AUC ≥ c_t + (1 − c_t)/3`) and at least half of what cosine
//!   matching gives, at every tolerance;
//! - controls, which must fall to near chance (`AUC ≤ c_t + (1 − c_t)/5`) at
//!   every tolerance: each model that sees positions, given the query
//!   positions reversed in time (shows that positions carry its
//!   localisation), and descriptors-only SPL given the query descriptors in
//!   a shuffled order (shows that it uses the sequence of real images).
//!
//! Measured over seeds 0/1/2 (30 epochs): models with positions AUC ≥ 0.99
//! at every tolerance and recall at 100 % precision ≥ 0.99; descriptors-only
//! 0.57–0.64 / 0.72–0.78 / 0.87–0.89 against bars of 0.33 / 0.36 / 0.48; the
//! controls at most 0.01 / 0.06 / 0.27 against 0.20 / 0.21 / 0.37. The
//! numbers do not change between one and two libtorch threads. The test
//! takes ~4.5 minutes on the shared 2-core machine; run it with
//! `--nocapture` to see the table (`docs/results/gp-netvlad-spl.md` records
//! one run).

use ndarray::{Array2, ArrayView2, Axis};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use spl_core::ScoreMatrix;
use spl_encoder::extract::{self, ExtractOptions};
use spl_encoder::weights::{self, Loaded};
use spl_eval::{
    evaluate, Convention, EvalSettings, Evaluation, GroundTruth, MethodInput, MethodResult,
    QuerySelection, QueryToReference, Tolerance,
};
use spl_model::localize::score_traversal;
use spl_model::optim::{AdamParams, PlateauParams};
use spl_model::{
    Arch, Config, Engine, Inputs, PositionMode, PositionTransform, Preprocess, ScoreKind,
    TrainParams, Trainer,
};
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::Device;

const TW: usize = 10;
const EPOCHS: u64 = 30;
const HIDDEN: usize = 512;
const SEED: u64 = 0;
/// The paper's position weight (SPEC §2).
const POSITION_WEIGHT: f64 = 500.0;
const TOLERANCES: [usize; 3] = [2, 10, 50];
/// Random score matrices averaged for the chance level.
const RANDOM_DRAWS: usize = 200;

mod common;
use common::{default_weights, gardens_point};

/// Descriptors of `images` in their order, through the library's extraction.
fn extract_all(loaded: &mut Loaded, images: &[PathBuf], out: &Path) -> (Array2<f32>, f64) {
    let opts = ExtractOptions::default();
    let side = extract::extract(
        loaded,
        images,
        out,
        &opts,
        Device::Cpu,
        serde_json::json!({"by": "tests/gp_spl.rs"}),
        &mut |_, _| {},
    )
    .unwrap();
    assert_eq!(side.rows, images.len());
    assert!(side.skipped.is_empty(), "{:?}", side.skipped);
    assert_eq!(side.images.len(), images.len());
    let d = spl_core::npy::read_f32_2d(out).unwrap();
    assert_eq!(d.shape(), &[images.len(), side.dim as usize]);
    (d, side.timings.seconds_total)
}

/// A trained network with the preprocessing fitted on the reference.
struct Trained {
    trainer: Trainer,
    cfg: Config,
    pre: Preprocess,
    top1: f64,
    seconds: f64,
}

impl Trained {
    fn new(arch: Arch, inputs: Inputs, r: ArrayView2<f32>, pos: ArrayView2<f32>) -> Self {
        let mode = if inputs.positions() {
            PositionMode::Standardize
        } else {
            PositionMode::None
        };
        let pre = Preprocess {
            l2_normalize: true,
            positions: PositionTransform::fit(mode, POSITION_WEIGHT, Some(pos)).unwrap(),
        };
        let cfg = Config {
            arch,
            inputs,
            descriptor_dim: r.ncols(),
            hidden: HIDDEN,
            n_places: r.nrows() - TW + 1,
        };
        let params = TrainParams {
            tw: TW,
            epochs: EPOCHS,
            adam: AdamParams::default(),
            plateau: PlateauParams::default(),
            batch_size: None,
            batch_block: None,
            seed: SEED,
            checkpoint_every: 0,
            engine: Engine::Fast,
            augment: Default::default(),
            stop_at_top1: None,
        };
        let frames = pre.frames(&cfg, r, Some(pos), "day_right").unwrap();
        let t0 = Instant::now();
        let mut trainer = Trainer::new(cfg.clone(), params, frames, Device::Cpu).unwrap();
        let mut log = Vec::new();
        for _ in 0..EPOCHS {
            log.push(trainer.epoch());
        }
        let last = log.last().unwrap();
        assert!(
            last.loss.is_finite() && last.loss < log[0].loss,
            "{arch:?}/{inputs:?}: loss {} → {}",
            log[0].loss,
            last.loss
        );
        Trained {
            trainer,
            cfg,
            pre,
            top1: last.top1,
            seconds: t0.elapsed().as_secs_f64(),
        }
    }

    /// Score matrix `[reference frames × query frames]` of a query traversal.
    fn scores(&self, q: ArrayView2<f32>, pos: ArrayView2<f32>) -> ScoreMatrix {
        let frames = self
            .pre
            .frames(&self.cfg, q, Some(pos), "day_left")
            .unwrap();
        let s =
            score_traversal(&self.trainer.model, &frames, TW, ScoreKind::Softmax, 1024).unwrap();
        ScoreMatrix::new(s)
    }
}

fn settings() -> EvalSettings {
    let tol: Vec<Tolerance> = TOLERANCES.iter().map(|&t| Tolerance::Frames(t)).collect();
    EvalSettings {
        convention: Convention::SPEC,
        recall_ks: vec![1],
        table_tolerances: tol.clone(),
        sweep_tolerances: tol.clone(),
        delta_tolerances: tol,
        jumps: None,
    }
}

/// AUC at each of [`TOLERANCES`].
fn aucs(m: &MethodResult) -> [f64; 3] {
    assert_eq!(m.table.len(), TOLERANCES.len());
    [m.table[0].auc, m.table[1].auc, m.table[2].auc]
}

fn method<'a>(ev: &'a Evaluation, label: &str) -> &'a MethodResult {
    ev.methods.iter().find(|m| m.label == label).unwrap()
}

/// Mean AUC and mean recall@1 of random scores at each tolerance, on `queries`.
fn chance(gt: &GroundTruth, queries: &[usize], n_ref: usize, n_query: usize) -> [(f64, f64); 3] {
    let mut rng = rand::rngs::StdRng::seed_from_u64(SEED);
    let mut sum = [(0.0, 0.0); 3];
    for _ in 0..RANDOM_DRAWS {
        // No place ends before frame TW−1 and no query window either, as for the learned models.
        let s = Array2::from_shape_fn((n_ref, n_query), |(r, q)| {
            if r + 1 < TW || q + 1 < TW {
                f32::NAN
            } else {
                rng.gen::<f32>()
            }
        });
        let m = MethodInput::new("random", Some(ScoreMatrix::new(s)), None).unwrap();
        let ev = evaluate(
            &[m],
            gt,
            &QuerySelection::Explicit(queries.to_vec()),
            &settings(),
        )
        .unwrap();
        let r = &ev.methods[0];
        for (k, acc) in sum.iter_mut().enumerate() {
            acc.0 += r.table[k].auc;
            acc.1 += r.delta[k].1;
        }
    }
    sum.map(|(a, r)| (a / RANDOM_DRAWS as f64, r / RANDOM_DRAWS as f64))
}

#[test]
fn gardens_point_dr_to_dl_spl_baseline_and_ablations() {
    let t_all = Instant::now();
    spl_torch::flush_denormals();
    // One libtorch thread: the same numbers as two, and on the shared 2-core
    // machine two threads competing with other jobs made training ~3× slower.
    tch::set_num_threads(1);
    let gp = gardens_point();
    let reference = spl_data::gardens_point::load(&gp, "day_right").unwrap();
    let query = spl_data::gardens_point::load(&gp, "day_left").unwrap();
    reference.check_aligned(&query).unwrap();
    let pos = reference
        .positions
        .as_ref()
        .expect("Gardens Point has synthetic positions")
        .data
        .mapv(|v| v as f32);
    let n = reference.len();
    assert_eq!((n, query.len()), (200, 200));

    // 1. Descriptors.
    let w = default_weights();
    let mut loaded = weights::load(&w, Device::Cpu).unwrap();
    let weights_id = loaded.manifest.id.clone();
    let paper_weights = loaded.manifest.paper_weights;
    let weights_sha = spl_core::sha256_file(&loaded.weights_path).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (r, t_r) = extract_all(&mut loaded, &reference.images, &dir.path().join("dr.npy"));
    let (q, t_q) = extract_all(&mut loaded, &query.images, &dir.path().join("dl.npy"));
    drop(loaded);
    println!(
        "weights {weights_id} (sha256 {}…, paper weights: {paper_weights}), {} and {} descriptors of {} dimensions (fp32, 224×224) in {:.0} s + {:.0} s",
        &weights_sha[..12],
        r.nrows(),
        q.nrows(),
        r.ncols(),
        t_r,
        t_q
    );

    // 2. Training on day_right.
    let spl = Trained::new(Arch::Spl, Inputs::Both, r.view(), pos.view());
    let bl = Trained::new(Arch::Deepseqslam, Inputs::Both, r.view(), pos.view());
    let spl_d = Trained::new(Arch::Spl, Inputs::Descriptors, r.view(), pos.view());
    let spl_p = Trained::new(Arch::Spl, Inputs::Positions, r.view(), pos.view());

    // 3. Localisation of day_left, the real queries and the controls.
    let reversed = pos.select(Axis(0), &(0..n).rev().collect::<Vec<_>>());
    let mut perm: Vec<usize> = (0..n).collect();
    perm.shuffle(&mut rand::rngs::StdRng::seed_from_u64(SEED));
    let q_shuffled = q.select(Axis(0), &perm);
    let cosine =
        spl_core::l2_normalize_rows(r.view()).dot(&spl_core::l2_normalize_rows(q.view()).t());
    let (p, qv) = (pos.view(), q.view());
    let models: [(&str, &Trained); 4] = [
        ("SPL", &spl),
        ("BL (DeepSeqSLAM)", &bl),
        ("SPL descriptors only", &spl_d),
        ("SPL positions only", &spl_p),
    ];
    let mut runs: Vec<(String, ScoreMatrix)> = models
        .iter()
        .map(|(name, m)| (name.to_string(), m.scores(qv, p)))
        .collect();
    runs.push(("pairwise cosine".into(), ScoreMatrix::new(cosine)));
    for (name, m) in [models[0], models[1], models[3]] {
        runs.push((
            format!("control: {name}, query positions reversed"),
            m.scores(qv, reversed.view()),
        ));
    }
    runs.push((
        "control: SPL descriptors only, query descriptors shuffled".into(),
        spl_d.scores(q_shuffled.view(), p),
    ));
    runs.push((
        "info: SPL, query descriptors shuffled (not asserted)".into(),
        spl.scores(q_shuffled.view(), p),
    ));

    // 4. SPEC §5 evaluation, one common query set.
    let gt = GroundTruth::frames(n, n, TOLERANCES[0], QueryToReference::Identity).unwrap();
    let inputs: Vec<MethodInput> = runs
        .into_iter()
        .map(|(label, s)| MethodInput::new(&label, Some(s), None).unwrap())
        .collect();
    let ev = evaluate(&inputs, &gt, &QuerySelection::Common, &settings()).unwrap();
    assert_eq!(ev.convention, "spec5-exact");
    assert_eq!(ev.queries.indices, (TW - 1..n).collect::<Vec<_>>());
    assert_eq!(ev.queries_with_true_match, n - TW + 1);
    let chance = chance(&gt, &ev.queries.indices, n, n);
    // The fraction of the 191 places within ±t of each query, averaged: what a
    // uniformly random best match gets right.
    let analytic: [f64; 3] = TOLERANCES.map(|t| {
        let places = (TW - 1..n).count() as f64;
        let hits: usize = ev
            .queries
            .indices
            .iter()
            .map(|&j| (TW - 1..n).filter(|&r| r.abs_diff(j) <= t).count())
            .sum();
        hits as f64 / places / ev.queries.len() as f64
    });

    println!(
        "\nGardens Point day_right → day_left, SPEC §5 ({}), {} queries ({}), TW {TW}, {EPOCHS} epochs, {HIDDEN} units, seed {SEED}",
        ev.convention,
        ev.queries.len(),
        ev.queries.ranges()
    );
    println!(
        "{:<60} {:>7} {:>7} {:>7} {:>9} {:>9} {:>8} {:>7}",
        "method", "AUC@2", "AUC@10", "AUC@50", "R@100P@2", "R@1@2", "train", "top-1"
    );
    let trained: Vec<(&str, &Trained)> = models.to_vec();
    for m in &ev.methods {
        let a = aucs(m);
        let train = trained
            .iter()
            .find(|(name, _)| *name == m.label)
            .map(|(_, t)| (format!("{:.0} s", t.seconds), format!("{:.3}", t.top1)))
            .unwrap_or_default();
        println!(
            "{:<60} {:>7.3} {:>7.3} {:>7.3} {:>9.3} {:>9.3} {:>8} {:>7}",
            m.label,
            a[0],
            a[1],
            a[2],
            m.table[0].recall_at_100_precision,
            m.recall_at_1,
            train.0,
            train.1
        );
    }
    println!(
        "{:<60} {:>7.4} {:>7.4} {:>7.4}",
        format!("chance: mean of {RANDOM_DRAWS} random score matrices"),
        chance[0].0,
        chance[1].0,
        chance[2].0
    );
    println!(
        "{:<60} {:>7.4} {:>7.4} {:>7.4}",
        "chance recall@1 a_t (measured)", chance[0].1, chance[1].1, chance[2].1
    );
    println!(
        "{:<60} {:>7.4} {:>7.4} {:>7.4}",
        "chance recall@1 a_t (from the problem)", analytic[0], analytic[1], analytic[2]
    );
    println!("total {:.0} s", t_all.elapsed().as_secs_f64());

    // The chance control agrees with the problem: its recall@1 is a_t within
    // 5 standard errors of a mean of RANDOM_DRAWS × 191 Bernoulli trials.
    for k in 0..3 {
        let a = analytic[k];
        let se = (a * (1.0 - a) / (ev.queries.len() * RANDOM_DRAWS) as f64).sqrt();
        assert!(
            (chance[k].1 - a).abs() <= 5.0 * se,
            "random recall@1 at tolerance {}: {} against {a}",
            TOLERANCES[k],
            chance[k].1
        );
        assert!(chance[k].0 < a, "random AUC above its own recall@1");
    }
    let above = |k: usize| chance[k].0 + (1.0 - chance[k].0) / 3.0;
    let near = |k: usize| chance[k].0 + (1.0 - chance[k].0) / 5.0;
    let pairwise = aucs(method(&ev, "pairwise cosine"));
    let desc_bar = [0, 1, 2].map(|k| above(k).max(0.5 * pairwise[k]));
    println!(
        "bars: with positions AUC ≥ 0.9, R@100P@2 ≥ 0.5; descriptors only AUC ≥ {:.3} / {:.3} / {:.3}; controls AUC ≤ {:.3} / {:.3} / {:.3}",
        desc_bar[0],
        desc_bar[1],
        desc_bar[2],
        near(0),
        near(1),
        near(2)
    );

    for name in ["SPL", "BL (DeepSeqSLAM)", "SPL positions only"] {
        let m = method(&ev, name);
        let a = aucs(m);
        assert!(a.iter().all(|&x| x >= 0.9), "{name}: AUC {a:?}");
        let r100 = m.table[0].recall_at_100_precision;
        assert!(
            r100 >= 0.5,
            "{name}: recall at 100 % precision (tolerance 2) {r100}"
        );
    }
    for (name, t) in &trained {
        assert!(t.top1 >= 0.5, "{name}: training top-1 {}", t.top1);
    }
    let desc = aucs(method(&ev, "SPL descriptors only"));
    for k in 0..3 {
        assert!(
            pairwise[k] >= above(k),
            "pairwise cosine near chance at tolerance {}: descriptors broken? {pairwise:?}",
            TOLERANCES[k]
        );
        assert!(
            desc[k] >= desc_bar[k],
            "SPL descriptors only: AUC {} at tolerance {} below {}",
            desc[k],
            TOLERANCES[k],
            desc_bar[k]
        );
    }
    for m in ev
        .methods
        .iter()
        .filter(|m| m.label.starts_with("control:"))
    {
        let a = aucs(m);
        for k in 0..3 {
            assert!(
                a[k] <= near(k),
                "{}: AUC {} at tolerance {} is not near chance ({})",
                m.label,
                a[k],
                TOLERANCES[k],
                chance[k].0
            );
        }
    }
}
