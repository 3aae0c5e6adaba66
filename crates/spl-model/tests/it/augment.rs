//! Training-time augmentation (issue 7): what it is for, on a small synthetic
//! route, through the library API.
//!
//! The route has `N` frames one step apart along a gentle curve. Its
//! descriptors identify places only weakly: each is a unit vector that drifts
//! slowly along the route (neighbours look alike), and the query's are the
//! reference's plus noise. The query's positions carry Gaussian noise of
//! σ = 3 steps per axis, as a GPS would, while the reference's are exact.
//!
//! A model trained on exact positions learns to read the place off the last
//! position, which is off by ~3 steps on the query. A model trained with
//! `--augment-noise 3 --augment-unit steps` sees positions that are wrong by
//! that much every epoch, so it must combine the window's TW positions
//! (independent errors: their mean along the route is ~√TW times more
//! precise) with the descriptors. The test asserts that it localises the
//! noisy query within ±2 frames clearly more often.

use ndarray::Array2;
use rand::{Rng, SeedableRng};
use spl_model::augment::Unit;
use spl_model::localize::best_matches;
use spl_model::{
    Augment, Config, Engine, Inputs, PositionMode, PositionTransform, Preprocess, ScoreKind,
    TrainParams, Trainer,
};
use tch::Device;

const N: usize = 160;
const D: usize = 24;
const TW: usize = 10;
/// σ of the query's position noise, in steps (the route's steps are 1 long).
const QUERY_SIGMA: f64 = 3.0;

/// Positions one step apart along a curve, `[N × 2]`.
fn route() -> Array2<f32> {
    let mut p = Array2::<f32>::zeros((N, 2));
    let (mut x, mut y) = (0.0f64, 0.0f64);
    for t in 0..N {
        p[[t, 0]] = x as f32;
        p[[t, 1]] = y as f32;
        let heading = 0.6 * (t as f64 / 40.0).sin();
        x += heading.cos();
        y += heading.sin();
    }
    p
}

/// Slowly drifting unit descriptors `[N × D]` (a random walk, normalised):
/// consecutive frames have cosine similarity ≈ 0.99 and frames ten apart
/// still ≈ 0.93 on average, so they tell places apart only weakly.
fn descriptors(rng: &mut impl Rng) -> Array2<f32> {
    let mut d = Array2::<f32>::zeros((N, D));
    let mut v: Vec<f64> = (0..D).map(|_| normal(rng)).collect();
    for t in 0..N {
        for (k, x) in v.iter_mut().enumerate() {
            *x += 0.25 * normal(rng);
            d[[t, k]] = *x as f32;
        }
    }
    spl_core::l2_normalize_rows(d.view())
}

/// One standard normal draw (Box–Muller).
fn normal(rng: &mut impl Rng) -> f64 {
    let u: f64 = 1.0 - rng.gen::<f64>();
    let v: f64 = rng.gen();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

fn add_noise(a: &Array2<f32>, sigma: f64, rng: &mut impl Rng) -> Array2<f32> {
    a.mapv(|x| x + (sigma * normal(rng)) as f32)
}

/// Fraction of query frames TW−1 … N−1 localised within ±2 frames.
fn within_two(best: &[Option<(usize, f32)>]) -> f64 {
    let scored: Vec<(usize, usize)> = best
        .iter()
        .enumerate()
        .filter_map(|(q, b)| b.map(|(r, _)| (q, r)))
        .collect();
    assert_eq!(scored.len(), N - TW + 1);
    scored.iter().filter(|(q, r)| q.abs_diff(*r) <= 2).count() as f64 / scored.len() as f64
}

/// Trains SPL on the reference with `augment` and scores each of `queries`
/// (descriptors, positions): the fraction within ±2 frames per query.
fn train_and_localise(
    reference: &Array2<f32>,
    positions: &Array2<f32>,
    augment: Augment,
    seed: u64,
    queries: &[(Array2<f32>, Array2<f32>)],
) -> Vec<f64> {
    let cfg = Config {
        inputs: Inputs::Both,
        descriptor_dim: D,
        hidden: 32,
        n_places: N - TW + 1,
        ..Config::default()
    };
    let params = TrainParams {
        tw: TW,
        epochs: 250,
        seed,
        engine: Engine::Fast,
        adam: spl_model::optim::AdamParams {
            lr: 1e-2,
            ..Default::default()
        },
        augment,
        ..TrainParams::default()
    };
    let transform =
        PositionTransform::fit(PositionMode::Standardize, 500.0, Some(positions.view())).unwrap();
    let pre = Preprocess {
        l2_normalize: true,
        positions: transform.clone(),
    };
    let frames = pre
        .frames(&cfg, reference.view(), Some(positions.view()), "reference")
        .unwrap();
    let mut t = Trainer::with_positions(
        cfg.clone(),
        params.clone(),
        frames,
        Some((positions.view(), &transform)),
        Device::Cpu,
    )
    .unwrap();
    for _ in 0..params.epochs {
        t.epoch();
    }
    queries
        .iter()
        .map(|(d, p)| {
            let f = pre.frames(&cfg, d.view(), Some(p.view()), "query").unwrap();
            within_two(&best_matches(&t.model, &f, TW, ScoreKind::Softmax, 256).unwrap())
        })
        .collect()
}

#[test]
fn noise_augmentation_localises_noisy_query_positions_better() {
    super::init();
    // Small tensors: one thread avoids libtorch's thread hand-offs, which on
    // a busy 2-core machine made this test 20× slower.
    tch::set_num_threads(1);
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let positions = route();
    let reference = descriptors(&mut rng);
    // Three noisy queries (fresh descriptor and position noise each).
    let queries: Vec<(Array2<f32>, Array2<f32>)> = (0..3)
        .map(|_| {
            (
                add_noise(&reference, 0.03, &mut rng),
                add_noise(&positions, QUERY_SIGMA, &mut rng),
            )
        })
        .collect();
    // Checked by hand with data seeds 11, 12, 13 × training seeds 1, 2, 3:
    // plain 0.44 … 0.67 per query, augmented 0.86 … 1.00.
    let seed = 1;
    let plain = train_and_localise(&reference, &positions, Augment::default(), seed, &queries);
    let augmented = train_and_localise(
        &reference,
        &positions,
        Augment {
            noise: QUERY_SIGMA,
            unit: Unit::Steps,
            ..Default::default()
        },
        seed,
        &queries,
    );
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    eprintln!("within ±2 frames: plain {plain:?}, augmented {augmented:?}");
    // Reading the last noisy position alone puts a query within ±2 frames
    // 60 % of the time (|N(0, 3²)| ≤ 2.5 along the route); the window's ten
    // positions together narrow σ to 3/√10 ≈ 0.95 (99 %).
    assert!(
        mean(&plain) < 0.75,
        "the plain model should suffer from noisy positions: {plain:?}"
    );
    assert!(
        mean(&augmented) > 0.8 && mean(&augmented) > mean(&plain) + 0.2,
        "augmented {augmented:?} vs plain {plain:?}"
    );
    for (a, p) in augmented.iter().zip(&plain) {
        assert!(a > p, "every query: augmented {a} vs plain {p}");
    }
}

/// Losses of `epochs` epochs of a small SPL with `augment`, on `engine`.
fn losses(engine: Engine, augment: Augment, batch_size: Option<usize>) -> Vec<f64> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let positions = route();
    let reference = descriptors(&mut rng);
    let cfg = Config {
        descriptor_dim: D,
        hidden: 12,
        n_places: N - TW + 1,
        ..Config::default()
    };
    let params = TrainParams {
        tw: TW,
        epochs: 4,
        seed: 3,
        engine,
        batch_size,
        augment,
        ..TrainParams::default()
    };
    let transform =
        PositionTransform::fit(PositionMode::Standardize, 500.0, Some(positions.view())).unwrap();
    let pre = Preprocess {
        l2_normalize: true,
        positions: transform.clone(),
    };
    let frames = pre
        .frames(&cfg, reference.view(), Some(positions.view()), "reference")
        .unwrap();
    let raw = Some((positions.view(), &transform));
    let mut t = Trainer::with_positions(cfg, params, frames, raw, Device::Cpu).unwrap();
    (0..4).map(|_| t.epoch().loss).collect()
}

#[test]
fn augmented_training_is_the_same_on_the_fast_and_the_nn_lstm_path() {
    super::init();
    tch::set_num_threads(1);
    let aug = Augment {
        speed: Some([0.5, 2.0]),
        noise: 1.0,
        drift: 0.1,
        unit: Unit::Steps,
    };
    for bs in [None, Some(50)] {
        let fast = losses(Engine::Fast, aug.clone(), bs);
        let reference = losses(Engine::Reference, aug.clone(), bs);
        for (e, (a, b)) in fast.iter().zip(&reference).enumerate() {
            assert!(
                (a - b).abs() < 1e-4 * b.abs().max(1.0),
                "batch {bs:?}, epoch {}: fast {a} vs nn::lstm {b}",
                e + 1
            );
        }
        // Speed augmentation trains other windows than the plain run.
        let plain = losses(Engine::Fast, Augment::default(), bs);
        assert!(
            (plain[1] - fast[1]).abs() > 1e-3,
            "batch {bs:?}: augmentation changed nothing ({plain:?} vs {fast:?})"
        );
    }
}
