//! Where the time of a training epoch goes (development aid for
//! docs/benchmarks/model.md; a streaming step's parts: `probe_stream`).
//!
//! usage: probe [frames] [reps] [threads]   (frames 200 = Gardens Point size)
use spl_model::network::{Frames, Windows};
use spl_model::optim::{Adam, AdamParams};
use spl_model::{Config, Model};
use std::time::Instant;
use tch::{nn, Device, Kind, Tensor};

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn main() {
    let arg = |i: usize, d: i64| std::env::args().nth(i).map_or(d, |s| s.parse().unwrap());
    let n = arg(1, 200);
    let reps = arg(2, 3) as usize;
    let threads = std::env::args().nth(3).map(|s| s.parse().unwrap());
    let (_, rt) = spl_torch::init(spl_torch::DeviceChoice::Cpu, threads).unwrap();
    eprintln!("threads {}", rt.threads);
    tch::manual_seed(0);
    let d = Tensor::randn([n, 4096], (Kind::Float, Device::Cpu));
    let d = &d / d.norm_scalaropt_dim(2, [1], true);
    let f = Frames {
        descriptors: Some(d),
        positions: Some(Tensor::randn([n, 2], (Kind::Float, Device::Cpu)) * 500.0),
        n: n as usize,
    };
    let p = n - 9;
    let vs = nn::VarStore::new(Device::Cpu);
    let m = Model::new(
        &vs.root(),
        Config {
            n_places: p as usize,
            ..Config::default()
        },
    )
    .unwrap();
    let w = Windows::Range {
        first: 0,
        count: p as usize,
    };
    let labels = Tensor::arange(p, (Kind::Int64, Device::Cpu));
    let mut opt = Adam::new(vs.variables().into_iter().collect(), AdamParams::default());
    let mut ws = spl_model::Workspace::default();
    for rep in 0..reps {
        let t = Instant::now();
        opt.zero_grad();
        let t_zero = ms(t);
        let t = Instant::now();
        let g = m.frame_gates(&f);
        let t_gates = ms(t);
        let t = Instant::now();
        let l = m.windows_forward(&g, &w, 10);
        let t_rec = ms(t);
        let t = Instant::now();
        let loss = l.cross_entropy_for_logits(&labels);
        let t_ce = ms(t);
        let t = Instant::now();
        loss.backward();
        let t_bwd = ms(t);
        let t = Instant::now();
        opt.step();
        let t_adam = ms(t);
        // The trainer's form: gradients straight from the engine.
        let t = Instant::now();
        let g = m.frame_gates(&f);
        let loss = m
            .windows_forward(&g, &w, 10)
            .cross_entropy_for_logits(&labels);
        opt.backward_step(&loss);
        let t_fused = ms(t);
        println!("rep {rep}: fast forward + backward_step {t_fused:.1} ms");
        // The trainer's form on the CPU: the hand-written backward pass.
        let t = Instant::now();
        let s = m.loss_and_grads(&f, &w, 10, &labels, &mut ws).unwrap();
        let t_hand = ms(t);
        let t = Instant::now();
        opt.step_with(s.grads);
        let t_step = ms(t);
        println!("rep {rep}: hand-written forward + backward {t_hand:.1} ms, Adam {t_step:.1} ms");
        let t = Instant::now();
        opt.zero_grad();
        let lr = m
            .forward_reference(&f, &w, 10)
            .cross_entropy_for_logits(&labels);
        let t_rf = ms(t);
        let t = Instant::now();
        lr.backward();
        let t_rb = ms(t);
        println!(
            "rep {rep}: fast zero {t_zero:.1} gates {t_gates:.1} rec+head {t_rec:.1} ce {t_ce:.1} bwd {t_bwd:.1} adam {t_adam:.1} | total {:.1} ms || ref fwd {t_rf:.1} bwd {t_rb:.1} (+adam) total {:.1} ms",
            t_zero + t_gates + t_rec + t_ce + t_bwd + t_adam,
            t_rf + t_rb + t_adam + t_zero
        );
    }

    // The backward pass in parts: the per-frame products alone, and the
    // recurrence + head on detached (leaf) gate tables.
    for rep in 0..reps {
        opt.zero_grad();
        let g = m.frame_gates(&f);
        let r1 = g.first.detach().rand_like();
        let r2 = g.spl.as_ref().unwrap().detach().rand_like();
        let loss =
            (&g.first * &r1).sum(Kind::Float) + (g.spl.as_ref().unwrap() * &r2).sum(Kind::Float);
        let t = Instant::now();
        loss.backward();
        let t_a = ms(t);
        opt.zero_grad();
        let gl = spl_model::network::FrameGates {
            first: g.first.detach().set_requires_grad(true),
            spl: g.spl.as_ref().map(|t| t.detach().set_requires_grad(true)),
        };
        let l = m
            .windows_forward(&gl, &w, 10)
            .cross_entropy_for_logits(&labels);
        let t = Instant::now();
        l.backward();
        let t_b = ms(t);
        println!(
            "rep {rep}: bwd of per-frame products {t_a:.1} ms, of recurrence+head {t_b:.1} ms"
        );
    }

    // Pieces in isolation (no autograd), one step's worth, timed over 20 runs.
    let time = |name: &str, f: &dyn Fn() -> Tensor| {
        let _ = f();
        let t = Instant::now();
        for _ in 0..20 {
            let _ = f();
        }
        println!("  {name}: {:.3} ms", ms(t) / 20.0);
    };
    tch::no_grad(|| {
        let b = p;
        let hh = Tensor::randn([b, 512], (Kind::Float, Device::Cpu));
        let w_t = m.first.w_hh.tr();
        let gates = Tensor::randn([b, 2048], (Kind::Float, Device::Cpu));
        let x = Tensor::cat(
            &[
                f.descriptors.as_ref().unwrap(),
                f.positions.as_ref().unwrap(),
            ],
            1,
        );
        time("input product [N×4098]·[4098×2048]", &|| {
            x.linear(&m.first.w_ih, Some(&m.first.b_ih))
        });
        time("recurrent addmm [B×512]·[512×2048]", &|| {
            gates.addmm(&hh, &w_t)
        });
        let c = Tensor::randn([b, 512], (Kind::Float, Device::Cpu));
        time("cell (chunk, 3 sigmoid, 2 tanh, 3 mul, add)", &|| {
            let g = gates.chunk(4, 1);
            let c2 = g[1].sigmoid() * &c + g[0].sigmoid() * g[2].tanh();
            g[3].sigmoid() * c2.tanh()
        });
        time("head [B×512]·[512×P]", &|| hh.apply(&m.head));
    });
    // Streaming latency and its parts: see examples/probe_stream.rs.
}
