//! Every `unsafe` kernel of the crate: the AVX2 builds of MCN's fast
//! Walsh–Hadamard transform and column-activity counts, and of VPR's vote
//! accumulation. The crate denies `unsafe_code`; only the functions here
//! allow it, each for the reasons its `SAFETY` comments give.
//!
//! Soundness. A `#[target_feature(enable = "avx2")]` function may only run
//! on a CPU with AVX2, which is why calling one is `unsafe`. None is called
//! from outside this module: each is reached through a safe function here
//! that checks `is_x86_feature_detected!("avx2")` just before the call (and
//! does the work without AVX2, or panics where its inputs are only built for
//! AVX2 CPUs). Inside the kernels every slice access is bounds-checked,
//! except the unaligned 256-bit loads and stores, whose buffers are fixed
//! arrays or exact chunks of the size written, as each `SAFETY` comment says.
//! The AVX2 builds compute the same values as the portable code: integer
//! counts, or the same floating-point operations in the same order.

/// In-place fast Walsh–Hadamard transform of `x` (length a power of two),
/// unnormalised; 8-wide where the CPU has AVX2 (the same sums either way).
/// MCN's Hadamard projection.
#[allow(unsafe_code)]
pub(crate) fn fwht(x: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { fwht_avx2(x) };
    }
    fwht_body(x)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn fwht_avx2(x: &mut [f32]) {
    fwht_body(x)
}

#[inline(always)]
fn fwht_body(x: &mut [f32]) {
    let n = x.len();
    let mut h = 1;
    while h < n {
        for block in x.chunks_exact_mut(2 * h) {
            let (a, b) = block.split_at_mut(h);
            for (a, b) in a.iter_mut().zip(b.iter_mut()) {
                let (u, v) = (*a, *b);
                *a = u + v;
                *b = u - v;
            }
        }
        h *= 2;
    }
}

/// Frames per block of MCN's activity kernels: one byte counter per frame in
/// a 256-bit register, one frame per bit of a `u32` mask.
pub(crate) const LANES: usize = 32;

/// Frames of a group of the bit-sliced kernel: one per bit of a 256-bit
/// register.
pub(crate) const GROUP: usize = 8 * LANES;

const _: () = assert!(LANES == 32, "the bit-lane kernel holds a block in a u32");

/// Whether the AVX2 kernels below run on this CPU.
pub(crate) fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        return true;
    }
    false
}

/// Activities (matching connections) of the columns of `ff` (`n_con` inputs
/// each) on blocks of [`LANES`] frames given as bit masks: bit `j` of
/// `masks[g][b]` is bit `b` of frame `j` of block `g`; writes
/// `out[c·lanes + g·LANES + j]` (`lanes = masks.len()·LANES`).
///
/// Panics on a CPU without AVX2 (the masks are built for AVX2 CPUs only:
/// elsewhere the byte lanes do this work).
#[allow(unsafe_code)]
pub(crate) fn block_activity_masks(ff: &[u16], n_con: usize, masks: &[Vec<u32>], out: &mut [u16]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { block_activity_masks_avx2(ff, n_con, masks, out) };
    }
    let _ = (ff, n_con, masks, out);
    unreachable!("bit masks are built on AVX2 CPUs only")
}

/// Activities of the columns of `ff` (`n_con ≤ 255` inputs each) on one group
/// of [`GROUP`] frames given as 256-bit masks: bit `j` of `wide[b]` is bit `b`
/// of frame `j`; writes `out[c·GROUP + j]`.
///
/// Panics on a CPU without AVX2 (the wide masks are built for AVX2 CPUs
/// only) and where `n_con > 255`.
#[allow(unsafe_code)]
pub(crate) fn group_activity_sliced(ff: &[u16], n_con: usize, wide: &[[u64; 4]], out: &mut [u16]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { group_activity_sliced_avx2(ff, n_con, wide, out) };
    }
    let _ = (ff, n_con, wide, out);
    unreachable!("wide masks are built on AVX2 CPUs only")
}

/// MCN's byte-lane activity kernel (`mcn::activity`) with bit lanes: bit `j` of `masks[g][b]` is bit
/// `b` of frame `j` of block `g`. Each connection spreads its 4-byte frame mask
/// over 32 byte counters (broadcast, byte shuffle, bit test, subtract).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(unsafe_code)]
fn block_activity_masks_avx2(ff: &[u16], n_con: usize, masks: &[Vec<u32>], out: &mut [u16]) {
    use std::arch::x86_64::*;
    // Byte j of a 128-bit half takes byte j / 8 of the mask (the upper half:
    // bytes 2 and 3); it tests bit j % 8.
    let spread = _mm256_setr_epi8(
        0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 2, 2, 2, 2, 2, 2, 2, 2, 3, 3, 3, 3, 3, 3,
        3, 3,
    );
    let bit = _mm256_set1_epi64x(0x8040_2010_0804_0201u64 as i64);
    let lanes = masks.len() * LANES;
    for (col, o) in ff.chunks_exact(n_con).zip(out.chunks_exact_mut(lanes)) {
        for (m, o) in masks.iter().zip(o.chunks_exact_mut(LANES)) {
            let mut total = [0u16; LANES];
            // Byte counters hold up to 255 connections.
            for part in col.chunks(255) {
                let mut acc = _mm256_setzero_si256();
                for &b in part {
                    let v = _mm256_set1_epi32(m[b as usize] as i32);
                    let bytes = _mm256_shuffle_epi8(v, spread);
                    let set = _mm256_cmpeq_epi8(_mm256_and_si256(bytes, bit), bit);
                    acc = _mm256_sub_epi8(acc, set);
                }
                let mut c = [0u8; LANES];
                // SAFETY: `c` holds 32 bytes.
                unsafe { _mm256_storeu_si256(c.as_mut_ptr() as *mut __m256i, acc) };
                for (t, v) in total.iter_mut().zip(c) {
                    *t += v as u16;
                }
            }
            o.copy_from_slice(&total);
        }
    }
}

/// MCN's byte-lane activity kernel for a group of [`GROUP`] frames with bit-sliced
/// counters: each column's counts are 8 bit planes of 256 frames, and each
/// connection adds its 256-frame mask by a ripple-carry over the planes (16
/// vector operations for 256 frames, against 5 per 32 frames spreading masks
/// to bytes); the planes are spread to byte counts once per column.
/// Needs `n_con ≤ 255` (8 planes).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(unsafe_code)]
fn group_activity_sliced_avx2(ff: &[u16], n_con: usize, wide: &[[u64; 4]], out: &mut [u16]) {
    use std::arch::x86_64::*;
    assert!(
        n_con <= u8::MAX as usize,
        "8 bit planes hold 255 connections"
    );
    let spread = _mm256_setr_epi8(
        0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 2, 2, 2, 2, 2, 2, 2, 2, 3, 3, 3, 3, 3, 3,
        3, 3,
    );
    let bit = _mm256_set1_epi64x(0x8040_2010_0804_0201u64 as i64);
    for (col, o) in ff.chunks_exact(n_con).zip(out.chunks_exact_mut(GROUP)) {
        let mut planes = [_mm256_setzero_si256(); 8];
        for &b in col {
            let m = &wide[b as usize];
            // SAFETY: `m` holds 4 u64 = 32 bytes.
            let mut carry = unsafe { _mm256_loadu_si256(m.as_ptr() as *const __m256i) };
            for p in planes.iter_mut() {
                let next = _mm256_and_si256(*p, carry);
                *p = _mm256_xor_si256(*p, carry);
                carry = next;
            }
        }
        let mut words = [[0u32; 8]; 8];
        for (w, p) in words.iter_mut().zip(&planes) {
            // SAFETY: `w` holds 8 u32 = 32 bytes.
            unsafe { _mm256_storeu_si256(w.as_mut_ptr() as *mut __m256i, *p) };
        }
        for (k, o) in o.chunks_exact_mut(LANES).enumerate() {
            let mut acc = _mm256_setzero_si256();
            for (i, w) in words.iter().enumerate() {
                let v = _mm256_set1_epi32(w[k] as i32);
                let set =
                    _mm256_cmpeq_epi8(_mm256_and_si256(_mm256_shuffle_epi8(v, spread), bit), bit);
                acc = _mm256_or_si256(acc, _mm256_and_si256(set, _mm256_set1_epi8(1 << i)));
            }
            let lo = _mm256_cvtepu8_epi16(_mm256_castsi256_si128(acc));
            let hi = _mm256_cvtepu8_epi16(_mm256_extracti128_si256(acc, 1));
            // SAFETY: `o` holds LANES = 32 u16 = 64 bytes.
            unsafe {
                _mm256_storeu_si256(o.as_mut_ptr() as *mut __m256i, lo);
                _mm256_storeu_si256(o.as_mut_ptr().add(16) as *mut __m256i, hi);
            }
        }
    }
}

/// Adds weight `w` to the votes of the frames whose bit is set in `bits` (64
/// frames a word), and marks them voted.
#[inline(always)]
fn vote_body(votes: &mut [f32], seen: &mut [u64], bits: &[u64], w: f64) {
    for ((v, s), &b) in votes.chunks_mut(64).zip(seen.iter_mut()).zip(bits) {
        *s |= b;
        for (lane, v) in v.iter_mut().enumerate() {
            let add = ((b >> lane) & 1) as f64 * w;
            *v = (*v as f64 + add) as f32;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn vote_avx2(votes: &mut [f32], seen: &mut [u64], bits: &[u64], w: f64) {
    vote_body(votes, seen, bits, w)
}

/// VPR's vote accumulation: [`vote_body`], with 4-wide `f64` vectors where the
/// CPU has AVX2 (the same roundings either way).
#[allow(unsafe_code)]
pub(crate) fn vote(votes: &mut [f32], seen: &mut [u64], bits: &[u64], w: f64) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { vote_avx2(votes, seen, bits, w) };
    }
    vote_body(votes, seen, bits, w)
}
