//! Tests of the trainer: batch runs, parameter checks, divergence and the fit.

use super::trainer::window_runs;
use super::*;
use crate::config::{Arch, Config, Inputs};
use crate::network::{Frames, Windows};
use crate::optim::{AdamParams, PlateauParams};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use tch::{Device, Kind, Tensor};

#[test]
fn window_runs_cover_every_window_once_with_moving_cuts() {
    let mut firsts = std::collections::BTreeSet::new();
    for seed in 0..20 {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let runs = window_runs(53, 8, &mut rng);
        let flat: Vec<i64> = runs.iter().flatten().copied().collect();
        assert_eq!(flat, (0..53).collect::<Vec<_>>(), "seed {seed}");
        for r in &runs {
            assert!(!r.is_empty() && r.len() <= 8, "seed {seed}: {r:?}");
            assert!(r.windows(2).all(|p| p[1] == p[0] + 1), "seed {seed}: {r:?}");
        }
        // every run but the first and the last is a full one
        assert!(runs[1..runs.len() - 1].iter().all(|r| r.len() == 8));
        firsts.insert(runs[0].len());
    }
    assert!(firsts.len() > 3, "the cut did not move: {firsts:?}");
}

#[test]
fn single_window_runs_keep_the_plain_shuffle() {
    let shuffled = |run: usize| {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let mut runs = window_runs(40, run, &mut rng);
        runs.shuffle(&mut rng);
        runs.into_iter().flatten().collect::<Vec<i64>>()
    };
    let mut plain: Vec<i64> = (0..40).collect();
    plain.shuffle(&mut rand::rngs::StdRng::seed_from_u64(7));
    assert_eq!(shuffled(1), plain);
    let runs = shuffled(4);
    assert_ne!(runs, plain);
    let mut sorted = runs.clone();
    sorted.sort();
    assert_eq!(sorted, (0..40).collect::<Vec<_>>());
}

#[test]
fn batch_runs_need_mini_batches_and_plain_windows() {
    let mut p = TrainParams {
        batch_block: Some(8),
        ..Default::default()
    };
    let e = p.check(100).unwrap_err().to_string();
    assert!(
        e.contains("batch_block") && e.contains("--batch-size"),
        "{e}"
    );
    p.batch_size = Some(16);
    p.check(100).unwrap();
    p.batch_block = Some(0);
    assert!(p
        .check(100)
        .unwrap_err()
        .to_string()
        .contains("batch_block"));
    p.batch_block = Some(4);
    p.augment.speed = Some([0.5, 2.0]);
    let e = p.check(100).unwrap_err().to_string();
    assert!(e.contains("--augment-speed"), "{e}");
}

#[test]
fn a_diverging_training_stops_naming_the_epoch() {
    let (n, d) = (12usize, 6i64);
    let o = (Kind::Float, Device::Cpu);
    tch::manual_seed(1);
    let frames = Frames {
        descriptors: Some(Tensor::randn([n as i64, d], o)),
        positions: Some(Tensor::randn([n as i64, 2], o) * 500.0),
        n,
    };
    let cfg = Config {
        arch: Arch::Spl,
        inputs: Inputs::Both,
        descriptor_dim: d as usize,
        hidden: 4,
        n_places: n - 2,
    };
    let train = |lr: f64| {
        let params = TrainParams {
            tw: 3,
            adam: AdamParams {
                lr,
                ..Default::default()
            },
            plateau: PlateauParams {
                min_lr: 0.0,
                ..Default::default()
            },
            ..Default::default()
        };
        let f = Frames {
            descriptors: frames.descriptors.as_ref().map(|t| t.copy()),
            positions: frames.positions.as_ref().map(|t| t.copy()),
            n,
        };
        let mut t = Trainer::new(cfg.clone(), params, f, Device::Cpu).unwrap();
        (1..=5).map(|_| t.try_epoch()).collect::<Vec<_>>()
    };
    let bad = train(1e30);
    // Adam's first step at lr 1e30 overflows some weights (here the
    // biases) at once, or leaves them huge and the next loss NaN.
    let k = bad.iter().position(|r| r.is_err()).expect("diverged");
    assert!(k < 2, "diverged only at epoch {}", k + 1);
    let e = bad[k].as_ref().unwrap_err().to_string();
    assert!(
        e.contains(&format!("diverged at epoch {}", k + 1))
            && e.contains("lower --lr")
            && e.contains("1e30"),
        "{e}"
    );
    assert!(train(1e-3).iter().all(|r| r.is_ok()));
}

#[test]
fn the_fit_counts_still_windows_and_scores_the_others_apart() {
    let (n, d, tw) = (20usize, 6i64, 3usize);
    let o = (Kind::Float, Device::Cpu);
    tch::manual_seed(2);
    let pos = Tensor::randn([n as i64, 2], o) * 10.0;
    // frames 5..=9 at one position: windows 5, 6 and 7 never move
    let stop = pos.get(5).copy();
    for f in 6..=9 {
        pos.get(f).copy_(&stop);
    }
    let cfg = Config {
        arch: Arch::Spl,
        inputs: Inputs::Both,
        descriptor_dim: d as usize,
        hidden: 8,
        n_places: n - tw + 1,
    };
    let frames = Frames {
        descriptors: Some(Tensor::randn([n as i64, d], o)),
        positions: Some(pos),
        n,
    };
    let params = TrainParams {
        tw,
        adam: AdamParams {
            lr: 1e-2,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut t = Trainer::new(cfg, params, frames, Device::Cpu).unwrap();
    for _ in 0..15 {
        t.epoch();
    }
    let fit = t.fit_in_chunks(4);
    assert_eq!(t.fit_in_chunks(1000), fit, "chunking changed the fit");
    assert_eq!((fit.windows, fit.still_windows), (18, Some(3)));
    // the same from one plain forward pass over every window
    let logits = t.model.forward(
        &t.frames,
        &Windows::Range {
            first: 0,
            count: 18,
        },
        tw,
    );
    let hits: Vec<bool> = Vec::try_from(logits.argmax(1, false).eq_tensor(&t.labels)).unwrap();
    let rate = |ks: &mut dyn Iterator<Item = usize>| {
        let v: Vec<bool> = ks.map(|k| hits[k]).collect();
        v.iter().filter(|&&h| h).count() as f64 / v.len() as f64
    };
    assert_eq!(fit.top1, rate(&mut (0..18)));
    assert_eq!(
        fit.top1_moving,
        Some(rate(&mut (0..18).filter(|k| !(5..=7).contains(k))))
    );
    assert!(fit.top1 > 0.0, "{fit:?}");
}
