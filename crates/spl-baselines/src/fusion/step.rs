//! One model's frame (prediction by its speed kernel, update by vision and
//! position) and the small numeric helpers of the filter's steps.

/// z-scores of one query's similarities over the places.
pub(super) fn z_scores(s: &[f32]) -> Vec<f64> {
    standardise(s.iter().map(|&v| v as f64).collect())
}

/// `v` minus its mean, over its standard deviation (minus its mean alone
/// when it is constant).
pub(super) fn standardise(mut v: Vec<f64>) -> Vec<f64> {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|&x| (x - mean).powi(2)).sum::<f64>() / n;
    let sd = var.sqrt();
    let inv = if sd > 0.0 { 1.0 / sd } else { 0.0 };
    v.iter_mut().for_each(|x| *x = (*x - mean) * inv);
    v
}

/// `Σ x` in eight float32 lanes (which the compiler vectorises; a plain
/// `sum` of floats must keep its order and does not), added up in float64.
fn sum8(x: &[f32]) -> f64 {
    let mut acc = [0f32; 8];
    let chunks = x.chunks_exact(8);
    let rest: f64 = chunks.remainder().iter().map(|&v| v as f64).sum();
    for c in chunks {
        for (a, v) in acc.iter_mut().zip(c) {
            *a += v;
        }
    }
    acc.iter().map(|&a| a as f64).sum::<f64>() + rest
}

/// One model's frame: prediction and update of its belief, in one pass.
pub(super) struct Step<'a> {
    /// The speed's step distribution.
    pub(super) kernel: &'a [(usize, f64)],
    /// The odometry density of each move, `[(D + 1) × N]` (move-major).
    pub(super) odometry: Option<&'a [f32]>,
    /// `(jump probability, density of the positions after a jump)`; `None`
    /// on the first frame, whose prediction is the prior itself.
    pub(super) jump: Option<(f64, f64)>,
    pub(super) vision: Option<&'a [f32]>,
    pub(super) position: Option<&'a [f32]>,
}

impl Step<'_> {
    /// `pred(j) = (1 − jump)·Σ_d belief(j − d)·a(d)·g_d(j − d) + jump/N·u`
    /// (`a` the speed kernel, `g_d` the odometry density of move `d`, 1
    /// without odometry, `u` the density after a jump; moves past the last
    /// place stay there), then `belief ∝ pred · vision · position`. Returns
    /// the normaliser `Σ pred · vision · position`.
    pub(super) fn run(&self, bel: &mut [f32], pred: &mut [f32]) -> f64 {
        let n = bel.len();
        match self.jump {
            None => pred.copy_from_slice(bel),
            Some((jump, mass)) => {
                pred.fill((jump / n as f64 * mass) as f32);
                for &(d, w) in self.kernel {
                    let w = (w * (1.0 - jump)) as f32;
                    let d = d.min(n - 1);
                    let (head, tail) = bel.split_at(n - d);
                    match self.odometry {
                        None => {
                            for (p, &b) in pred[d..].iter_mut().zip(head) {
                                *p += w * b;
                            }
                            if d > 0 {
                                pred[n - 1] += w * tail.iter().sum::<f32>();
                            }
                        }
                        Some(g) => {
                            let g = &g[d * n..(d + 1) * n];
                            for ((p, &b), &gi) in pred[d..].iter_mut().zip(head).zip(&g[..n - d]) {
                                *p += w * b * gi;
                            }
                            if d > 0 {
                                let t: f32 = tail.iter().zip(&g[n - d..]).map(|(b, g)| b * g).sum();
                                pred[n - 1] += w * t;
                            }
                        }
                    }
                }
            }
        }
        let mut c = 0.0f64;
        match (self.vision, self.position) {
            (Some(v), Some(p)) => {
                for (((b, &q), &v), &p) in bel.iter_mut().zip(pred.iter()).zip(v).zip(p) {
                    *b = q * v * p;
                }
            }
            (Some(f), None) | (None, Some(f)) => {
                for ((b, &q), &f) in bel.iter_mut().zip(pred.iter()).zip(f) {
                    *b = q * f;
                }
            }
            (None, None) => bel.copy_from_slice(pred),
        }
        c += sum8(bel);
        if c > 0.0 && c.is_finite() {
            let inv = (1.0 / c) as f32;
            bel.iter_mut().for_each(|b| *b *= inv);
        }
        c
    }
}

/// The step distribution of speed `v`: `⌊v⌋` with `1 − frac`, `⌈v⌉` with
/// `frac`, each spreading `blur` to each neighbour (a step below 0 is 0).
pub(super) fn step_kernel(v: f64, blur: f64) -> Vec<(usize, f64)> {
    let f = v.floor();
    let frac = v - f;
    let mut acc: Vec<(usize, f64)> = Vec::new();
    let mut add = |d: i64, w: f64| {
        let d = d.max(0) as usize;
        match acc.iter_mut().find(|(s, _)| *s == d) {
            Some(e) => e.1 += w,
            None => acc.push((d, w)),
        }
    };
    for (d, w) in [(f as i64, 1.0 - frac), (f as i64 + 1, frac)] {
        if w <= 0.0 {
            continue;
        }
        add(d - 1, w * blur);
        add(d, w * (1.0 - 2.0 * blur));
        add(d + 1, w * blur);
    }
    acc.retain(|e| e.1 > 0.0);
    acc.sort_by_key(|e| e.0);
    acc
}
