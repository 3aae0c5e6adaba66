//! Fast similarities for the streaming filter ([`FusionParams::similarity_dim`]):
//! every place's similarity in a `k`-dimensional subspace fitted on the
//! reference, then the `m` best of them computed again exactly
//! ([`FusionParams::rescore`]).
//!
//! The subspace is the span of the reference's top `k` right singular
//! vectors (uncentred: the similarities are dot products), found by
//! subspace iteration from a fixed pseudo-random start: `Q ← orth(Aᵀ A Q)`,
//! [`ITERATIONS`] times, `A` the unit reference rows. Only the reference is
//! read. A query `q` (unit) is projected once, `p = Qᵀ q`, and its
//! similarity to place `i` is approximated by `(Qᵀ a_i) · p`, which is the
//! exact `a_i · q` less the part of `q` outside the subspace. Per frame
//! that reads `k·(N + D)` values instead of `N·D`.

use super::params::FusionParams;
use ndarray::{Array2, ArrayView1, ArrayView2, Axis};
use rayon::prelude::*;

/// Rounds of subspace iteration (each one `A Q` and `Aᵀ Z` and an
/// orthonormalisation).
pub(super) const ITERATIONS: usize = 3;

/// The reference in a fitted subspace.
#[derive(Debug, Clone)]
pub(super) struct Reduced {
    /// `[k × D]`: the subspace's orthonormal basis, one vector per row.
    basis: Array2<f32>,
    /// `[N × k]`: the unit reference rows in that basis.
    reference: Array2<f32>,
    /// Places computed again exactly per frame.
    rescore: usize,
}

impl Reduced {
    /// The subspace of `params.similarity_dim` dimensions of the unit
    /// reference `unit`, or `None` where it would not be smaller than the
    /// reference itself (`k` at least `D` or `N`) or is not asked for.
    pub(super) fn fit(params: &FusionParams, unit: ArrayView2<f32>) -> Option<Reduced> {
        let k = params.similarity_dim?;
        let (n, d) = unit.dim();
        if !params.vision || k >= d || k >= n {
            return None;
        }
        let mut q = Array2::from_shape_fn((d, k), |(i, j)| {
            (unit_noise((i * k + j) as u64) - 0.5) as f32
        });
        orthonormalise(&mut q);
        for _ in 0..ITERATIONS {
            let z = unit.dot(&q);
            q = unit.t().dot(&z);
            orthonormalise(&mut q);
        }
        let reference = unit.dot(&q);
        Some(Reduced {
            basis: q.reversed_axes().as_standard_layout().into_owned(),
            reference,
            rescore: params.rescore.min(n),
        })
    }

    /// Dimensions of the subspace.
    pub(super) fn dim(&self) -> usize {
        self.basis.nrows()
    }

    /// Writes into `out` the similarity of the query `q` (scaled by `inv`,
    /// the inverse of its norm) to every place of `exact` (the unit
    /// reference), approximated in the subspace, then exact for the
    /// `rescore` best.
    pub(super) fn similarities(
        &self,
        exact: ArrayView2<f32>,
        q: ArrayView1<f32>,
        inv: f32,
        out: &mut [f32],
    ) {
        let p: Vec<f32> = self
            .basis
            .axis_iter(Axis(0))
            .into_par_iter()
            .map(|b| b.dot(&q) * inv)
            .collect();
        let p = ArrayView1::from(&p);
        let k = self.dim();
        let flat = self.reference.as_slice().expect("owned, standard layout");
        out.par_chunks_mut(512)
            .zip(flat.par_chunks(512 * k))
            .for_each(|(o, rows)| {
                for (s, r) in o.iter_mut().zip(rows.chunks_exact(k)) {
                    *s = ArrayView1::from(r).dot(&p);
                }
            });
        if self.rescore == 0 {
            return;
        }
        let mut idx: Vec<u32> = (0..out.len() as u32).collect();
        let m = self.rescore;
        if m < idx.len() {
            idx.select_nth_unstable_by(m - 1, |&a, &b| out[b as usize].total_cmp(&out[a as usize]));
            idx.truncate(m);
        }
        for i in idx {
            let i = i as usize;
            out[i] = exact.row(i).dot(&q) * inv;
        }
    }
}

/// A fixed pseudo-random value in `[0, 1)` for index `i`: the first draw of
/// the SplitMix64 stream seeded with `i` (MCN's generator).
fn unit_noise(i: u64) -> f64 {
    crate::mcn::McnRng::new(i).unit()
}

/// Orthonormal columns spanning those of `y` (modified Gram–Schmidt, twice
/// over each column for stability). A column that falls to (near) zero is
/// replaced by a fixed pseudo-random one orthogonalised in turn.
fn orthonormalise(y: &mut Array2<f32>) {
    let (d, k) = y.dim();
    let mut cols: Vec<Vec<f64>> = (0..k)
        .map(|j| y.column(j).iter().map(|&v| v as f64).collect())
        .collect();
    for j in 0..k {
        let (done, rest) = cols.split_at_mut(j);
        let c = &mut rest[0];
        let scale = c.iter().map(|v| v * v).sum::<f64>().sqrt();
        for attempt in 0..3u64 {
            for _ in 0..2 {
                project_out(c, done);
            }
            let norm = c.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm > 1e-6 * scale.max(1e-30) && norm > 0.0 {
                c.iter_mut().for_each(|v| *v /= norm);
                break;
            }
            *c = (0..d)
                .map(|i| unit_noise(((attempt + 1) << 40) + (i * k + j) as u64) - 0.5)
                .collect();
        }
    }
    for (j, c) in cols.iter().enumerate() {
        for (o, &v) in y.column_mut(j).iter_mut().zip(c) {
            *o = v as f32;
        }
    }
}

/// `c` less its projection on each (unit) vector of `basis`, in parallel
/// over blocks of `c` for the dot products.
fn project_out(c: &mut [f64], basis: &[Vec<f64>]) {
    if basis.is_empty() {
        return;
    }
    let coef: Vec<f64> = basis
        .par_iter()
        .map(|b| b.iter().zip(c.iter()).map(|(x, y)| x * y).sum())
        .collect();
    c.par_chunks_mut(1024).enumerate().for_each(|(blk, out)| {
        let (i0, len) = (blk * 1024, out.len());
        for (b, &a) in basis.iter().zip(&coef) {
            for (o, &v) in out.iter_mut().zip(&b[i0..i0 + len]) {
                *o -= a * v;
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` unit rows of dimension `d` spanning only `rank` directions.
    fn low_rank(n: usize, d: usize, rank: usize) -> Array2<f32> {
        let w = Array2::from_shape_fn((n, rank), |(i, j)| {
            (unit_noise((i * rank + j) as u64) - 0.5) as f32
        });
        let b = Array2::from_shape_fn((rank, d), |(j, k)| {
            (unit_noise((1 << 30) + (j * d + k) as u64) - 0.5) as f32
        });
        spl_core::l2_normalize_rows(w.dot(&b).view())
    }

    #[test]
    fn the_basis_is_orthonormal_and_holds_a_low_rank_reference_exactly() {
        let r = low_rank(60, 40, 6);
        let p = FusionParams::new().similarity_dim(Some(8)).rescore(0);
        let red = Reduced::fit(&p, r.view()).expect("8 < 40 and 8 < 60");
        assert_eq!(red.dim(), 8);
        let g = red.basis.dot(&red.basis.t());
        for ((i, j), v) in g.indexed_iter() {
            let want = if i == j { 1.0 } else { 0.0 };
            assert!((v - want).abs() < 1e-4, "QᵀQ[{i},{j}] = {v}");
        }
        // Every reference row lies in the span: approximate = exact.
        let q: Vec<f32> = r.row(17).iter().map(|v| 3.0 * v).collect();
        let mut out = vec![0f32; 60];
        red.similarities(r.view(), ArrayView1::from(&q), 1.0 / 3.0, &mut out);
        for (i, s) in out.iter().enumerate() {
            let exact = r.row(i).dot(&r.row(17));
            assert!((s - exact).abs() < 1e-4, "place {i}: {s} vs {exact}");
        }
    }

    #[test]
    fn the_best_places_are_rescored_exactly() {
        let r = low_rank(80, 64, 40);
        let p = FusionParams::new().similarity_dim(Some(4)).rescore(5);
        let red = Reduced::fit(&p, r.view()).unwrap();
        let q = r.row(3).to_owned();
        let mut out = vec![0f32; 80];
        red.similarities(r.view(), q.view(), 1.0, &mut out);
        let exact: Vec<f32> = (0..80).map(|i| r.row(i).dot(&q)).collect();
        let same = out
            .iter()
            .zip(&exact)
            .filter(|(a, b)| (*a - *b).abs() < 1e-6)
            .count();
        // Four dimensions of forty: only the five rescored are exact.
        assert!((5..10).contains(&same), "{same} exact of 80");
        // The query's own place is among them, with its exact similarity 1.
        assert!((out[3] - 1.0).abs() < 1e-5, "{}", out[3]);
    }

    #[test]
    fn a_subspace_not_smaller_than_the_reference_is_not_fitted() {
        let r = low_rank(10, 16, 3);
        for k in [10, 16, 50] {
            let p = FusionParams::new().similarity_dim(Some(k));
            assert!(Reduced::fit(&p, r.view()).is_none(), "k {k}");
        }
        assert!(Reduced::fit(&FusionParams::new(), r.view()).is_none());
    }
}
