//! Encoder throughput: images/s of the full VGG16-NetVLAD forward at 224×224
//! for several batch sizes and precisions, on real images (preprocessing
//! excluded, as in the PyTorch side of `scripts/bench-encoder.sh`).
//!
//! Usage: bench_encoder WEIGHTS.json IMAGE_DIR [REPEATS] [BATCHES] [PRECISIONS]
//!
//! BATCHES and PRECISIONS are comma-separated (default `1,8,16` and
//! `fp32,bf16`). Prints first one JSON line `{"cpu": …}` with the CPU's model
//! and the instruction sets that decide which kernels run (bf16 is fast only
//! with AMX or AVX512-BF16), and what `--precision auto` picks on it, then
//! `{"normalisation": …}`: the weights' input normalisation as this crate
//! applies it (channel order, scale, mean, std: the one description the
//! PyTorch side reads), then one JSON line per (precision, batch size).

use spl_encoder::preprocess::{load_batch, InputNorm, IMAGENET_MEAN, IMAGENET_STD};
use spl_encoder::{resolve_precision, weights, Precision, PrecisionChoice, Resize};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: bench_encoder WEIGHTS.json IMAGE_DIR [REPEATS] [BATCHES] [PRECISIONS]");
        std::process::exit(2);
    }
    let (w, dir) = (&args[1], &args[2]);
    let repeats: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(3);
    let batches: Vec<usize> = args
        .get(4)
        .map_or("1,8,16", String::as_str)
        .split(',')
        .map(|s| s.trim().parse().expect("BATCHES: comma-separated sizes"))
        .collect();
    let precisions: Vec<Precision> = args
        .get(5)
        .map_or("fp32,bf16", String::as_str)
        .split(',')
        .map(|s| match s.trim() {
            "fp32" => Precision::Fp32,
            "bf16" => Precision::Bf16,
            other => panic!("PRECISIONS: fp32 or bf16, not {other:?}"),
        })
        .collect();
    let (device, rt) = spl_torch::init(spl_torch::DeviceChoice::Cpu, None).unwrap();
    let auto = resolve_precision(PrecisionChoice::Auto, false, &rt.cpu);
    println!(
        "{}",
        serde_json::json!({
            "cpu": rt.cpu,
            "summary": rt.cpu.summary(),
            "fast_bf16": rt.cpu.flags.fast_bf16(),
            "auto": auto.reason,
        })
    );
    eprintln!("bench_encoder: CPU {}; {}", rt.cpu.summary(), auto.reason);
    let manifest = weights::load(std::path::Path::new(w), device)
        .unwrap()
        .manifest;
    println!(
        "{}",
        serde_json::json!({ "normalisation": normalisation(&manifest.input) })
    );
    let images = spl_core::images::list_images(std::path::Path::new(dir)).unwrap();
    for precision in precisions {
        let mut l = weights::load(std::path::Path::new(w), device).unwrap();
        if precision == Precision::Bf16 {
            l.encoder.trunk_to_bf16_channels_last();
        }
        for &bs in &batches {
            assert!(
                bs <= images.len(),
                "batch {bs}: only {} images",
                images.len()
            );
            let x = load_batch(&images[..bs], Resize::default(), &l.manifest.input, None).unwrap();
            let _ = tch::no_grad(|| l.encoder.forward_with(&x, precision)); // warm-up
            let t = Instant::now();
            for _ in 0..repeats {
                let y = tch::no_grad(|| l.encoder.forward_with(&x, precision));
                assert_eq!(y.size()[0], bs as i64);
            }
            let s = t.elapsed().as_secs_f64();
            println!(
                "{{\"impl\": \"spl (tch {}, libtorch {})\", \"precision\": \"{:?}\", \"batch\": {bs}, \"images_per_s\": {:.3}, \"threads\": {}}}",
                rt.tch_version,
                rt.libtorch_version.as_deref().unwrap_or("?"),
                precision,
                (bs * repeats) as f64 / s,
                rt.threads
            );
        }
    }
}

/// How `norm` maps an 8-bit pixel `p` of channel `c` (in `channels` order)
/// to the network's input: `(p · scale − mean[c]) / std[c]`.
fn normalisation(norm: &InputNorm) -> serde_json::Value {
    match norm {
        InputNorm::ImagenetRgb => serde_json::json!({
            "channels": "rgb", "scale": 1.0 / 255.0, "mean": IMAGENET_MEAN, "std": IMAGENET_STD,
        }),
        InputNorm::CaffeBgr { mean } => serde_json::json!({
            "channels": "bgr", "scale": 1.0, "mean": mean, "std": [1.0, 1.0, 1.0],
        }),
    }
}
