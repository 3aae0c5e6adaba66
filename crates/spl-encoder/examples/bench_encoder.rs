//! Encoder throughput: images/s of the full VGG16-NetVLAD forward at 224×224
//! for several batch sizes and precisions, on real images (preprocessing
//! excluded, as in the PyTorch side of `scripts/bench-encoder.sh`).
//!
//! Usage: bench_encoder WEIGHTS.json IMAGE_DIR [REPEATS]
//! Prints one JSON line per (precision, batch size).

use spl_encoder::preprocess::load_batch;
use spl_encoder::{extract, weights, Precision, Resize};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (w, dir) = (&args[1], &args[2]);
    let repeats: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(3);
    let (device, rt) = spl_torch::init(spl_torch::DeviceChoice::Cpu, None).unwrap();
    let images = extract::list_images(std::path::Path::new(dir)).unwrap();
    for precision in [Precision::Fp32, Precision::Bf16] {
        let mut l = weights::load(std::path::Path::new(w), device).unwrap();
        if precision == Precision::Bf16 {
            l.encoder.trunk_to_bf16_channels_last();
        }
        for bs in [1usize, 8, 16] {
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
