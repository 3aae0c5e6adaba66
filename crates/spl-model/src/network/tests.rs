//! Tests of the SPL and DeepSeqSLAM networks (some against the hand-written BPTT of `bptt.rs`).

use super::*;
use crate::config::Inputs;

fn frames(n: usize, d: usize, inputs: Inputs) -> Frames {
    let desc = Tensor::randn([n as i64, d as i64], (Kind::Float, Device::Cpu));
    let desc = &desc / desc.norm_scalaropt_dim(2, [1], true);
    let pos = Tensor::randn([n as i64, 2], (Kind::Float, Device::Cpu));
    Frames {
        descriptors: inputs.descriptors().then_some(desc),
        positions: inputs.positions().then_some(pos),
        n,
    }
}

/// Gradients of every parameter for a loss on the logits of `f`.
fn grads(vs: &nn::VarStore, logits: Tensor) -> Vec<(String, Tensor)> {
    let mut vars: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    for (_, v) in vars.iter_mut() {
        v.zero_grad();
    }
    // A fixed, uneven weighting of the logits (no RNG involved).
    let n = logits.numel() as i64;
    let w = (Tensor::arange(n, (Kind::Float, Device::Cpu)) * 0.37)
        .sin()
        .view(logits.size().as_slice());
    (logits * w).sum(Kind::Float).backward();
    vars.iter()
        .map(|(k, v)| (k.clone(), v.grad().copy()))
        .collect()
}

/// A small network (8 units, 16-d descriptors) with 24 random frames
/// for windows of length `tw`, its weights drawn from `seed`.
fn small(arch: Arch, inputs: Inputs, tw: usize, seed: i64) -> (nn::VarStore, Model, Frames) {
    tch::manual_seed(seed);
    let (n, d) = (24, 16);
    let cfg = Config {
        arch,
        inputs,
        descriptor_dim: d,
        hidden: 8,
        n_places: n - tw + 1,
    };
    let vs = nn::VarStore::new(Device::Cpu);
    let m = Model::new(&vs.root(), cfg).unwrap();
    (vs, m, frames(n, d, inputs))
}

fn fast_matches_reference(arch: Arch, inputs: Inputs, windows: Windows) {
    let tw = 5;
    let (vs, m, f) = small(arch, inputs, tw, 7);
    let a = m.forward(&f, &windows, tw);
    let ga = grads(&vs, a.shallow_clone());
    let b = m.forward_reference(&f, &windows, tw);
    let gb = grads(&vs, b.shallow_clone());
    let d_out = (&a - &b).abs().max().double_value(&[]);
    assert!(
        d_out < 1e-5,
        "{arch:?}/{inputs:?}: outputs differ by {d_out}"
    );
    assert!(a.abs().max().double_value(&[]) > 1e-2, "degenerate outputs");
    // Without gradients the fast path slices instead of gathering.
    let c = tch::no_grad(|| m.forward(&f, &windows, tw));
    let d_ng = (&c - &b).abs().max().double_value(&[]);
    assert!(
        d_ng < 1e-5,
        "{arch:?}/{inputs:?}: no-grad outputs differ by {d_ng}"
    );
    for ((k, x), (_, y)) in ga.iter().zip(&gb) {
        let dg = (x - y).abs().max().double_value(&[]);
        let scale = y.abs().max().double_value(&[]);
        assert!(scale > 0.0, "{k}: zero gradient on the reference path");
        assert!(
            dg <= 1e-4 * scale.max(1.0),
            "{arch:?}/{inputs:?}: gradient of {k} differs by {dg} (scale {scale})"
        );
    }
}

#[test]
fn fast_path_matches_nn_lstm_outputs_and_gradients_for_every_variant() {
    for arch in [Arch::Spl, Arch::Deepseqslam] {
        for inputs in [Inputs::Both, Inputs::Descriptors, Inputs::Positions] {
            fast_matches_reference(
                arch,
                inputs,
                Windows::Range {
                    first: 0,
                    count: 20,
                },
            );
        }
    }
}

#[test]
fn fast_path_matches_nn_lstm_on_a_shuffled_subset_of_windows() {
    let w = Windows::Starts(vec![17, 3, 0, 19, 8]);
    fast_matches_reference(Arch::Spl, Inputs::Both, w.clone());
    fast_matches_reference(Arch::Deepseqslam, Inputs::Descriptors, w);
}

/// Windows resampled at other speeds: repeated frames (stride 0), skips
/// (strides 2, 3), a window clamped at frame 0, and the plain window.
fn resampled_windows(tw: usize) -> Windows {
    assert_eq!(tw, 5);
    let idx = vec![
        10, 10, 11, 11, 12, // speed 0.5
        2, 5, 8, 11, 14, // speed 3
        0, 0, 0, 1, 3, // clamped at frame 0
        15, 16, 17, 18, 19, // plain window 15
        23, 21, 19, 22, 23, // not monotone: any per-step index works
    ];
    Windows::Frames { idx, tw }
}

#[test]
fn fast_path_matches_nn_lstm_on_windows_given_frame_by_frame() {
    for arch in [Arch::Spl, Arch::Deepseqslam] {
        for inputs in [Inputs::Both, Inputs::Descriptors, Inputs::Positions] {
            fast_matches_reference(arch, inputs, resampled_windows(5));
        }
    }
}

/// The hand-written backward pass ([`Model::loss_and_grads`]) against
/// autograd on the fast path, for the trainer's cross-entropy loss.
fn hand_backward_matches_autograd(arch: Arch, inputs: Inputs, windows: Windows, tw: usize) {
    let (vs, m, f) = small(arch, inputs, tw, 9);
    let n = f.n;
    let what = format!("{arch:?}/{inputs:?}/TW {tw}/{windows:?}");
    let b = windows.len() as i64;
    let labels = (Tensor::arange(b, (Kind::Int64, Device::Cpu)) * 7).remainder((n - tw + 1) as i64);
    let mut ws = crate::bptt::Workspace::default();
    let hand = m
        .loss_and_grads(&f, &windows, tw, &labels, &mut ws)
        .unwrap();
    // A second step in the same workspace (its buffers reused) gives
    // the same bits.
    let copy = |g: &Tensor| if g.defined() { g.copy() } else { Tensor::new() };
    let copies: Vec<Tensor> = hand.grads.iter().map(|(_, g)| copy(g)).collect();
    let again = m
        .loss_and_grads(&f, &windows, tw, &labels, &mut ws)
        .unwrap();
    for ((k, g), c) in again.grads.iter().zip(&copies) {
        assert!(!g.defined() || g.equal(c), "{k}: second step differs");
    }
    let logits = m.forward(&f, &windows, tw);
    // Inference runs the same forward pass.
    let inferred = m.forward_inference(&f, &windows, tw, &mut ws).unwrap();
    assert!(inferred.equal(&hand.logits), "{what}: inference differs");
    let loss = logits.cross_entropy_for_logits(&labels);
    let mut vars: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    let refs: Vec<&Tensor> = vars.iter().map(|(_, v)| v).collect();
    let auto = Tensor::run_backward(&[&loss], &refs, false, false);
    let d_out = (&hand.logits - &logits).abs().max().double_value(&[]);
    assert!(d_out < 1e-5, "{what}: logits differ by {d_out}");
    let d_loss = (hand.loss.double_value(&[]) - loss.double_value(&[])).abs();
    assert!(d_loss < 1e-6, "{what}: loss differs by {d_loss}");
    let mut names: Vec<&str> = hand.grads.iter().map(|(k, _)| k.as_str()).collect();
    names.sort();
    let want: Vec<&str> = vars.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(names, want, "{what}");
    for ((k, _), g) in vars.iter().zip(&auto) {
        let x = &hand.grads.iter().find(|(n, _)| n == k).unwrap().1;
        if !g.defined() {
            assert!(!x.defined(), "{what}: {k} has a gradient autograd does not");
            continue;
        }
        assert_eq!(x.size(), g.size(), "{what}: shape of the gradient of {k}");
        let scale = g.abs().max().double_value(&[]);
        let dg = (x - g).abs().max().double_value(&[]);
        assert!(
            scale > 0.0 && dg <= 1e-4 * scale,
            "{what}: gradient of {k} differs by {dg} (scale {scale})"
        );
    }
}

#[test]
fn hand_written_backward_matches_autograd_for_every_variant_and_window_list() {
    for arch in [Arch::Spl, Arch::Deepseqslam] {
        for inputs in [Inputs::Both, Inputs::Descriptors, Inputs::Positions] {
            let lists = [
                Windows::Range {
                    first: 0,
                    count: 20,
                },
                Windows::Range {
                    first: 3,
                    count: 12,
                },
                Windows::Starts(vec![17, 3, 0, 19, 8]),
                resampled_windows(5),
            ];
            for w in lists {
                hand_backward_matches_autograd(arch, inputs, w, 5);
            }
        }
    }
    // A single step (no recurrent product: no gradient for weight_hh)
    // and two steps.
    let all = |first, count| Windows::Range { first, count };
    hand_backward_matches_autograd(Arch::Spl, Inputs::Both, all(0, 24), 1);
    hand_backward_matches_autograd(Arch::Deepseqslam, Inputs::Both, all(1, 20), 2);
}

#[test]
fn frame_by_frame_windows_of_consecutive_frames_equal_window_starts() {
    tch::manual_seed(3);
    let (n, d, tw) = (20, 6, 4);
    let cfg = Config {
        descriptor_dim: d,
        hidden: 5,
        n_places: n - tw + 1,
        ..Config::default()
    };
    let vs = nn::VarStore::new(Device::Cpu);
    let m = Model::new(&vs.root(), cfg).unwrap();
    let f = frames(n, d, Inputs::Both);
    let starts = vec![4i64, 0, 16, 9];
    let idx: Vec<i64> = starts
        .iter()
        .flat_map(|&k| (0..tw as i64).map(move |s| k + s))
        .collect();
    let by_frames = Windows::Frames { idx, tw };
    assert_eq!(by_frames.starts(), starts);
    let a = tch::no_grad(|| m.forward(&f, &Windows::Starts(starts), tw));
    let b = tch::no_grad(|| m.forward(&f, &by_frames, tw));
    assert_eq!(a.size(), [4, (n - tw + 1) as i64]);
    assert!(a.equal(&b), "same windows, different logits");
}

#[test]
#[should_panic(expected = "run with TW 4")]
fn frame_by_frame_windows_of_another_length_are_refused() {
    Windows::Frames {
        idx: vec![0, 1, 2],
        tw: 3,
    }
    .step_frames(4);
}

#[test]
fn parameters_have_pytorch_names_on_separate_paths() {
    let vs = nn::VarStore::new(Device::Cpu);
    let cfg = Config {
        descriptor_dim: 10,
        hidden: 4,
        n_places: 7,
        ..Config::default()
    };
    let _m = Model::new(&vs.root(), cfg).unwrap();
    let mut names: Vec<String> = vs.variables().into_keys().collect();
    names.sort();
    let want = [
        "env.bias_hh_l0",
        "env.bias_ih_l0",
        "env.weight_hh_l0",
        "env.weight_ih_l0",
        "head.bias",
        "head.weight",
        "spl.bias_hh_l0",
        "spl.bias_ih_l0",
        "spl.weight_hh_l0",
        "spl.weight_ih_l0",
    ];
    assert_eq!(names, want);
    let v = vs.variables();
    assert_eq!(v["env.weight_ih_l0"].size(), [16, 12]);
    assert_eq!(v["spl.weight_ih_l0"].size(), [16, 14]);
    assert_eq!(v["head.weight"].size(), [7, 4]);
}

#[test]
fn rejects_frames_with_the_wrong_descriptor_dimension() {
    let vs = nn::VarStore::new(Device::Cpu);
    let cfg = Config {
        descriptor_dim: 10,
        hidden: 4,
        n_places: 7,
        ..Config::default()
    };
    let m = Model::new(&vs.root(), cfg).unwrap();
    let f = frames(12, 9, Inputs::Both);
    let err = m.check_frames(&f, "query.npy").unwrap_err().to_string();
    assert!(err.contains("query.npy") && err.contains("10"), "{err}");
}
