//! Adam and reduce-on-plateau, written out so that their state can be saved
//! in a checkpoint and a run resumed exactly.
//!
//! [`Adam`] follows `torch.optim.Adam` (L2 weight decay added to the
//! gradient, bias-corrected moments, `eps` added after the square root);
//! [`Plateau`] follows `torch.optim.lr_scheduler.ReduceLROnPlateau` with
//! `threshold_mode = "rel"`, `cooldown = 0`, `eps = 1e-8`.

use crate::kernels::{self, AdamStep};
use serde::{Deserialize, Serialize};
use tch::Tensor;

/// Adam's hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdamParams {
    /// Learning rate (paper §III-B: 1e-3).
    pub lr: f64,
    /// First-moment decay (PyTorch default 0.9).
    pub beta1: f64,
    /// Second-moment decay (PyTorch default 0.999).
    pub beta2: f64,
    /// Added to the denominator (PyTorch default 1e-8).
    pub eps: f64,
    /// L2 weight decay (paper: 0).
    pub weight_decay: f64,
}

impl Default for AdamParams {
    fn default() -> Self {
        AdamParams {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
        }
    }
}

/// Adam over a named set of parameters.
#[derive(Debug)]
pub struct Adam {
    /// Hyper-parameters; `lr` is changed by the scheduler.
    pub params: AdamParams,
    vars: Vec<(String, Tensor)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
    /// Number of steps taken.
    pub step: u64,
}

impl Adam {
    /// Adam over `vars` (name, trainable tensor), moments at zero.
    pub fn new(mut vars: Vec<(String, Tensor)>, params: AdamParams) -> Self {
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let m = vars.iter().map(|(_, t)| t.zeros_like()).collect();
        let v = vars.iter().map(|(_, t)| t.zeros_like()).collect();
        Adam {
            params,
            vars,
            m,
            v,
            step: 0,
        }
    }

    /// Clears every parameter's gradient.
    pub fn zero_grad(&mut self) {
        for (_, t) in self.vars.iter_mut() {
            t.zero_grad();
        }
    }

    /// One update from the gradients currently stored in the parameters
    /// (after `loss.backward()`). The gradient buffers serve as scratch
    /// space and hold no gradient afterwards: clear them with
    /// [`Adam::zero_grad`] before the next backward pass, as always.
    pub fn step(&mut self) {
        let grads: Vec<Tensor> = self.vars.iter().map(|(_, v)| v.grad()).collect();
        self.update(grads);
    }

    /// Back-propagates `loss` to the parameters and takes one step, without
    /// storing gradients in them: the gradients come back from the autograd
    /// engine as fresh tensors, so there is no `zero_grad` fill before and
    /// no accumulation into `.grad` during the backward pass (on SPL's 20M
    /// parameters each is a full pass over 80 MB).
    pub fn backward_step(&mut self, loss: &Tensor) {
        let vars: Vec<&Tensor> = self.vars.iter().map(|(_, v)| v).collect();
        let grads = Tensor::run_backward(&[loss], &vars, false, false);
        self.update(grads);
    }

    /// One step from gradients given by name (every name one of the
    /// parameters'; a parameter without one is not updated), e.g. from a
    /// hand-written backward pass. The gradients are only read when the
    /// single-pass update applies, else used as scratch space.
    ///
    /// # Panics
    /// On a name that is not a parameter's.
    pub fn step_with(&mut self, mut grads: Vec<(String, Tensor)>) {
        let mut ordered: Vec<Tensor> = self.vars.iter().map(|_| Tensor::new()).collect();
        for (name, g) in grads.drain(..) {
            let k = self
                .vars
                .binary_search_by(|(n, _)| n.as_str().cmp(&name))
                .unwrap_or_else(|_| panic!("Adam::step_with: no parameter {name}"));
            ordered[k] = g;
        }
        self.update(ordered);
    }

    /// The update from one gradient per parameter (undefined: no gradient,
    /// skipped). Contiguous float32 CPU tensors (every parameter of a CPU
    /// model, without weight decay) take one pass over parameter, moments
    /// and gradient ([`crate::kernels::adam_update`]); others take libtorch
    /// ops in place, the gradient used as scratch space.
    fn update(&mut self, grads: Vec<Tensor>) {
        self.step += 1;
        let fused = self.params.weight_decay == 0.0;
        self.update_with(grads, fused);
    }

    /// [`Adam::update`] after the step count was advanced, the single-pass
    /// update allowed or not.
    fn update_with(&mut self, grads: Vec<Tensor>, fused: bool) {
        let p = self.params;
        let t = self.step as i32;
        let bc1 = 1.0 - p.beta1.powi(t);
        let bc2 = 1.0 - p.beta2.powi(t);
        let consts = AdamStep {
            w1: (1.0 - p.beta1) as f32,
            w2: (1.0 - p.beta2) as f32,
            eps: (p.eps * bc2.sqrt()) as f32,
            scale: (-bc1 / (p.lr * bc2.sqrt())) as f32,
        };
        tch::no_grad(|| {
            for (i, ((_, var), mut g)) in self.vars.iter_mut().zip(grads).enumerate() {
                if !g.defined() {
                    continue;
                }
                if fused && kernels::adam_update(var, &self.m[i], &self.v[i], &g, consts) {
                    continue;
                }
                if p.weight_decay != 0.0 {
                    g = &g + &*var * p.weight_decay;
                }
                // In place, in the gradient's buffer: 18 passes over the
                // parameter's size instead of ~27 with temporaries (Adam is
                // memory-bound; on a 20M-parameter SPL the out-of-place
                // form cost more than the forward and backward passes).
                // m ← β1·m + (1−β1)·g (PyTorch's lerp form)
                let _ = self.m[i].lerp_(&g, 1.0 - p.beta1);
                // v ← β2·v + (1−β2)·g², as v + (1−β2)·(g² − v)
                let _ = g.square_();
                let _ = self.v[i].lerp_(&g, 1.0 - p.beta2);
                // p ← p − (lr/bc1)·m / (√v/√bc2 + eps)
                //   = p + m / ((√v + eps·√bc2) · (−bc1 / (lr·√bc2)))
                let _ = self.v[i].sqrt_out(&g);
                let _ = g.g_add_scalar_(p.eps * bc2.sqrt());
                let _ = g.g_mul_scalar_(-bc1 / (p.lr * bc2.sqrt()));
                let _ = var.addcdiv_(&self.m[i], &g);
            }
        });
    }

    /// The moments as named tensors (`m.<name>`, `v.<name>`), for a checkpoint.
    pub fn state_tensors(&self) -> Vec<(String, Tensor)> {
        let mut out = Vec::new();
        for (i, (n, _)) in self.vars.iter().enumerate() {
            out.push((format!("m.{n}"), self.m[i].shallow_clone()));
            out.push((format!("v.{n}"), self.v[i].shallow_clone()));
        }
        out
    }

    /// Restores the moments saved by [`Adam::state_tensors`]; returns the
    /// name of the first missing or mis-shaped tensor as an error.
    pub fn load_state(
        &mut self,
        named: &std::collections::HashMap<String, Tensor>,
        step: u64,
    ) -> Result<(), String> {
        tch::no_grad(|| {
            for (i, (n, var)) in self.vars.iter().enumerate() {
                for (prefix, dst) in [("m", &mut self.m[i]), ("v", &mut self.v[i])] {
                    let key = format!("{prefix}.{n}");
                    let src = named.get(&key).ok_or_else(|| key.clone())?;
                    if src.size() != var.size() {
                        return Err(key);
                    }
                    dst.copy_(src);
                }
            }
            Ok(())
        })?;
        self.step = step;
        Ok(())
    }
}

/// Reduce-on-plateau hyper-parameters (defaults as DeepSeqSLAM's training script).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlateauParams {
    /// Monitored quantity is maximised (`true`, top-1 accuracy) or minimised (loss).
    pub maximize: bool,
    /// Multiplier on a plateau (0.1).
    pub factor: f64,
    /// Epochs without improvement before reducing (100).
    pub patience: u64,
    /// Lower bound on the learning rate (1e-6).
    pub min_lr: f64,
    /// Relative improvement that counts (PyTorch default 1e-4).
    pub threshold: f64,
}

impl Default for PlateauParams {
    fn default() -> Self {
        PlateauParams {
            maximize: true,
            factor: 0.1,
            patience: 100,
            min_lr: 1e-6,
            threshold: 1e-4,
        }
    }
}

/// Reduce-on-plateau state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Plateau {
    /// Hyper-parameters.
    pub params: PlateauParams,
    /// Best monitored value so far (`None` before the first epoch).
    pub best: Option<f64>,
    /// Epochs since the last improvement.
    pub bad_epochs: u64,
}

impl Plateau {
    /// A fresh scheduler.
    pub fn new(params: PlateauParams) -> Self {
        Plateau {
            params,
            best: None,
            bad_epochs: 0,
        }
    }

    /// Records one epoch's monitored value; returns the new learning rate.
    pub fn step(&mut self, metric: f64, lr: f64) -> f64 {
        let p = self.params;
        let better = match self.best {
            None => true,
            Some(b) if p.maximize => metric > b * (1.0 + p.threshold) || (b <= 0.0 && metric > b),
            Some(b) => metric < b * (1.0 - p.threshold),
        };
        if better {
            self.best = Some(metric);
            self.bad_epochs = 0;
        } else {
            self.bad_epochs += 1;
        }
        if self.bad_epochs > p.patience {
            self.bad_epochs = 0;
            let new = (lr * p.factor).max(p.min_lr);
            if lr - new > 1e-8 {
                return new;
            }
        }
        lr
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plateau_reduces_after_patience_and_stops_at_min_lr() {
        let mut s = Plateau::new(PlateauParams {
            patience: 2,
            ..Default::default()
        });
        let mut lr = 1e-3;
        let mut lrs = vec![];
        for m in [0.5, 0.5, 0.5, 0.5, 0.6, 0.6, 0.6, 0.6] {
            lr = s.step(m, lr);
            lrs.push(lr);
        }
        // Best at epoch 0; epochs 1, 2, 3 bad → reduce at the 3rd bad epoch.
        assert!(
            (lrs[2] - 1e-3).abs() < 1e-12 && (lrs[3] - 1e-4).abs() < 1e-12,
            "{lrs:?}"
        );
        // 0.6 improves, then three bad epochs → 1e-5.
        assert!((lrs[7] - 1e-5).abs() < 1e-12, "{lrs:?}");
        let mut lr = 2e-6;
        s.bad_epochs = 5;
        lr = s.step(0.0, lr);
        assert!((lr - 1e-6).abs() < 1e-15);
        s.bad_epochs = 5;
        assert_eq!(s.step(0.0, 1e-6), 1e-6);
    }

    #[test]
    fn adam_first_step_moves_each_weight_by_lr_against_its_gradient_sign() {
        let x = Tensor::from_slice(&[1.0f32, -2.0, 3.0]).set_requires_grad(true);
        let mut opt = Adam::new(vec![("x".into(), x.shallow_clone())], AdamParams::default());
        let loss = (&x * Tensor::from_slice(&[2.0f32, 3.0, -4.0])).sum(None);
        loss.backward();
        opt.step();
        let v: Vec<f32> = Vec::try_from(&x.detach()).unwrap();
        // Step 1: m̂ = g, v̂ = g², update = lr·g/|g| (up to eps).
        assert!((v[0] - (1.0 - 1e-3)).abs() < 1e-6, "{v:?}");
        assert!((v[1] - (-2.0 - 1e-3)).abs() < 1e-6, "{v:?}");
        assert!((v[2] - (3.0 + 1e-3)).abs() < 1e-6, "{v:?}");
    }

    #[test]
    fn single_pass_update_agrees_with_the_libtorch_ops_over_several_steps() {
        use tch::{Device, Kind};
        tch::manual_seed(11);
        // Sizes on both sides of the threshold for splitting across threads.
        let start: Vec<Tensor> = [[300i64, 70], [1, 5], [4096, 33]]
            .iter()
            .map(|s| Tensor::randn(*s, (Kind::Float, Device::Cpu)))
            .collect();
        let params = AdamParams {
            lr: 0.01,
            ..Default::default()
        };
        let make = || {
            let vars = start.iter().enumerate();
            Adam::new(
                vars.map(|(k, t)| (format!("p{k}"), t.copy())).collect(),
                params,
            )
        };
        let (mut fused, mut ops) = (make(), make());
        for step in 0..6 {
            let grads: Vec<Tensor> = start
                .iter()
                .map(|t| t.randn_like() * (0.5 + step as f64))
                .collect();
            fused.step += 1;
            fused.update_with(grads.iter().map(|g| g.copy()).collect(), true);
            ops.step += 1;
            ops.update_with(grads, false);
        }
        let close = |a: &Tensor, b: &Tensor, what: &str| {
            let scale = b.abs().max().double_value(&[]).max(1.0);
            let d = (a - b).abs().max().double_value(&[]);
            assert!(d <= 1e-6 * scale, "{what} differs by {d} (scale {scale})");
        };
        for k in 0..start.len() {
            close(&fused.vars[k].1, &ops.vars[k].1, "parameter");
            close(&fused.m[k], &ops.m[k], "m");
            close(&fused.v[k], &ops.v[k], "v");
            assert!(
                !fused.vars[k].1.equal(&start[k]),
                "parameter {k} not updated"
            );
        }
    }

    #[test]
    fn backward_step_equals_backward_then_step_and_textbook_adam() {
        let start = [0.5f32, -1.5, 2.0, 0.25];
        let c = Tensor::from_slice(&[1.0f32, -3.0, 0.5, 2.0]);
        let params = AdamParams {
            lr: 0.05,
            weight_decay: 0.1,
            ..Default::default()
        };
        let run = |fused: bool| {
            let x = Tensor::from_slice(&start).set_requires_grad(true);
            let mut opt = Adam::new(vec![("x".into(), x.shallow_clone())], params);
            for _ in 0..5 {
                // loss = Σ c·x², gradient 2·c·x
                let loss = (&x * &x * &c).sum(None);
                if fused {
                    opt.backward_step(&loss);
                } else {
                    opt.zero_grad();
                    loss.backward();
                    opt.step();
                }
            }
            Vec::<f32>::try_from(&x.detach()).unwrap()
        };
        let (a, b) = (run(true), run(false));
        assert_eq!(a, b);
        // torch.optim.Adam's update, in f64.
        let cs = [1.0f64, -3.0, 0.5, 2.0];
        for k in 0..4 {
            let (mut x, mut m, mut v) = (start[k] as f64, 0.0, 0.0);
            for t in 1..=5 {
                let g = 2.0 * cs[k] * x + params.weight_decay * x;
                m = 0.9 * m + 0.1 * g;
                v = 0.999 * v + 0.001 * g * g;
                let bc1 = 1.0 - 0.9f64.powi(t);
                let bc2 = 1.0 - 0.999f64.powi(t);
                x -= params.lr / bc1 * m / ((v / bc2).sqrt() + params.eps);
            }
            assert!((a[k] as f64 - x).abs() < 1e-6, "x[{k}] = {} vs {x}", a[k]);
        }
    }
}
