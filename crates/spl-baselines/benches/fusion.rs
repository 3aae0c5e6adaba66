//! Per-frame latency of the streaming fusion filter (issue 17's goal: under
//! 1 ms per frame on 3,576 reference places, median).
//!
//! `cargo bench -p spl-baselines --bench fusion [-- --places N --dim D --frames F]`
//!
//! A synthetic route (each dimension a sinusoid of its own frequency, the
//! query the route with noise, positions on a line with noise): the filter's
//! work does not depend on what the descriptors show, only on their number
//! and dimension. Timed per frame, on one thread: `step` (similarities of
//! the query to every place, then the filter) and `step_similarity` (the
//! filter given the similarities), with positions (the full bank) and
//! without (descriptors only). Prints a Markdown table with the median, the
//! 90th percentile and the bank's size.

use ndarray::Array2;
use spl_baselines::FusionParams;
use std::time::Instant;

fn u(i: u64) -> f64 {
    let mut z = i.wrapping_add(0x9E3779B97F4A7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(|v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name} {v}: not a number"))
        })
        .unwrap_or(default)
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let n = arg("--places", 3576);
    let dim = arg("--dim", 4096);
    let frames = arg("--frames", 300);
    let r = Array2::from_shape_fn((n, dim), |(t, k)| {
        let w = 0.01 + 0.2 * u(7_000 + k as u64);
        (w * t as f64 + std::f64::consts::TAU * u(9_000 + k as u64)).sin() as f32
    });
    let q = Array2::from_shape_fn((frames, dim), |(t, k)| {
        r[[t, k]] + (0.5 * (u((1 << 40) + (t * dim + k) as u64) - 0.5)) as f32
    });
    let rp = Array2::from_shape_fn((n, 2), |(t, a)| if a == 0 { t as f64 } else { 0.0 });
    let qp = Array2::from_shape_fn((frames, 2), |(t, a)| {
        rp[[t, a]] + 3.0 * (u((1 << 50) + (2 * t + a) as u64) - 0.5)
    });
    let fusion = FusionParams::new().check().expect("defaults are valid");
    let sims: Vec<Vec<f32>> = {
        let rn = spl_core::l2_normalize_rows(r.view());
        (0..frames)
            .map(|t| {
                let row = q.row(t);
                let norm = row.dot(&row).sqrt();
                rn.rows().into_iter().map(|x| x.dot(&row) / norm).collect()
            })
            .collect()
    };
    println!(
        "fusion filter, {n} places × {dim}-d, {frames} query frames, one thread; {} cores,{}",
        std::thread::available_parallelism().map_or(0, |p| p.get()),
        std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|c| c
                .lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l[l.find(':').map_or(0, |i| i + 1)..].to_string()))
            .unwrap_or_default()
    );
    println!();
    println!("| mode | models | what is timed | median ms/frame | p90 ms/frame |");
    println!("|---|---:|---|---:|---:|");
    for with_positions in [true, false] {
        for given_similarity in [true, false] {
            let mut f = fusion
                .filter(r.view(), with_positions.then(|| rp.view()))
                .expect("filter builds");
            let mut times = Vec::with_capacity(frames);
            for t in 0..frames {
                let pos = with_positions.then(|| [qp[[t, 0]], qp[[t, 1]]]);
                let t0 = Instant::now();
                let st = if given_similarity {
                    f.step_similarity(Some(&sims[t]), pos)
                } else {
                    f.step(q.row(t).as_slice().expect("contiguous"), pos)
                }
                .expect("step");
                times.push(t0.elapsed().as_secs_f64() * 1e3);
                std::hint::black_box(st);
            }
            println!(
                "| {} | {} | {} | {:.3} | {:.3} |",
                if with_positions {
                    "descriptors + positions"
                } else {
                    "descriptors only"
                },
                f.n_models(),
                if given_similarity {
                    "filter (similarities given)"
                } else {
                    "similarities + filter"
                },
                quantile(&mut times.clone(), 0.5),
                quantile(&mut times, 0.9)
            );
        }
    }
}
