//! Benchmark of the SPL network (run by `scripts/bench-model.sh`).
//!
//! Descriptors are real-like: grey images resized to 128×32 and
//! patch-normalised over 8×8 patches (4,096-d), then L2-normalised — Gardens
//! Point day_right (200 frames) and Nordland summer (3,576 frames) from the
//! offline mirror. The 35,768-frame route repeats Nordland ten times with
//! small noise (for inference timing only). Writes the descriptors as `.npy`
//! into the folder given as the first argument (for the PyTorch side) and
//! prints one JSON object per measurement.

use ndarray::Array2;
use spl_model::localize::{best_matches, score_traversal};
use spl_model::network::Frames;
use spl_model::{Config, Engine, ScoreKind, Streamer, TrainParams, Trainer};
use std::path::PathBuf;
use std::time::Instant;
use tch::Device;

fn descriptors(files: &[PathBuf]) -> Array2<f32> {
    let (w, h) = (128u32, 32u32);
    let mut out = Array2::<f32>::zeros((files.len(), (w * h) as usize));
    for (i, p) in files.iter().enumerate() {
        let img = image::open(p)
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
            .to_luma8();
        let small = image::imageops::resize(&img, w, h, image::imageops::FilterType::Triangle);
        for py in (0..h).step_by(8) {
            for px in (0..w).step_by(8) {
                let vals: Vec<f32> = (0..64)
                    .map(|k| small.get_pixel(px + k % 8, py + k / 8)[0] as f32)
                    .collect();
                let m = vals.iter().sum::<f32>() / 64.0;
                let sd = (vals.iter().map(|v| (v - m).powi(2)).sum::<f32>() / 63.0).sqrt();
                for k in 0..64u32 {
                    let v = if sd > 0.0 {
                        (vals[k as usize] - m) / sd
                    } else {
                        0.0
                    };
                    out[[i, ((py + k / 8) * w + px + k % 8) as usize]] = v;
                }
            }
        }
    }
    spl_core::l2_normalize_rows(out.view())
}

fn frames(d: &Array2<f32>) -> Frames {
    let n = d.nrows();
    let pos: Array2<f32> = Array2::from_shape_fn((n, 2), |(t, a)| {
        let x = t as f32 / n as f32;
        if a == 0 {
            500.0 * (x - 0.5)
        } else {
            500.0 * (6.0 * x).sin()
        }
    });
    Frames {
        descriptors: Some(spl_model::checkpoint::array_to_tensor(d.view())),
        positions: Some(spl_model::checkpoint::array_to_tensor(pos.view())),
        n,
    }
}

/// A trainer on `d` after one warm-up epoch.
fn trainer(d: &Array2<f32>, engine: Engine) -> Trainer {
    let cfg = Config {
        descriptor_dim: d.ncols(),
        n_places: d.nrows() - 9,
        ..Config::default()
    };
    let p = TrainParams {
        engine,
        ..TrainParams::default()
    };
    let mut t = Trainer::new(cfg, p, frames(d), Device::Cpu).unwrap();
    t.epoch(); // warm-up
    t
}

fn epochs(name: &str, d: &Array2<f32>, engine: Engine, n_epochs: usize) {
    let n = d.nrows();
    let mut t = trainer(d, engine);
    let mut secs = vec![];
    let cpu0 = process_cpu_seconds();
    for _ in 0..n_epochs {
        secs.push(t.epoch().seconds);
    }
    let cpu = (process_cpu_seconds() - cpu0) / n_epochs as f64;
    let mean = secs.iter().sum::<f64>() / secs.len() as f64;
    println!(
        "{}",
        serde_json::json!({"what": "epoch", "data": name, "frames": n, "windows": n - 9, "engine": engine, "epochs": n_epochs, "seconds_per_epoch": mean, "cpu_seconds_per_epoch": cpu, "all": secs})
    );
}

/// Epochs of two engines interleaved in one process (A/B timing on a shared
/// machine: a change of load hits both alike); prints each one's least and
/// median wall and CPU seconds per epoch.
fn interleaved(name: &str, d: &Array2<f32>, engines: [Engine; 2], rounds: usize) {
    let mut ts = engines.map(|e| trainer(d, e));
    let (mut wall, mut cpu) = ([vec![], vec![]], [vec![], vec![]]);
    for _ in 0..rounds {
        for (k, t) in ts.iter_mut().enumerate() {
            let c0 = process_cpu_seconds();
            wall[k].push(t.epoch().seconds);
            cpu[k].push(process_cpu_seconds() - c0);
        }
    }
    let stats = |v: &[f64]| {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        serde_json::json!({"min": s[0], "median": s[s.len() / 2], "all": v})
    };
    for k in 0..2 {
        println!(
            "{}",
            serde_json::json!({"what": "interleaved epochs", "data": name, "engine": engines[k], "rounds": rounds, "wall": stats(&wall[k]), "cpu": stats(&cpu[k])})
        );
    }
}

/// CPU time of this process so far (user + system, all threads), from
/// `/proc/self/stat` (clock ticks of 10 ms). On a machine shared with other
/// jobs it does not count the time spent waiting for a core, so with one
/// thread it is a steadier measure of the work than wall time.
fn process_cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the command name (which is in parentheses), from the
    // state: utime is the 12th, stime the 13th.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok());
    match (tick(11), tick(12)) {
        (Some(u), Some(s)) => (u + s) / 100.0,
        _ => f64::NAN,
    }
}

fn main() {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .expect("usage: bench OUT_DIR [epochs_gp epochs_nl]"),
    );
    let e_gp: usize = std::env::args().nth(2).map_or(5, |s| s.parse().unwrap());
    let e_nl: usize = std::env::args().nth(3).map_or(2, |s| s.parse().unwrap());
    let (_, rt) = spl_torch::init(spl_torch::DeviceChoice::Cpu, None).unwrap();
    println!("{}", serde_json::json!({"what": "runtime", "runtime": rt}));
    let mirror = spl_core::data_mirror().expect("offline data mirror not found (SPL_DATA_MIRROR)");
    let gp_files: Vec<PathBuf> = (0..200)
        .map(|i| mirror.join(format!("gardens_point/day_right/Image{i:03}.jpg")))
        .collect();
    let nl_files: Vec<PathBuf> = (1..=3576)
        .map(|i| mirror.join(format!("nordland_64x32/summer/images-{:05}.png", i * 10)))
        .collect();
    let t0 = Instant::now();
    let gp = descriptors(&gp_files);
    let nl = descriptors(&nl_files);
    eprintln!("descriptors in {:.1} s", t0.elapsed().as_secs_f64());
    std::fs::create_dir_all(&out).unwrap();
    spl_core::npy::write_f32(&out.join("gp.npy"), &gp).unwrap();
    spl_core::npy::write_f32(&out.join("nl.npy"), &nl).unwrap();

    // SPL_BENCH_ENGINES (e.g. `fast,fast-autograd`) picks the engines timed;
    // SPL_BENCH_EPOCHS_ONLY stops after the epochs (for A/B rounds).
    let engines: Vec<Engine> = match std::env::var("SPL_BENCH_ENGINES") {
        Ok(list) => list
            .split(',')
            .map(|e| clap::ValueEnum::from_str(e, true).expect("SPL_BENCH_ENGINES"))
            .collect(),
        Err(_) => vec![Engine::Fast, Engine::Reference],
    };
    // SPL_BENCH_INTERLEAVE=ROUNDS: the first two engines' epochs
    // interleaved instead (EPOCHS_NL rounds at Nordland size), then stop.
    if let Ok(rounds) = std::env::var("SPL_BENCH_INTERLEAVE") {
        let pair = [engines[0], engines[1]];
        interleaved("gardens_point", &gp, pair, rounds.parse().unwrap());
        interleaved("nordland", &nl, pair, e_nl);
        return;
    }
    for &engine in &engines {
        epochs("gardens_point", &gp, engine, e_gp);
    }
    for &engine in &engines {
        epochs("nordland", &nl, engine, e_nl);
    }
    if std::env::var_os("SPL_BENCH_EPOCHS_ONLY").is_some() {
        return;
    }

    // Inference and streaming with a Nordland-size model (weights as
    // initialised: the cost does not depend on their values).
    tch::manual_seed(0);
    let vs = tch::nn::VarStore::new(Device::Cpu);
    let cfg = Config {
        descriptor_dim: 4096,
        n_places: 3576 - 9,
        ..Config::default()
    };
    let model = spl_model::Model::new(&vs.root(), cfg).unwrap();
    let f = frames(&nl);
    let _ = score_traversal(&model, &f.narrow(0, 100), 10, ScoreKind::Softmax, 1024).unwrap();
    let t = Instant::now();
    let s = score_traversal(&model, &f, 10, ScoreKind::Softmax, 1024).unwrap();
    let el = t.elapsed().as_secs_f64();
    assert_eq!(s.dim(), (3576, 3576));
    println!(
        "{}",
        serde_json::json!({"what": "inference", "query_frames": 3576, "places": 3567, "output": "full score matrix", "seconds": el})
    );

    let mut st = Streamer::new(&model, 10, ScoreKind::Softmax).unwrap();
    let mut lat = spl_model::localize::StreamStats::default();
    for i in 0..f.n {
        if let Some(m) = st.push(&f.narrow(i, 1)).unwrap() {
            lat.add(m.latency_s);
        }
    }
    println!(
        "{}",
        serde_json::json!({"what": "streaming", "places": 3567, "summary": lat.summary()})
    );

    // 35,768-frame route, 35,759 places: best match per query (the full
    // matrix would take 5 GB).
    let big_n = 35_768;
    let mut big = Array2::<f32>::zeros((big_n, 4096));
    let mut x: u64 = 1;
    for i in 0..big_n {
        let src = nl.row(i % 3576);
        let mut row = big.row_mut(i);
        for (k, v) in row.iter_mut().enumerate() {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let noise = ((x >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.004;
            *v = src[k] + noise;
        }
    }
    let big = spl_core::l2_normalize_rows(big.view());
    drop(vs);
    let vs = tch::nn::VarStore::new(Device::Cpu);
    let cfg = Config {
        descriptor_dim: 4096,
        n_places: big_n - 9,
        ..Config::default()
    };
    let model = spl_model::Model::new(&vs.root(), cfg).unwrap();
    let f = frames(&big);
    let t = Instant::now();
    let b = best_matches(&model, &f, 10, ScoreKind::Softmax, 1024).unwrap();
    let el = t.elapsed().as_secs_f64();
    assert_eq!(b.len(), big_n);
    println!(
        "{}",
        serde_json::json!({"what": "inference", "query_frames": big_n, "places": big_n - 9, "output": "best match per query", "seconds": el})
    );
}
