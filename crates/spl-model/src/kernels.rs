//! Single-pass CPU loops over float32 tensor buffers, where a chain of
//! libtorch ops would stream the same memory many times: Adam's update.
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
}
