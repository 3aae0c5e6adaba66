//! Tests of the query position and speed models of `perturb.rs`: noise,
//! drift, offset, speed resampling and their validation.

use super::*;
use ndarray::Array1;

/// A straight route along x with equal steps `s`.
fn line(n: usize, s: f64) -> Array2<f64> {
    Array2::from_shape_fn((n, 2), |(t, c)| if c == 0 { t as f64 * s } else { 3.0 })
}

/// A curved route with unequal steps, and descriptors that encode the frame.
fn route(n: usize) -> (Array2<f32>, Array2<f64>) {
    let p = Array2::from_shape_fn((n, 2), |(t, c)| {
        let a = t as f64 * 0.05;
        if c == 0 {
            10.0 * a.cos() + t as f64
        } else {
            10.0 * a.sin()
        }
    });
    let d = Array2::from_shape_fn((n, 5), |(t, j)| (t * 10 + j) as f32);
    (d, p)
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, var.sqrt())
}

#[test]
fn mean_step_of_known_routes() {
    assert_eq!(mean_step(line(11, 0.5).view()), 0.5);
    let p = ndarray::array![[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]];
    assert_eq!(mean_step(p.view()), 3.0);
    assert_eq!(mean_step(ndarray::array![[1.0, 2.0]].view()), 0.0);
}

#[test]
fn apply_is_reproducible_from_the_seed() {
    let (d, p) = route(300);
    let pert = Perturbation {
        noise: 0.3,
        drift: 0.05,
        offset: [1.0, -2.0],
        speed: 1.3,
        speed_variation: 0.4,
        speed_period: 40.0,
        seed: 7,
        ..Default::default()
    };
    let a = pert.apply(d.view(), p.view()).unwrap();
    let b = pert.apply(d.view(), p.view()).unwrap();
    assert_eq!(a.frames, b.frames);
    assert_eq!(a.positions, b.positions);
    assert_eq!(a.descriptors, b.descriptors);
    let c = Perturbation { seed: 8, ..pert }
        .apply(d.view(), p.view())
        .unwrap();
    assert_ne!(a.frames, c.frames, "another seed, another speed profile");
    assert_ne!(a.positions.row(0), c.positions.row(0));
}

#[test]
fn components_draw_from_independent_streams() {
    let (d, p) = route(300);
    let base = Perturbation {
        drift: 0.05,
        speed: 1.5,
        speed_variation: 0.5,
        speed_period: 30.0,
        seed: 11,
        ..Default::default()
    };
    let a = base.apply(d.view(), p.view()).unwrap();
    let noisy = Perturbation {
        noise: 2.0,
        ..base.clone()
    };
    let b = noisy.apply(d.view(), p.view()).unwrap();
    assert_eq!(a.frames, b.frames, "σ must not change the speed profile");
    assert_ne!(a.positions, b.positions);
    // Without drift, b − (no-drift, noisy) is exactly a's drift: compare the
    // noise realisation with and without drift instead.
    let no_drift = Perturbation {
        drift: 0.0,
        ..noisy.clone()
    }
    .apply(d.view(), p.view())
    .unwrap();
    let noise_with_drift = &b.positions - &a.positions;
    let noise_alone = &no_drift.positions - &no_drift.true_positions;
    for (x, y) in noise_with_drift.iter().zip(noise_alone.iter()) {
        assert!((x - y).abs() < 1e-9, "drift must not change the noise");
    }
}

#[test]
fn noise_has_mean_zero_and_std_sigma() {
    let sigma = 0.7;
    let mut p = Array2::<f64>::zeros((20_000, 2));
    let mut rng = StdRng::seed_from_u64(3);
    add_noise(&mut p, sigma, &mut rng);
    for c in 0..2 {
        let col: Vec<f64> = p.column(c).to_vec();
        let (m, s) = mean_std(&col);
        // Standard errors: σ/√n ≈ 0.005 for the mean, ≈ 0.5 % for σ.
        assert!(m.abs() < 0.025, "axis {c}: mean {m}");
        assert!((s / sigma - 1.0).abs() < 0.03, "axis {c}: std {s}");
    }
    let r = mean_std(
        &p.column(0)
            .iter()
            .zip(p.column(1).iter())
            .map(|(a, b)| a * b)
            .collect::<Vec<_>>(),
    );
    assert!(
        r.0.abs() < 0.03,
        "axes must be independent: E[xy] = {}",
        r.0
    );
}

#[test]
fn zero_noise_and_zero_drift_change_nothing() {
    let (_, p) = route(50);
    let mut q = p.clone();
    let mut rng = StdRng::seed_from_u64(1);
    add_noise(&mut q, 0.0, &mut rng);
    add_drift(&mut q, 0.0, &mut rng);
    assert_eq!(q, p);
}

#[test]
fn drift_std_follows_rate_sqrt_step_distance() {
    let (n, s, rate) = (101, 0.5, 0.2);
    let clean = line(n, s);
    let seeds = 2_000;
    let (mut at_mid, mut at_end) = (Vec::new(), Vec::new());
    for seed in 0..seeds {
        let mut p = clean.clone();
        add_drift(&mut p, rate, &mut StdRng::seed_from_u64(seed));
        assert_eq!(p.row(0), clean.row(0), "e_0 must be 0");
        for c in 0..2 {
            at_mid.push(p[[50, c]] - clean[[50, c]]);
            at_end.push(p[[100, c]] - clean[[100, c]]);
        }
    }
    for (t, errs) in [(50usize, &at_mid), (100, &at_end)] {
        let distance = t as f64 * s;
        let expected = rate * (s * distance).sqrt();
        let (m, sd) = mean_std(errs);
        assert!(
            m.abs() < 4.0 * expected / (errs.len() as f64).sqrt(),
            "t {t}: mean {m}"
        );
        assert!(
            (sd / expected - 1.0).abs() < 0.05,
            "t {t}: std {sd}, formula {expected}"
        );
    }
}

#[test]
fn drift_does_not_grow_while_standing_still() {
    // Frames 10..20 repeat one position: the error must stay put there.
    let mut clean = line(30, 1.0);
    for t in 10..20 {
        clean[[t, 0]] = 9.0;
    }
    let mut p = clean.clone();
    add_drift(&mut p, 0.3, &mut StdRng::seed_from_u64(5));
    let e = &p - &clean;
    for t in 10..20 {
        assert_eq!(e.row(t), e.row(9), "frame {t} moved no distance");
    }
    assert_ne!(e.row(20), e.row(9));
}

#[test]
fn offset_is_exact() {
    let (_, p) = route(20);
    let mut q = p.clone();
    add_offset(&mut q, [2.5, -1.25]);
    for t in 0..20 {
        assert_eq!(q[[t, 0]], p[[t, 0]] + 2.5);
        assert_eq!(q[[t, 1]], p[[t, 1]] - 1.25);
    }
}

#[test]
fn speed_identity() {
    let mut rng = StdRng::seed_from_u64(0);
    let f = speed_frames(57, 1.0, 0.0, 10.0, &mut rng).unwrap();
    assert_eq!(f, (0..57).collect::<Vec<_>>());
    assert_eq!(speed_frames(1, 3.0, 0.5, 10.0, &mut rng).unwrap(), vec![0]);
}

#[test]
fn speed_ratio_two_skips_frames() {
    let n = 1_000;
    let f = speed_frames(n, 2.0, 0.2, 50.0, &mut StdRng::seed_from_u64(9)).unwrap();
    assert!(
        (f.len() as f64 - n as f64 / 2.0).abs() < 0.05 * n as f64 / 2.0,
        "{} frames",
        f.len()
    );
    assert_eq!(f[0], 0);
    assert!(*f.last().unwrap() >= n - 3);
    for w in f.windows(2) {
        assert!((1..=3).contains(&(w[1] - w[0])), "step {} → {}", w[0], w[1]);
    }
    // The speed varies: both short and long steps occur.
    assert!(f.windows(2).any(|w| w[1] - w[0] == 1 || w[1] - w[0] == 3));
}

#[test]
fn speed_ratio_half_repeats_frames() {
    let n = 400;
    let f = speed_frames(n, 0.5, 0.0, 50.0, &mut StdRng::seed_from_u64(2)).unwrap();
    assert!(
        (f.len() as i64 - 2 * n as i64).abs() <= 2,
        "{} frames",
        f.len()
    );
    for w in f.windows(2) {
        assert!(w[1] == w[0] || w[1] == w[0] + 1, "{} → {}", w[0], w[1]);
    }
    let mut counts = vec![0usize; n];
    for &i in &f {
        counts[i] += 1;
    }
    assert!(counts.iter().all(|&c| c >= 1), "every frame shown");
    assert!(counts.iter().filter(|&&c| c >= 2).count() > n / 2);
}

#[test]
fn speed_profile_is_smooth_and_seeded() {
    let a = speed_frames(2_000, 1.0, 0.9, 100.0, &mut StdRng::seed_from_u64(4)).unwrap();
    let b = speed_frames(2_000, 1.0, 0.9, 100.0, &mut StdRng::seed_from_u64(4)).unwrap();
    let c = speed_frames(2_000, 1.0, 0.9, 100.0, &mut StdRng::seed_from_u64(5)).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    // Local speed over 20 output frames ranges close to 0.1 … 1.9.
    let speeds: Vec<f64> = a
        .windows(21)
        .map(|w| (w[20] - w[0]) as f64 / 20.0)
        .collect();
    let lo = speeds.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = speeds.iter().cloned().fold(0.0, f64::max);
    assert!(lo < 0.4 && hi > 1.6, "speeds {lo} … {hi}");
}

#[test]
fn speed_rejects_bad_values_by_name() {
    let mut rng = StdRng::seed_from_u64(0);
    for (ratio, var, per, needle) in [
        (0.0, 0.0, 10.0, "ratio = 0"),
        (-1.0, 0.0, 10.0, "ratio = -1"),
        (f64::NAN, 0.0, 10.0, "ratio = NaN"),
        (f64::INFINITY, 0.0, 10.0, "ratio = inf"),
        (1.0, 1.0, 10.0, "variation = 1"),
        (1.0, -0.1, 10.0, "variation = -0.1"),
        (1.0, 0.5, 0.0, "period = 0"),
        (1e-12, 0.0, 10.0, "ratio = 0.000000000001"),
    ] {
        let e = speed_frames(100, ratio, var, per, &mut rng)
            .unwrap_err()
            .to_string();
        assert!(e.contains(needle), "{e:?} should name {needle:?}");
    }
    let e = speed_frames(0, 1.0, 0.0, 10.0, &mut rng)
        .unwrap_err()
        .to_string();
    assert!(e.contains("frames = 0"), "{e}");
}

#[test]
fn apply_keeps_descriptors_and_positions_paired() {
    let (d, p) = route(120);
    let pert = Perturbation {
        speed: 1.7,
        speed_variation: 0.6,
        speed_period: 15.0,
        noise: 0.5,
        drift: 0.1,
        seed: 3,
        ..Default::default()
    };
    let out = pert.apply(d.view(), p.view()).unwrap();
    let m = out.frames.len();
    assert_eq!(out.descriptors.dim(), (m, 5));
    assert_eq!(out.positions.dim(), (m, 2));
    assert!(m < 120 && m > 40, "{m} frames");
    for (i, &f) in out.frames.iter().enumerate() {
        assert_eq!(out.descriptors.row(i), d.row(f), "descriptor row {i}");
        assert_eq!(out.true_positions.row(i), p.row(f), "position row {i}");
        assert_eq!(out.descriptors[[i, 0]], (f * 10) as f32);
    }
    // Positions were perturbed; the same frames without noise are exact.
    assert_ne!(out.positions, out.true_positions);
    let clean = Perturbation {
        noise: 0.0,
        drift: 0.0,
        ..pert
    }
    .apply(d.view(), p.view())
    .unwrap();
    assert_eq!(clean.frames, out.frames);
    assert_eq!(clean.positions, clean.true_positions);
}

/// Issue 29's second battery: `spl-perturb --speed 1e-9` was refused
/// naming `--ratio`, which it does not have.
#[test]
fn a_speed_too_slow_to_resample_is_named_as_the_speed() {
    let (d, p) = route(40);
    let pert = Perturbation {
        speed: 1e-9,
        ..Default::default()
    };
    let e = pert.apply(d.view(), p.view()).unwrap_err().to_string();
    assert!(
        e.contains("speed = 0.000000001") && !e.contains("ratio"),
        "{e}"
    );
}

#[test]
fn default_changes_nothing() {
    let (d, p) = route(40);
    let pert = Perturbation::default();
    assert!(pert.is_identity());
    let out = pert.apply(d.view(), p.view()).unwrap();
    assert_eq!(out.frames, (0..40).collect::<Vec<_>>());
    assert_eq!(out.descriptors, d);
    assert_eq!(out.positions, p);
    assert_eq!(out.scale, 1.0);
}

#[test]
fn unit_steps_scales_noise_and_offset_by_mean_step() {
    let p = line(2_001, 2.0);
    let d = Array2::<f32>::zeros((2_001, 1));
    let pert = Perturbation {
        offset: [1.0, -0.5],
        unit: Unit::Steps,
        ..Default::default()
    };
    let out = pert.apply(d.view(), p.view()).unwrap();
    assert_eq!(out.scale, 2.0);
    for t in 0..p.nrows() {
        assert_eq!(out.positions[[t, 0]], p[[t, 0]] + 2.0);
        assert_eq!(out.positions[[t, 1]], p[[t, 1]] - 1.0);
    }
    let noisy = Perturbation {
        noise: 0.5,
        unit: Unit::Steps,
        ..Default::default()
    }
    .apply(d.view(), p.view())
    .unwrap();
    let err: Vec<f64> = (&noisy.positions - &p).iter().cloned().collect();
    let (_, sd) = mean_std(&err);
    assert!(
        (sd / 1.0 - 1.0).abs() < 0.04,
        "σ = 0.5 steps of 2.0 → std {sd}"
    );
    // Native: the same σ is taken as is.
    let native = Perturbation {
        noise: 0.5,
        ..Default::default()
    }
    .apply(d.view(), p.view())
    .unwrap();
    assert_eq!(native.scale, 1.0);
    let (_, sd) = mean_std(&(&native.positions - &p).iter().cloned().collect::<Vec<_>>());
    assert!((sd / 0.5 - 1.0).abs() < 0.04, "std {sd}");
}

#[test]
fn unit_steps_uses_the_original_mean_step() {
    // A slower query repeats frames (steps of 0); the scale must still be
    // the original traversal's mean step.
    let p = line(100, 3.0);
    let d = Array2::<f32>::zeros((100, 1));
    let out = Perturbation {
        offset: [1.0, 0.0],
        speed: 0.25,
        unit: Unit::Steps,
        ..Default::default()
    }
    .apply(d.view(), p.view())
    .unwrap();
    assert_eq!(out.scale, 3.0);
    assert_eq!(out.positions[[0, 0]], 3.0);
}

#[test]
fn unit_steps_needs_moving_positions() {
    let p = Array2::from_elem((10, 2), 1.0);
    let d = Array2::<f32>::zeros((10, 3));
    let e = Perturbation {
        noise: 1.0,
        unit: Unit::Steps,
        ..Default::default()
    }
    .apply(d.view(), p.view())
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("unit = steps") && e.contains("mean step is 0"),
        "{e}"
    );
}

#[test]
fn validate_names_the_field_and_value() {
    let cases: Vec<(Perturbation, &str)> = vec![
        (
            Perturbation {
                noise: -1.0,
                ..Default::default()
            },
            "noise = -1",
        ),
        (
            Perturbation {
                noise: f64::NAN,
                ..Default::default()
            },
            "noise = NaN",
        ),
        (
            Perturbation {
                drift: -0.5,
                ..Default::default()
            },
            "drift = -0.5",
        ),
        (
            Perturbation {
                offset: [0.0, f64::INFINITY],
                ..Default::default()
            },
            "offset = [0, inf]",
        ),
        (
            Perturbation {
                speed: 0.0,
                ..Default::default()
            },
            "speed = 0",
        ),
        (
            Perturbation {
                speed_variation: 1.5,
                ..Default::default()
            },
            "speed_variation = 1.5",
        ),
        (
            Perturbation {
                speed_period: -3.0,
                ..Default::default()
            },
            "speed_period = -3",
        ),
    ];
    for (p, needle) in cases {
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains(needle), "{e:?} should contain {needle:?}");
    }
    assert!(Perturbation::default().validate().is_ok());
}

#[test]
fn apply_rejects_bad_inputs() {
    let (d, p) = route(10);
    let pert = Perturbation::default();
    let e = pert
        .apply(
            d.select(Axis(0), &(0..9).collect::<Vec<_>>()).view(),
            p.view(),
        )
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("9 descriptor rows") && e.contains("10 rows"),
        "{e}"
    );
    let mut bad = p.clone();
    bad[[4, 1]] = f64::NAN;
    let e = pert.apply(d.view(), bad.view()).unwrap_err().to_string();
    assert!(e.contains("row 4") && e.contains("NaN"), "{e}");
    let three = Array2::<f64>::zeros((10, 3));
    let e = pert.apply(d.view(), three.view()).unwrap_err().to_string();
    assert!(e.contains("[10, 3]"), "{e}");
    let e = Perturbation {
        noise: -2.0,
        ..Default::default()
    }
    .apply(d.view(), p.view())
    .unwrap_err()
    .to_string();
    assert!(e.contains("noise = -2"), "{e}");
}

#[test]
fn perturb_positions_keeps_frames_and_follows_rng() {
    let (_, p) = route(200);
    let pert = Perturbation {
        noise: 0.2,
        drift: 0.05,
        offset: [1.0, 1.0],
        speed: 3.0, // ignored: no resampling here
        ..Default::default()
    };
    let a = pert.perturb_positions(p.view(), &mut StdRng::seed_from_u64(1));
    let b = pert.perturb_positions(p.view(), &mut StdRng::seed_from_u64(1));
    let c = pert.perturb_positions(p.view(), &mut StdRng::seed_from_u64(2));
    assert_eq!(a.dim(), p.dim());
    assert_eq!(a, b);
    assert_ne!(a, c);
    // Without drift the mean shift is the offset (noise averages out).
    let no_drift = Perturbation { drift: 0.0, ..pert };
    let n = no_drift.perturb_positions(p.view(), &mut StdRng::seed_from_u64(1));
    let shift: Array1<f64> = (&n - &p).mean_axis(Axis(0)).unwrap();
    assert!(
        (shift[0] - 1.0).abs() < 0.06 && (shift[1] - 1.0).abs() < 0.06,
        "{shift}"
    );
    assert_ne!(n, a, "the drift was applied");
    let steps = Perturbation {
        offset: [1.0, 0.0],
        unit: Unit::Steps,
        ..Default::default()
    };
    let q = line(10, 4.0);
    let moved = steps.perturb_positions(q.view(), &mut StdRng::seed_from_u64(0));
    assert_eq!(moved[[3, 0]], q[[3, 0]] + 4.0);
}

#[test]
fn serde_round_trip_and_defaults() {
    let p = Perturbation {
        noise: 1.5,
        unit: Unit::Steps,
        seed: 42,
        ..Default::default()
    };
    let json = serde_json::to_string(&p).unwrap();
    assert!(json.contains("\"unit\":\"steps\""), "{json}");
    let back: Perturbation = serde_json::from_str(&json).unwrap();
    assert_eq!(back, p);
    let partial: Perturbation = serde_json::from_str(r#"{"drift": 0.1}"#).unwrap();
    assert_eq!(
        partial,
        Perturbation {
            drift: 0.1,
            ..Default::default()
        }
    );
    assert!(serde_json::from_str::<Perturbation>(r#"{"sigma": 1}"#).is_err());
    assert_eq!("steps".parse::<Unit>().unwrap(), Unit::Steps);
    let e = "metres".parse::<Unit>().unwrap_err().to_string();
    assert!(e.contains("unit = metres"), "{e}");
}

/// Pieces play every frame once, start mid-route, jump `pieces − 1` times
/// where a piece starts, and are the same for the same seed.
#[test]
fn pieces_play_every_frame_once_out_of_order() {
    for (n, pieces) in [(10, 2), (50, 4), (7, 7), (200, 8)] {
        for seed in 0..20u64 {
            let mut rng = StdRng::seed_from_u64(seed);
            let (rows, jumps) = piece_rows(n, pieces, &mut rng).unwrap();
            let mut sorted = rows.clone();
            sorted.sort_unstable();
            assert_eq!(
                sorted,
                (0..n).collect::<Vec<_>>(),
                "n {n} pieces {pieces} seed {seed}"
            );
            assert_ne!(rows[0], 0, "starts mid-route: {rows:?}");
            assert_eq!(jumps.len(), pieces - 1);
            // Inside a piece the frames run on; each jump breaks the run.
            for i in 1..n {
                let breaks = rows[i] != rows[i - 1] + 1;
                assert_eq!(
                    breaks,
                    jumps.contains(&i),
                    "row {i} of {rows:?}, jumps {jumps:?}"
                );
            }
            let again = piece_rows(n, pieces, &mut StdRng::seed_from_u64(seed)).unwrap();
            assert_eq!(again, (rows, jumps));
        }
    }
    let (rows, jumps) = piece_rows(5, 1, &mut StdRng::seed_from_u64(0)).unwrap();
    assert_eq!((rows, jumps), ((0..5).collect(), Vec::new()));
    for bad in [0, 6] {
        let e = piece_rows(5, bad, &mut StdRng::seed_from_u64(0))
            .unwrap_err()
            .to_string();
        assert!(e.contains("pieces") && e.contains(&bad.to_string()), "{e}");
    }
}

/// `apply` cuts last: descriptors, positions and the map to original
/// frames stay paired, and the other models' draws are those without pieces.
#[test]
fn apply_cuts_the_perturbed_query_into_pieces_last() {
    let n = 40;
    let d = Array2::from_shape_fn((n, 3), |(t, k)| (t * 10 + k) as f32);
    let xy = Array2::from_shape_fn((n, 2), |(t, c)| if c == 0 { t as f64 } else { 0.0 });
    let base = Perturbation {
        noise: 0.3,
        seed: 5,
        ..Perturbation::default()
    };
    let whole = base.apply(d.view(), xy.view()).unwrap();
    let cut = Perturbation {
        pieces: 3,
        ..base.clone()
    }
    .apply(d.view(), xy.view())
    .unwrap();
    assert!(!Perturbation {
        pieces: 3,
        ..Perturbation::default()
    }
    .is_identity());
    assert_eq!(cut.jumps.len(), 2);
    for (i, &f) in cut.frames.iter().enumerate() {
        assert_eq!(cut.descriptors.row(i), d.row(f));
        assert_eq!(cut.true_positions.row(i), xy.row(f));
        // The noise each frame got is the one it gets without pieces.
        assert_eq!(cut.positions.row(i), whole.positions.row(f));
    }
}
