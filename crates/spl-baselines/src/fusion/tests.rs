//! Unit tests of the fusion filter: positions alone, vision alone and both,
//! a query that stands still, biased positions, the calibration, the step
//! kernels, streaming against whole traversals, and the parameter checks.

use super::positions::one_point;
use super::step::step_kernel;
use super::*;
use ndarray::{array, Array2};
use spl_core::{MatchOutput, Matcher};

/// Well-mixed pseudo-random values in `[0, 1)` (splitmix64).
fn u(i: u64) -> f64 {
    let mut z = i.wrapping_add(0x9E3779B97F4A7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// A route of `n` distinct frames and a query that is the route with
/// noise added (query frame `t` is reference place `t`).
/// Each dimension is a sinusoid of its own frequency and phase, so that
/// neighbouring frames look alike and distant ones do not, as on a road.
fn route(n: usize, dim: usize, noise: f64) -> (Array2<f32>, Array2<f32>) {
    let r = Array2::from_shape_fn((n, dim), |(t, k)| {
        let w = 0.15 + 0.5 * u(7_000 + k as u64);
        let phase = std::f64::consts::TAU * u(9_000 + k as u64);
        (w * t as f64 + phase).sin() as f32
    });
    let q = Array2::from_shape_fn((n, dim), |(t, k)| {
        r[[t, k]] + (noise * (u((1 << 40) + (t * dim + k) as u64) - 0.5)) as f32
    });
    (r, q)
}

fn line(n: usize) -> Array2<f64> {
    Array2::from_shape_fn((n, 2), |(t, a)| if a == 0 { t as f64 } else { 0.0 })
}

/// `n` places one unit apart along a winding road: the heading swings
/// ±0.6 rad with a period of 50 places.
fn winding(n: usize) -> Array2<f64> {
    let mut xy = Array2::zeros((n, 2));
    for t in 1..n {
        let h = 0.6 * (std::f64::consts::TAU * t as f64 / 50.0).sin();
        xy[[t, 0]] = xy[[t - 1, 0]] + h.cos();
        xy[[t, 1]] = xy[[t - 1, 1]] + h.sin();
    }
    xy
}

/// Share of the queries matched within `tol` places of their own (query
/// frame `t` is place `t`).
fn recall_within(out: &MatchOutput, tol: usize) -> f64 {
    let best = &out.matches.best;
    let hits = best
        .iter()
        .enumerate()
        .filter(|(t, m)| m.is_some_and(|m| m.reference.abs_diff(*t) <= tol))
        .count();
    hits as f64 / best.len() as f64
}

/// Positions only, the query's positions the reference's plus a constant
/// bias `(dx, dy)` (in mean steps: the routes here have unit steps).
fn positions_only_recall(rp: &Array2<f64>, dx: f64, dy: f64) -> f64 {
    let n = rp.nrows();
    let (r, q) = route(n, 4, 0.0);
    let qp = rp + &array![[dx, dy]];
    let out = FusionParams::new()
        .vision(false)
        .check()
        .unwrap()
        .with_positions(rp.clone(), qp)
        .unwrap()
        .match_traversals(r.view(), q.view())
        .unwrap();
    recall_within(&out, 2)
}

/// Issue 29: on a straight, evenly spaced route every move is the same,
/// so the odometry models learn nothing about place from the positions;
/// yet they explain a biased stream best frame by frame. They took the
/// bank and every query after a dozen frames went to the last place
/// (R@1 0.07 at a bias of 0.15 steps). A bias of up to half a step, along
/// the route or across it, either sign, must leave the filter on track
/// (R@1 within ±2 places at least 0.9), on a straight and a winding road.
#[test]
fn a_small_position_bias_cannot_capture_the_filter() {
    let mut failed = Vec::new();
    let mut table = String::new();
    for (road, rp) in [("straight", line(200)), ("winding", winding(200))] {
        for b in [0.15, 0.3, 0.5, -0.15, -0.3, -0.5] {
            for (dir, dx, dy) in [("along", b, 0.0), ("across", 0.0, b)] {
                let r = positions_only_recall(&rp, dx, dy);
                table += &format!("{road} {dir} {b:+}: {r:.3}\n");
                if r < 0.9 {
                    failed.push(format!("{road} {dir} {b:+}"));
                }
            }
        }
    }
    eprintln!("{table}");
    assert!(failed.is_empty(), "R@1 ±2 below 0.9: {failed:?}\n{table}");
}

/// A query that stands still at place `at` for `frames` frames: its
/// position that of the place plus a small offset, its descriptor (with
/// vision) the place's with a little noise, the same every frame. Share
/// of its frames matched within ±2 places of `at`.
fn stationary_recall(rp: &Array2<f64>, at: usize, frames: usize, vision: bool) -> f64 {
    let n = rp.nrows();
    let (r, noisy) = route(n, 8, 0.5);
    let q = Array2::from_shape_fn((frames, 8), |(_, k)| noisy[[at, k]]);
    let qp = Array2::from_shape_fn((frames, 2), |(_, a)| rp[[at, a]] + 0.05);
    let out = FusionParams::new()
        .vision(vision)
        .check()
        .unwrap()
        .with_positions(rp.clone(), qp)
        .unwrap()
        .match_traversals(r.view(), q.view())
        .unwrap();
    let best = &out.matches.best;
    let hits = best
        .iter()
        .filter(|m| m.is_some_and(|m| m.reference.abs_diff(at) <= 2))
        .count();
    hits as f64 / best.len() as f64
}

/// A query that stands still must stay at its place: the absolute
/// models say so every frame. Moves past the last place used to have no
/// displacement, so the last place was the one place where an odometry
/// model of any speed explained a standing vehicle: those models piled
/// their belief there, explained the still positions better than any
/// model that stays put (which pays for the chance of moving), took the
/// bank, and after a dozen frames every query went to the last place
/// with confidence 1. Straight and winding roads, standing at the start,
/// in the middle and near the end, positions only and with descriptors
/// that stand still too: R@1 within ±2 places at least 0.9.
#[test]
fn a_query_that_stands_still_stays_at_its_place() {
    let mut failed = Vec::new();
    let mut table = String::new();
    for (road, rp) in [("straight", line(200)), ("winding", winding(200))] {
        for at in [5, 100, 190] {
            for vision in [false, true] {
                let r = stationary_recall(&rp, at, 80, vision);
                table += &format!("{road} at {at} vision {vision}: {r:.3}\n");
                if r < 0.9 {
                    failed.push(format!("{road} at {at} vision {vision}"));
                }
            }
        }
    }
    eprintln!("{table}");
    assert!(failed.is_empty(), "R@1 ±2 below 0.9: {failed:?}\n{table}");
}

/// Issue 29: reference positions that all lie at one point gave a
/// uniform posterior and every query "matched" to place 0, silently.
/// Positions only is now refused, naming the positions; with vision the
/// positions are dropped with a warning, and the matches are those of
/// descriptors only.
#[test]
fn one_point_reference_positions_are_refused_alone_and_dropped_with_vision() {
    let n = 40;
    let (r, q) = route(n, 8, 1.0);
    let qp = line(n);
    for at in [0.0, 1e6] {
        let one = Array2::from_elem((n, 2), at);
        let e = FusionParams::new()
            .vision(false)
            .check()
            .unwrap()
            .with_positions(one.clone(), qp.clone())
            .unwrap()
            .match_traversals(r.view(), q.view())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("reference positions") && e.contains("no information about place"),
            "{e}"
        );
        let fused = FusionParams::new()
            .check()
            .unwrap()
            .with_positions(one.clone(), qp.clone())
            .unwrap();
        let got = fused.match_traversals(r.view(), q.view()).unwrap();
        let w = fused.warnings();
        assert!(w.len() == 1 && w[0].contains("descriptors alone"), "{w:?}");
        let f = fused.filter(r.view(), Some(one.view())).unwrap();
        assert!(!f.uses_positions());
        let want = FusionParams::new()
            .check()
            .unwrap()
            .match_traversals(r.view(), q.view())
            .unwrap();
        assert_eq!(got.matches.best, want.matches.best);
        assert!(recall_within(&got, 2) > 0.8, "{}", recall_within(&got, 2));
    }
    // Float rounding about one point is one point; a route of a
    // millionth of its coordinates is not.
    let mut jitter = Array2::from_elem((n, 2), 1e6);
    jitter[[7, 0]] += 1e-4;
    assert!(one_point(jitter.view()).is_some());
    let tiny = line(n).mapv(|x| 1e6 + x * 1e-2);
    assert!(one_point(tiny.view()).is_none());
    let fused = FusionParams::new()
        .check()
        .unwrap()
        .with_positions(line(n), qp)
        .unwrap();
    fused.match_traversals(r.view(), q.view()).unwrap();
    assert!(fused.warnings().is_empty(), "{:?}", fused.warnings());
}

#[test]
fn step_kernels_split_fractional_speeds_and_blur() {
    let k = step_kernel(1.0, 0.05);
    assert_eq!(k.len(), 3);
    for ((d, w), (de, we)) in k.iter().zip([(0, 0.05), (1, 0.9), (2, 0.05)]) {
        assert_eq!(*d, de);
        assert!((w - we).abs() < 1e-12, "{k:?}");
    }
    // v = 0.5: ⌊v⌋ = 0 and ⌈v⌉ = 1 half each; the blur below 0 folds onto 0.
    let k = step_kernel(0.5, 0.05);
    let want = [(0, 0.5), (1, 0.475), (2, 0.025)];
    assert_eq!(k.len(), 3, "{k:?}");
    for ((d, w), (de, we)) in k.iter().zip(want) {
        assert_eq!(*d, de);
        assert!((w - we).abs() < 1e-12, "{k:?}");
    }
    for v in [0.25, 0.5, 1.0, 1.5, 2.0, 3.7] {
        let s: f64 = step_kernel(v, 0.05).iter().map(|e| e.1).sum();
        assert!((s - 1.0).abs() < 1e-12, "v = {v}: {s}");
    }
}

#[test]
fn reference_mu_is_the_median_neighbour_z_score() {
    // Four frames; column j's similarities to the others are known.
    let s = array![
        [1.0f32, 0.9, 0.1, 0.2],
        [0.9, 1.0, 0.8, 0.0],
        [0.1, 0.8, 1.0, 0.7],
        [0.2, 0.0, 0.7, 1.0],
    ];
    let mut z = Vec::new();
    for j in 0..4usize {
        let others: Vec<f64> = (0..4)
            .filter(|&i| i != j)
            .map(|i| s[[i, j]] as f64)
            .collect();
        let m = others.iter().sum::<f64>() / 3.0;
        let sd = (others.iter().map(|v| (v - m).powi(2)).sum::<f64>() / 3.0).sqrt();
        for i in [j as i64 - 1, j as i64 + 1] {
            if (0..4).contains(&i) {
                z.push((s[[i as usize, j]] as f64 - m) / sd);
            }
        }
    }
    z.sort_by(f64::total_cmp);
    let want = 0.5 * (z[2] + z[3]);
    let got = reference_mu(s.view()).unwrap();
    assert!(
        (got - want).abs() < 1e-6 * want.abs().max(1.0),
        "{got} vs {want}"
    );
    assert!(reference_mu(array![[1.0f32, 0.5], [0.5, 1.0]].view()).is_none());
}

/// The bank with one model (one vision factor, one speed, no positions)
/// is a plain forward filter: checked against a dense-matrix forward
/// algorithm written out here from the module's equations.
#[test]
fn one_model_is_the_textbook_forward_filter() {
    let (r, q) = route(12, 6, 1.5);
    let p = FusionParams::new()
        .vision_factors(vec![0.5])
        .speeds(vec![1.5])
        .speed_prior(vec![1.0])
        .jump(0.01)
        .blur(0.1);
    let fusion = p.check().unwrap();
    let mut f = fusion.filter(r.view(), None).unwrap();
    assert_eq!(f.n_models(), 1);
    let n = 12;
    // Transition matrix T[i][j] = p(next = j | now = i).
    let k = step_kernel(1.5, 0.1);
    let mut t = vec![vec![0.01 / n as f64; n]; n];
    for (i, row) in t.iter_mut().enumerate() {
        for &(d, w) in &k {
            row[(i + d).min(n - 1)] += 0.99 * w;
        }
    }
    let mu = 0.5 * f.mu_ref();
    assert!(mu > 0.0);
    let rn = spl_core::l2_normalize_rows(r.view());
    let mut b = vec![1.0 / n as f64; n];
    // The per-place bias correction with its default k = 10: the sum of
    // each place's raw z-scores over the frames before.
    let mut hub = vec![0.0f64; n];
    for frame in 0..q.nrows() {
        let first = frame == 0;
        let qn = {
            let row = q.row(frame);
            let norm = row.dot(&row).sqrt();
            row.mapv(|x| x / norm)
        };
        let s: Vec<f64> = (0..n).map(|i| rn.row(i).dot(&qn) as f64).collect();
        let standard = |v: &[f64]| -> Vec<f64> {
            let m = v.iter().sum::<f64>() / n as f64;
            let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n as f64).sqrt();
            v.iter().map(|x| (x - m) / sd).collect()
        };
        let raw = standard(&s);
        let zs = match first {
            true => raw.clone(),
            false => {
                let less: Vec<f64> = (0..n)
                    .map(|i| raw[i] - hub[i] / (frame as f64 + 10.0))
                    .collect();
                standard(&less)
            }
        };
        hub.iter_mut().zip(&raw).for_each(|(h, z)| *h += z);
        // The first frame's prediction is the uniform prior itself.
        let pred: Vec<f64> = match first {
            true => b.clone(),
            false => (0..n)
                .map(|j| (0..n).map(|i| b[i] * t[i][j]).sum())
                .collect(),
        };
        let like: Vec<f64> = zs
            .iter()
            .map(|z| 0.5 + 0.5 * (mu * z - 0.5 * mu * mu).exp())
            .collect();
        let un: Vec<f64> = pred.iter().zip(&like).map(|(a, l)| a * l).collect();
        let c: f64 = un.iter().sum();
        b = un.iter().map(|x| x / c).collect();
        let st = f.step(q.row(frame).as_slice().unwrap(), None).unwrap();
        for (i, (got, want)) in f.posterior().iter().zip(&b).enumerate() {
            assert!(
                // The beliefs are float32 and the similarities float32
                // dot products summed in another order here: 1e-4 relative.
                (got - want).abs() <= 1e-4 * want.max(1e-12) + 1e-9,
                "frame {frame}, place {i}: {got} vs {want}"
            );
        }
        let best = (0..n).max_by(|&a, &c| b[a].total_cmp(&b[c])).unwrap();
        assert_eq!(st.place, best);
        let lo = best.saturating_sub(2);
        let conf: f64 = b[lo..(best + 3).min(n)].iter().sum();
        assert!((st.confidence - conf).abs() < 1e-4);
    }
}

#[test]
fn streaming_and_whole_traversal_agree() {
    let (r, q) = route(30, 8, 1.0);
    let (rp, mut qp) = (line(30), line(30));
    qp.mapv_inplace(|x| x + 0.3);
    let fusion = FusionParams::new()
        .check()
        .unwrap()
        .with_positions(rp.clone(), qp.clone())
        .unwrap();
    let out = fusion.match_traversals(r.view(), q.view()).unwrap();
    let mut f = fusion.filter(r.view(), Some(rp.view())).unwrap();
    for t in 0..30 {
        let st = f
            .step(q.row(t).as_slice().unwrap(), Some([qp[[t, 0]], qp[[t, 1]]]))
            .unwrap();
        let m = out.matches.best[t].unwrap();
        assert_eq!(m.reference, st.place, "frame {t}");
        assert!((m.score as f64 - st.confidence).abs() < 1e-5);
        for (a, b) in out.scores.scores.column(t).iter().zip(f.posterior()) {
            assert!((*a as f64 - b).abs() < 1e-5 * b.max(1e-3));
        }
        let total: f32 = out.scores.scores.column(t).sum();
        assert!((total - 1.0).abs() < 1e-4, "column {t} sums to {total}");
    }
}

#[test]
fn exact_positions_alone_localise_every_frame() {
    let (r, q) = route(40, 4, 0.0);
    let fusion = FusionParams::new()
        .vision(false)
        .check()
        .unwrap()
        .with_positions(line(40), line(40))
        .unwrap();
    assert_eq!(fusion.name(), "fusion-positions-only");
    let out = fusion.match_traversals(r.view(), q.view()).unwrap();
    for (t, m) in out.matches.best.iter().enumerate() {
        assert_eq!(m.unwrap().reference, t);
    }
}

/// Vision that is good but not perfect, positions that are poor (a
/// constant 6-place offset): the fused filter does as well as vision and
/// far better than positions alone, and the bank moves its weight to the
/// odometry models.
#[test]
fn poor_positions_are_outweighed_by_good_vision() {
    let n = 60;
    let (r, q) = route(n, 16, 0.8);
    let rp = line(n);
    let qp = rp.mapv(|x| x) + &array![[6.0, 0.0]];
    let hits = |out: &MatchOutput| {
        out.matches
            .best
            .iter()
            .enumerate()
            .skip(10)
            .filter(|(t, m)| m.unwrap().reference.abs_diff(*t) <= 1)
            .count()
    };
    let fused = FusionParams::new()
        .check()
        .unwrap()
        .with_positions(rp.clone(), qp.clone())
        .unwrap();
    let positions_only = FusionParams::new()
        .vision(false)
        .check()
        .unwrap()
        .with_positions(rp.clone(), qp.clone())
        .unwrap();
    let vision_only = hits(
        &FusionParams::new()
            .check()
            .unwrap()
            .match_traversals(r.view(), q.view())
            .unwrap(),
    );
    let a = hits(&fused.match_traversals(r.view(), q.view()).unwrap());
    let b = hits(&positions_only.match_traversals(r.view(), q.view()).unwrap());
    assert!(vision_only >= 45, "vision only {vision_only} of 50");
    assert!(a >= 45 && b <= 5, "fused {a}, positions only {b} of 50");
    let mut f = fused.filter(r.view(), Some(rp.view())).unwrap();
    for t in 0..n {
        f.step(q.row(t).as_slice().unwrap(), Some([qp[[t, 0]], qp[[t, 1]]]))
            .unwrap();
    }
    // The offset looks precise frame by frame; the odometry models, which
    // read only the change of position, hold the weight.
    let (abs, odo, _) = f.position_weights();
    assert!(odo > 0.9, "absolute {abs}, odometry {odo}");
}

#[test]
fn invalid_parameters_name_the_value() {
    let cases: Vec<(FusionParams, &str)> = vec![
        (
            FusionParams::new().vision_outlier(1.0),
            "vision_outlier = 1",
        ),
        (
            FusionParams::new().position_outlier(0.0),
            "position_outlier = 0",
        ),
        (FusionParams::new().vision_factors(vec![]), "vision_factors"),
        (
            FusionParams::new().vision_factors(vec![1.5]),
            "vision_factors = 1.5",
        ),
        (
            FusionParams::new().sigma_steps(vec![-1.0]),
            "sigma_steps = -1",
        ),
        (FusionParams::new().speeds(vec![0.0]), "speeds = 0"),
        (FusionParams::new().speed_prior(vec![1.0]), "speed_prior"),
        (FusionParams::new().blur(0.5), "blur = 0.5"),
        (FusionParams::new().jump(1.0), "jump = 1"),
        (FusionParams::new().forget(0.0), "forget = 0"),
        (FusionParams::new().jump(f64::NAN), "jump = NaN"),
        (FusionParams::new().hub_frames(-1.0), "hub_frames = -1"),
        (
            FusionParams::new().similarity_dim(Some(0)),
            "similarity_dim = 0",
        ),
        (
            FusionParams::new().hub_frames(f64::INFINITY),
            "hub_frames = inf",
        ),
    ];
    for (p, want) in cases {
        let e = p.check().unwrap_err().to_string();
        assert!(e.contains(want), "{want}: {e}");
    }
    // Positions only needs positions; positions must match the frames.
    let (r, q) = route(10, 4, 0.0);
    let e = FusionParams::new()
        .vision(false)
        .check()
        .unwrap()
        .match_traversals(r.view(), q.view())
        .unwrap_err()
        .to_string();
    assert!(e.contains("vision = off"), "{e}");
    let e = FusionParams::new()
        .check()
        .unwrap()
        .with_positions(line(9), line(10))
        .unwrap()
        .match_traversals(r.view(), q.view())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("reference positions") && e.contains("9 rows"),
        "{e}"
    );
    let mut f = FusionParams::new()
        .check()
        .unwrap()
        .filter(r.view(), None)
        .unwrap();
    let e = f.step(&[0.0; 3], None).unwrap_err().to_string();
    assert!(
        e.contains("query descriptor") && e.contains("3 values"),
        "{e}"
    );
    let e = f
        .step(&[0.0, f32::NAN, 0.0, 0.0], None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("must be finite"), "{e}");
}

/// Recall within ±2 of a query that also resembles reference place `hub`
/// in every frame (`a` times that place's descriptor added), with the
/// per-place bias correction at `k` (0: off).
fn hub_recall(a: f32, k: f64) -> f64 {
    let n = 80;
    let (r, mut q) = route(n, 8, 1.0);
    let hub = r.row(5).to_owned();
    for mut row in q.rows_mut() {
        row.scaled_add(a, &hub);
    }
    let fusion = FusionParams::new().hub_frames(k).check().unwrap();
    recall_within(&fusion.match_traversals(r.view(), q.view()).unwrap(), 2)
}

#[test]
fn a_place_that_resembles_every_query_frame_stops_drawing_the_belief() {
    // Measured: 0.09 without, 0.94 with.
    let (without, with) = (hub_recall(1.5, 0.0), hub_recall(1.5, 10.0));
    assert!(with >= 0.9, "with the correction: {with}");
    assert!(without + 0.5 <= with, "without {without}, with {with}");
    // Where no place stands out, the correction changes little.
    let (plain, corrected) = (hub_recall(0.0, 0.0), hub_recall(0.0, 10.0));
    assert!((plain - corrected).abs() <= 0.05, "{plain} vs {corrected}");
}

#[test]
fn run_records_without_hub_frames_read_as_off() {
    let mut v = serde_json::to_value(FusionParams::new()).unwrap();
    assert_eq!(v["hub_frames"], serde_json::json!(10.0));
    v.as_object_mut().unwrap().remove("hub_frames");
    let p: FusionParams = serde_json::from_value(v).unwrap();
    assert_eq!(p, FusionParams::new().hub_frames(0.0));
}

#[test]
fn fast_similarities_stream_as_the_whole_traversal_and_stay_close_to_exact() {
    let (r, q) = route(120, 48, 1.0);
    let exact = FusionParams::new().check().unwrap();
    let fast = FusionParams::new()
        .similarity_dim(Some(12))
        .check()
        .unwrap();
    let out = fast.match_traversals(r.view(), q.view()).unwrap();
    let mut f = fast.filter(r.view(), None).unwrap();
    assert_eq!(f.similarity_dim(), Some(12));
    for t in 0..q.nrows() {
        let st = f.step(q.row(t).as_slice().unwrap(), None).unwrap();
        assert_eq!(
            out.matches.best[t].unwrap().reference,
            st.place,
            "frame {t}"
        );
    }
    let (a, b) = (
        recall_within(&exact.match_traversals(r.view(), q.view()).unwrap(), 2),
        recall_within(&out, 2),
    );
    assert!(a >= 0.9 && (a - b).abs() <= 0.05, "exact {a}, fast {b}");
}
