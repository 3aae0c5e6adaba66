//! One LSTM cell's forward and backward in variants (development aid).
//!
//! usage: probe_cell [threads]
use std::time::Instant;
use tch::{Device, Kind, Tensor};

fn v0(gates: &Tensor, c: &Tensor) -> (Tensor, Tensor) {
    let g = gates.chunk(4, 1);
    let c_new = g[1].sigmoid() * c + g[0].sigmoid() * g[2].tanh();
    (g[3].sigmoid() * c_new.tanh(), c_new)
}

fn v1(gates: &Tensor, c: &Tensor) -> (Tensor, Tensor) {
    let h = gates.size()[1] / 4;
    let p = gates.split_with_sizes([2 * h, h, h], 1);
    let if_ = p[0].sigmoid().chunk(2, 1);
    let c_new = (&if_[1] * c).addcmul(&if_[0], &p[1].tanh());
    (p[2].sigmoid() * c_new.tanh(), c_new)
}

fn main() {
    let threads = std::env::args().nth(1).map(|s| s.parse().unwrap());
    spl_torch::init(spl_torch::DeviceChoice::Cpu, threads).unwrap();
    let o = (Kind::Float, Device::Cpu);
    for b in [191i64, 3567] {
        let gates = Tensor::randn([b, 2048], o).set_requires_grad(true);
        let c = Tensor::randn([b, 512], o).set_requires_grad(true);
        let r = Tensor::randn([b, 512], o);
        for (name, f) in [
            (
                "chunk, 3 sigmoid",
                v0 as fn(&Tensor, &Tensor) -> (Tensor, Tensor),
            ),
            ("i|f one sigmoid, addcmul", v1),
        ] {
            let mut best = (f64::INFINITY, f64::INFINITY);
            for _ in 0..10 {
                let t = Instant::now();
                let (h, cn) = f(&gates, &c);
                let t1 = t.elapsed().as_secs_f64() * 1e3;
                ((h + cn) * &r).sum(Kind::Float).backward();
                let t2 = t.elapsed().as_secs_f64() * 1e3;
                best = (best.0.min(t1), best.1.min(t2 - t1));
            }
            let (a, _) = v0(&gates, &c);
            let (bb, _) = v1(&gates, &c);
            let d = (a - bb).abs().max().double_value(&[]);
            println!(
                "B {b} {name}: forward {:.3} ms, backward {:.3} ms (max diff to v0 {d:.1e})",
                best.0, best.1
            );
        }
    }
}
