//! The backward pass of a product with a column slice of a weight, against
//! the alternatives (development aid; why `Lstm::input_product` pads the
//! input instead of slicing `spl.weight_ih_l0` while training).
//!
//! usage: probe_bwd [threads]
use std::time::Instant;
use tch::{Device, Kind, Tensor};

fn main() {
    let threads = std::env::args().nth(1).map(|s| s.parse().unwrap());
    spl_torch::init(spl_torch::DeviceChoice::Cpu, threads).unwrap();
    let o = (Kind::Float, Device::Cpu);
    // Gardens Point sizes: 200 frames, 4,096-d descriptors, 512 units.
    let x = Tensor::randn([200, 4096], o);
    let r = Tensor::randn([200, 2048], o);
    let w = Tensor::randn([2048, 4096], o).set_requires_grad(true);
    let w2 = Tensor::randn([2048, 4608], o).set_requires_grad(true);
    let run = |name: &str, f: &dyn Fn() -> Tensor, vars: &[&Tensor]| {
        let (mut best_f, mut best_b) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..6 {
            for v in vars {
                v.shallow_clone().zero_grad();
            }
            let t = Instant::now();
            let y = f();
            let t1 = t.elapsed().as_secs_f64() * 1e3;
            (y * &r).sum(Kind::Float).backward();
            let t2 = t.elapsed().as_secs_f64() * 1e3;
            best_f = best_f.min(t1);
            best_b = best_b.min(t2 - t1);
        }
        println!("{name}: forward {best_f:.1} ms, backward {best_b:.1} ms (best of 6)");
    };
    run(
        "x · W[2048×4096]ᵀ (whole weight)",
        &|| x.linear(&w, None::<Tensor>),
        &[&w],
    );
    run(
        "x · W[:, 512..4608]ᵀ (column slice, narrow)",
        &|| x.linear(&w2.narrow(1, 512, 4096), None::<Tensor>),
        &[&w2],
    );
    run(
        "x · W[:, 512..4608]ᵀ (column slice, split_with_sizes)",
        &|| x.linear(&w2.split_with_sizes([512, 4096], 1)[1], None::<Tensor>),
        &[&w2],
    );
    let xz = Tensor::cat(&[&Tensor::zeros([200, 512], o), &x], 1);
    run(
        "[0 ; x] · W[2048×4608]ᵀ (zero-padded input, whole weight)",
        &|| xz.linear(&w2, None::<Tensor>),
        &[&w2],
    );
}
