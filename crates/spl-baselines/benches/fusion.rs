//! Per-frame latency of the streaming fusion filter (issue 17's goal: under
//! 1 ms per frame on 3,576 reference places, median).
//!
//! `cargo bench -p spl-baselines --bench fusion [-- --places N --dim D --frames F --similarity-dims K,K]`
//!
//! A synthetic route (each dimension a sinusoid of its own frequency, the
//! query the route with noise, positions on a line with noise): the filter's
//! work does not depend on what the descriptors show, only on their number
//! and dimension. Timed per frame, on one thread: `step` (similarities of
//! the query to every place, then the filter) and `step_similarity` (the
//! filter given the similarities; exact, then in each subspace of
//! `--similarity-dims`, default 256 and 512, with the best 64 places exact),
//! with positions (the full bank) and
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

/// Places computed again exactly with a subspace (the library's default).
const RESCORE: usize = 64;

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
    let dims: Vec<Option<usize>> = std::iter::once(None)
        .chain(arg_list("--similarity-dims").into_iter().map(Some))
        .collect();
    let mut fits = Vec::new();
    for with_positions in [true, false] {
        for (given_similarity, dim) in
            std::iter::once((true, None)).chain(dims.iter().map(|&d| (false, d)))
        {
            let t0 = Instant::now();
            let mut f = FusionParams::new()
                .similarity_dim(dim)
                .rescore(RESCORE)
                .check()
                .expect("defaults are valid")
                .filter(r.view(), with_positions.then(|| rp.view()))
                .expect("filter builds");
            if dim.is_some() && with_positions {
                fits.push((dim, t0.elapsed().as_secs_f64()));
            }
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
            let what = match (given_similarity, dim) {
                (true, _) => "filter (similarities given)".to_string(),
                (false, None) => "similarities (exact) + filter".to_string(),
                (false, Some(k)) => {
                    format!("similarities ({k}-d subspace, best {RESCORE} exact) + filter")
                }
            };
            println!(
                "| {} | {} | {} | {:.3} | {:.3} |",
                if with_positions {
                    "descriptors + positions"
                } else {
                    "descriptors only"
                },
                f.n_models(),
                what,
                quantile(&mut times.clone(), 0.5),
                quantile(&mut times, 0.9)
            );
        }
    }
    println!();
    for (dim, secs) in fits {
        println!(
            "Fitting the {}-d subspace on the reference: {secs:.2} s (once, when the filter is built).",
            dim.unwrap_or(0)
        );
    }
}

/// A comma-separated list of numbers after `name` (empty if absent).
fn arg_list(name: &str) -> Vec<usize> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(|v| {
            v.split(',')
                .map(|x| {
                    x.parse()
                        .unwrap_or_else(|_| panic!("{name} {x}: not a number"))
                })
                .collect()
        })
        .unwrap_or_else(|| vec![256, 512])
}
