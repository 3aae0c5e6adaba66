//! Single-pass CPU loops over float32 tensor buffers, where a chain of
//! libtorch ops would stream the same memory many times: Adam's update and
//! the LSTM cell's backward step.
//!
//! This module is spl-model's one use of `unsafe`: libtorch offers no safe
//! view of a tensor's buffer as a Rust slice, so [`with_f32`] takes the data
//! pointers of tensors it has checked (CPU, float32, contiguous, mutable
//! buffers disjoint from every other buffer) and hands slices of them to a
//! closure. It is private to this module and every closure passed to it
//! does arithmetic on the slices only, so no tensor is reached through
//! another handle while its slice is alive.
#![allow(unsafe_code)]

use std::ops::Range;
use tch::{Device, Kind, Tensor};

/// Elements below which a loop runs on the calling thread only.
const PARALLEL_MIN: usize = 1 << 16;

/// The address range of a checked tensor's buffer.
struct Buf {
    ptr: *mut f32,
    len: usize,
}

impl Buf {
    /// `t`'s buffer, when it is a contiguous float32 CPU tensor.
    fn of(t: &Tensor) -> Option<Buf> {
        if !t.defined()
            || t.device() != Device::Cpu
            || t.kind() != Kind::Float
            || !t.is_contiguous()
        {
            return None;
        }
        let len = t.numel();
        let ptr = t.data_ptr() as *mut f32;
        if len > 0 && (ptr.is_null() || !ptr.is_aligned()) {
            return None;
        }
        Some(Buf { ptr, len })
    }

    fn addresses(&self) -> Range<usize> {
        let a = self.ptr as usize;
        a..a + self.len * std::mem::size_of::<f32>()
    }

    fn overlaps(&self, other: &Buf) -> bool {
        let (a, b) = (self.addresses(), other.addresses());
        a.start < b.end && b.start < a.end
    }
}

/// Runs `f` on the buffers of `muts` (writable) and `reads` (read-only) as
/// slices; `None` (and `f` not run) unless every tensor is a contiguous
/// float32 CPU tensor and no writable buffer overlaps any other buffer.
fn with_f32<const M: usize, const R: usize, T>(
    muts: [&Tensor; M],
    reads: [&Tensor; R],
    f: impl FnOnce([&mut [f32]; M], [&[f32]; R]) -> T,
) -> Option<T> {
    let mb: Vec<Buf> = muts.iter().map(|t| Buf::of(t)).collect::<Option<_>>()?;
    let rb: Vec<Buf> = reads.iter().map(|t| Buf::of(t)).collect::<Option<_>>()?;
    for (k, m) in mb.iter().enumerate() {
        if mb[k + 1..].iter().chain(&rb).any(|o| m.overlaps(o)) {
            return None;
        }
    }
    // SAFETY: every buffer is that of a live, contiguous float32 CPU tensor
    // borrowed for this whole call, so its storage stays allocated, and
    // holds `len` initialised, aligned f32 values. Writable buffers overlap
    // no other buffer handed out here (checked above), read-only ones are
    // only read, and the closures of this module touch no tensor through
    // another handle while the slices live; the slices cannot outlive `f`
    // (its signature does not let them escape).
    let m: [&mut [f32]; M] = std::array::from_fn(|k| unsafe { slice_of(&mb[k]) });
    let r: [&[f32]; R] = std::array::from_fn(|k| -> &[f32] { unsafe { slice_of(&rb[k]) } });
    Some(f(m, r))
}

/// The slice over a checked buffer.
///
/// # Safety
/// `b` must come from [`Buf::of`] on a tensor that stays alive, unresized
/// and untouched through any other handle for `'a`, and the slice must not
/// alias a live mutable slice.
unsafe fn slice_of<'a>(b: &Buf) -> &'a mut [f32] {
    if b.len == 0 {
        return &mut [];
    }
    // SAFETY: as the caller guarantees.
    unsafe { std::slice::from_raw_parts_mut(b.ptr, b.len) }
}

/// libtorch's intra-op thread count, for loops large enough to split.
fn threads_for(len: usize) -> usize {
    if len < PARALLEL_MIN {
        1
    } else {
        (tch::get_num_threads().max(1) as usize).min(len / (PARALLEL_MIN / 2))
    }
}

/// Splits rows `0..rows` into `parts` near-equal runs, in elements of a
/// buffer with `width` values per row.
fn row_runs(rows: usize, parts: usize, width: usize) -> Vec<usize> {
    let per = rows.div_ceil(parts.max(1));
    (0..rows)
        .step_by(per.max(1))
        .map(|r| per.min(rows - r) * width)
        .collect()
}

/// Splits `s` into consecutive pieces of the given lengths.
fn split_mut<'a>(mut s: &'a mut [f32], lens: &[usize]) -> Vec<&'a mut [f32]> {
    lens.iter()
        .map(|&n| {
            let (a, b) = std::mem::take(&mut s).split_at_mut(n);
            s = b;
            a
        })
        .collect()
}

/// Splits `s` into consecutive pieces of the given lengths.
fn split<'a>(mut s: &'a [f32], lens: &[usize]) -> Vec<&'a [f32]> {
    lens.iter()
        .map(|&n| {
            let (a, b) = s.split_at(n);
            s = b;
            a
        })
        .collect()
}

/// Adam's constants for one step, in float32 as libtorch's kernels use them.
#[derive(Clone, Copy)]
pub(crate) struct AdamStep {
    /// `1 − β1`.
    pub w1: f32,
    /// `1 − β2`.
    pub w2: f32,
    /// `eps·√bc2`.
    pub eps: f32,
    /// `−bc1 / (lr·√bc2)`.
    pub scale: f32,
}

/// One Adam update in one pass over the buffers (read 4, write 3):
/// `m ← m + w1·(g − m)`, `v ← v + w2·(g² − v)`,
/// `p ← p + m / ((√v + eps)·scale)` — the same arithmetic, in the same order,
/// as the in-place libtorch ops of `Adam::update`. Returns `false` (nothing
/// changed) unless all four are contiguous float32 CPU tensors of one size
/// with separate buffers.
pub(crate) fn adam_update(p: &Tensor, m: &Tensor, v: &Tensor, g: &Tensor, c: AdamStep) -> bool {
    let n = p.numel();
    if m.numel() != n || v.numel() != n || g.numel() != n {
        return false;
    }
    with_f32([p, m, v], [g], |[p, m, v], [g]| {
        let t = threads_for(n);
        if t <= 1 {
            adam_run(p, m, v, g, c);
            return;
        }
        let lens = row_runs(n, t, 1);
        std::thread::scope(|s| {
            let parts = split_mut(p, &lens)
                .into_iter()
                .zip(split_mut(m, &lens))
                .zip(split_mut(v, &lens))
                .zip(split(g, &lens));
            for (((p, m), v), g) in parts {
                s.spawn(move || adam_run(p, m, v, g, c));
            }
        });
    })
    .is_some()
}

#[inline(always)]
fn adam_body(p: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32], c: AdamStep) {
    let n = p.len();
    let (m, v, g) = (&mut m[..n], &mut v[..n], &g[..n]);
    for k in 0..n {
        let gk = g[k];
        let mk = m[k] + c.w1 * (gk - m[k]);
        let vk = v[k] + c.w2 * (gk * gk - v[k]);
        m[k] = mk;
        v[k] = vk;
        p[k] += mk / ((vk.sqrt() + c.eps) * c.scale);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn adam_avx2(p: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32], c: AdamStep) {
    adam_body(p, m, v, g, c)
}

/// [`adam_body`] with 8-wide vectors where the CPU has them (no FMA: the
/// results are the same bits either way).
fn adam_run(p: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32], c: AdamStep) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { adam_avx2(p, m, v, g, c) };
    }
    adam_body(p, m, v, g, c)
}

/// The LSTM cell's backward step over a batch `[B × H]`, in one pass.
///
/// `gates` `[B × 4H]` holds the step's activations `i, f, g, o` and is
/// overwritten with the gradient of the loss with respect to the
/// pre-activations; `tc` is `tanh(c)` of the step, `c_prev` the previous
/// cell state (`None` at the first step, whose state is zero: the `f`
/// gradient is then 0), `dh` the gradient reaching `h`. `dc` holds the
/// gradient reaching `c` from the next step (zeros at the last step) and is
/// replaced by the one for the previous step (`dc·f`). Returns `false`
/// (nothing changed) for tensors other than contiguous float32 CPU ones of
/// these shapes.
pub(crate) fn lstm_cell_backward(
    gates: &Tensor,
    tc: &Tensor,
    c_prev: Option<&Tensor>,
    dh: &Tensor,
    dc: &Tensor,
) -> bool {
    let s = tc.size();
    let (rows, h) = match s.as_slice() {
        [b, h] => (*b as usize, *h as usize),
        _ => return false,
    };
    let n = rows * h;
    // (At the first step `tc` stands in for the unused previous state.)
    let first = c_prev.is_none();
    let c_prev = c_prev.unwrap_or(tc);
    if gates.numel() != 4 * n || dh.numel() != n || dc.numel() != n || c_prev.numel() != n {
        return false;
    }
    // (At the first step a zero factor drops the `f` gradient: a factor
    // rather than a branch keeps the loop straight-line.)
    let keep_f = if first { 0.0 } else { 1.0 };
    with_f32([gates, dc], [tc, c_prev, dh], |[ga, dc], [tc, cp, dh]| {
        let t = threads_for(4 * n);
        let wide = row_runs(rows, t, 4 * h);
        let narrow = row_runs(rows, t, h);
        let parts = split_mut(ga, &wide)
            .into_iter()
            .zip(split_mut(dc, &narrow))
            .zip(split(tc, &narrow))
            .zip(split(cp, &narrow))
            .zip(split(dh, &narrow));
        std::thread::scope(|sc| {
            for ((((gates, dc), tc), cp), dh) in parts {
                let part = CellRows {
                    gates,
                    dc,
                    tc,
                    cp,
                    dh,
                    h,
                    keep_f,
                };
                if t <= 1 {
                    cell_backward_run(part);
                } else {
                    sc.spawn(move || cell_backward_run(part));
                }
            }
        });
    })
    .is_some()
}

/// Rows of one cell backward step (see [`lstm_cell_backward`]).
struct CellRows<'a> {
    gates: &'a mut [f32],
    dc: &'a mut [f32],
    tc: &'a [f32],
    cp: &'a [f32],
    dh: &'a [f32],
    h: usize,
    /// 0 at the first step (no `f` gradient), else 1.
    keep_f: f32,
}

#[inline(always)]
fn cell_backward_body(x: CellRows) {
    let h = x.h;
    for (r, row) in x.gates.chunks_exact_mut(4 * h).enumerate() {
        let span = r * h..(r + 1) * h;
        let dc = &mut x.dc[span.clone()];
        let (tc, cp, dh) = (&x.tc[span.clone()], &x.cp[span.clone()], &x.dh[span]);
        let (gi, rest) = row.split_at_mut(h);
        let (gf, rest) = rest.split_at_mut(h);
        let (gg, go) = rest.split_at_mut(h);
        let go = &mut go[..h];
        for j in 0..h {
            let (i, f, g, o) = (gi[j], gf[j], gg[j], go[j]);
            let (t, d) = (tc[j], dh[j]);
            let c = dc[j] + d * o * (1.0 - t * t);
            go[j] = d * t * (o * (1.0 - o));
            gi[j] = c * g * (i * (1.0 - i));
            gg[j] = c * i * (1.0 - g * g);
            gf[j] = c * cp[j] * (f * (1.0 - f)) * x.keep_f;
            dc[j] = c * f;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn cell_backward_avx2(x: CellRows) {
    cell_backward_body(x)
}

fn cell_backward_run(x: CellRows) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { cell_backward_avx2(x) };
    }
    cell_backward_body(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    const C: AdamStep = AdamStep {
        w1: 0.1,
        w2: 0.001,
        eps: 1e-8,
        scale: -1e3,
    };

    fn t(n: i64) -> Tensor {
        Tensor::randn([n], (Kind::Float, Device::Cpu))
    }

    #[test]
    fn adam_update_refuses_other_kinds_layouts_sizes_and_shared_buffers() {
        let (p, m, v, g) = (t(64), t(64), t(64), t(64));
        let before = p.copy();
        let strided = Tensor::randn([64, 2], (Kind::Float, Device::Cpu)).select(1, 0);
        assert!(!adam_update(&strided, &m, &v, &g, C));
        assert!(!adam_update(&p.to_kind(Kind::Double), &m, &v, &g, C));
        assert!(!adam_update(&p, &t(63), &v, &g, C));
        assert!(!adam_update(&p, &m, &v, &p.shallow_clone(), C));
        assert!(!adam_update(&p, &m, &m.shallow_clone(), &g, C));
        assert!(p.equal(&before), "a refused update changed the parameter");
        assert!(adam_update(&p, &m, &v, &g, C));
        assert!(!p.equal(&before));
    }

    #[test]
    fn cell_backward_refuses_mismatched_shapes() {
        let (b, h) = (3, 4);
        let z = |r: i64, c: i64| Tensor::zeros([r, c], (Kind::Float, Device::Cpu));
        assert!(!lstm_cell_backward(
            &z(b, 3 * h),
            &z(b, h),
            None,
            &z(b, h),
            &z(b, h)
        ));
        assert!(!lstm_cell_backward(
            &z(b, 4 * h),
            &z(b, h),
            None,
            &z(b, h - 1),
            &z(b, h)
        ));
        assert!(lstm_cell_backward(
            &z(b, 4 * h),
            &z(b, h),
            None,
            &z(b, h),
            &z(b, h)
        ));
    }
}
