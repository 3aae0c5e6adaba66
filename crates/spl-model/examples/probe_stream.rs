//! Streaming latency (`Streamer::push`, Nordland-size model: 3,567 places)
//! and the parts of one push (development aid).
//!
//! usage: probe_stream [threads] [frames]
use spl_model::network::Frames;
use spl_model::{Config, Model, ScoreKind, Streamer};
use std::time::Instant;
use tch::{nn, Device, Kind, Tensor};

fn main() {
    let threads = std::env::args().nth(1).map(|s| s.parse().unwrap());
    let n: i64 = std::env::args().nth(2).map_or(600, |s| s.parse().unwrap());
    let (_, rt) = spl_torch::init(spl_torch::DeviceChoice::Cpu, threads).unwrap();
    let o = (Kind::Float, Device::Cpu);
    tch::manual_seed(0);
    let d = Tensor::randn([n, 4096], o);
    let d = &d / d.norm_scalaropt_dim(2, [1], true);
    let f = Frames {
        descriptors: Some(d),
        positions: Some(Tensor::randn([n, 2], o) * 500.0),
        n: n as usize,
    };
    let vs = nn::VarStore::new(Device::Cpu);
    let m = Model::new(
        &vs.root(),
        Config {
            n_places: 3567,
            ..Config::default()
        },
    )
    .unwrap();
    let frames: Vec<Frames> = (0..f.n).map(|i| f.narrow(i, 1)).collect();
    let mut st = Streamer::new(&m, 10, ScoreKind::Softmax).unwrap();
    let mut lat = Vec::new();
    for fr in &frames {
        let t = Instant::now();
        if st.push(fr).unwrap().is_some() {
            lat.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    let warm = &mut lat[50..];
    warm.sort_by(|a, b| a.total_cmp(b));
    println!(
        "threads {}: push mean {:.3} ms, median {:.3} ms over {} frames",
        rt.threads,
        warm.iter().sum::<f64>() / warm.len() as f64,
        warm[warm.len() / 2],
        warm.len()
    );
    let time = |name: &str, f: &dyn Fn() -> Tensor| {
        let _ = f();
        let mut v: Vec<f64> = (0..200)
            .map(|_| {
                let t = Instant::now();
                let _ = f();
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        v.sort_by(|a, b| a.total_cmp(b));
        println!("  {name}: median {:.3} ms", v[100]);
    };
    let fz = m.frozen_input_weights();
    tch::no_grad(|| {
        let fr = &frames[0];
        time("frame gates (both per-frame products)", &|| {
            m.frame_gates_frozen(fr, &fz).first
        });
        let w1 = m.first.w_ih.contiguous();
        let x = Tensor::cat(
            &[
                fr.descriptors.as_ref().unwrap(),
                fr.positions.as_ref().unwrap(),
            ],
            1,
        );
        time("  env GEMV [1×4098]·[4098×2048]", &|| {
            x.linear(&w1, None::<Tensor>)
        });
        let both = Tensor::cat(
            &[
                m.first.w_ih.narrow(1, 0, 4096),
                m.spl.as_ref().unwrap().w_ih.narrow(1, 512, 4096),
            ],
            0,
        )
        .contiguous();
        let dd = fr.descriptors.as_ref().unwrap();
        time("  both as one GEMV [1×4096]·[4096×4096]", &|| {
            dd.linear(&both, None::<Tensor>)
        });
        let h = Tensor::randn([10, 512], o);
        let g = Tensor::randn([10, 2048], o);
        let w_t = m.first.w_hh.tr().contiguous();
        time(
            "recurrent addmm [10×512]·[512×2048] (×3 per push)",
            &|| g.addmm(&h, &w_t),
        );
        let h1 = Tensor::randn([1, 512], o);
        time("head [1×512]·[512×3567] + softmax + max", &|| {
            h1.apply(&m.head)
                .softmax(1, Kind::Float)
                .max_dim(1, false)
                .0
        });
        // Cold-cache GEMVs: cycle through 4 copies of the stacked weights
        // (as a stream does: 87 MB per push does not stay in cache).
        for kind in [Kind::Float, Kind::BFloat16, Kind::Half] {
            let ws: Vec<Tensor> = (0..4).map(|_| both.to_kind(kind).copy()).collect();
            let x = dd.to_kind(kind);
            let _ = x.linear(&ws[0], None::<Tensor>);
            let t = Instant::now();
            for k in 0..40 {
                let _ = x.linear(&ws[k % 4], None::<Tensor>);
            }
            println!(
                "  cold GEMV [1×4096]·[4096×4096] {kind:?}: {:.3} ms",
                t.elapsed().as_secs_f64() * 1e3 / 40.0
            );
        }
        let big = Tensor::randn([64 << 20], o);
        let t = Instant::now();
        let s = big.sum(Kind::Float);
        let el = t.elapsed().as_secs_f64();
        println!(
            "  memory read bandwidth (sum over 256 MB): {:.1} GB/s ({})",
            0.256 / el,
            s.double_value(&[]).is_finite()
        );
    });
}
