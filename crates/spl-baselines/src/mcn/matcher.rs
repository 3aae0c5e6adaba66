//! The validated MCN matcher: codes of both traversals, learning on the
//! reference, inference on the query, and the Jaccard similarities of their
//! winner cells.

use super::activity::{activities, activities_with, block_activity, choose, min_activity, Tables};
use super::hashing::{gaussian_projection, set_bits, slsbh, slsbh_hadamard, Codes, MAX_BITS};
use super::network::Network;
use super::params::{McnParams, McnProjection};
use crate::difference::Progress;
use crate::simd::{GROUP, LANES};
use crate::validate;
use ndarray::{Array2, ArrayView2, ShapeBuilder};
use rayon::prelude::*;
use spl_core::{Error, MatchOutput, Matcher, Result, ScoreMatrix};
use std::sync::Arc;

/// Validated MCN matcher.
#[derive(Debug, Clone)]
pub struct Mcn {
    params: McnParams,
    projection: Option<Arc<Array2<f32>>>,
    progress: Option<Progress>,
}

/// The network's outputs for both traversals.
#[derive(Debug, Clone)]
pub struct McnRun {
    /// Winner cells (`column · cells_per_column + cell`) of each reference frame,
    /// in the order they won.
    pub reference_winners: Vec<Vec<u32>>,
    /// Winner cells of each query frame.
    pub query_winners: Vec<Vec<u32>>,
    /// Minicolumns created while learning.
    pub columns: usize,
    /// `[reference × query]` Jaccard similarities of the winner sets.
    pub similarity: Array2<f32>,
}

impl McnParams {
    /// Validates; the error names the offending value.
    pub fn check(&self) -> Result<Mcn> {
        self.validate()?;
        Ok(Mcn {
            params: self.clone(),
            projection: None,
            progress: None,
        })
    }
}

impl Mcn {
    /// Uses `p` `[m × dim]` as the sLSBH projection instead of the seeded
    /// random one (its `m` replaces `projection_dim`); checked against the
    /// descriptors when matching.
    pub fn with_projection(mut self, p: Array2<f32>) -> Result<Self> {
        if p.nrows() == 0 || p.ncols() == 0 {
            return Err(Error::Shape {
                what: "sLSBH projection".into(),
                expected: "[m ≥ 1, dim ≥ 1]".into(),
                got: format!("{:?}", p.shape()),
            });
        }
        if let Some((row, col, &value)) = p
            .indexed_iter()
            .find(|(_, v)| !v.is_finite())
            .map(|((r, c), v)| (r, c, v))
        {
            return Err(Error::NonFinite {
                what: "sLSBH projection".into(),
                row,
                col,
                value,
            });
        }
        if set_bits(p.nrows(), self.params.sparsity) == 0 {
            return Err(validate::param(
                "sparsity",
                self.params.sparsity,
                format!("sets 0 bits per half of a {}-row projection", p.nrows()),
            ));
        }
        if p.nrows() > MAX_BITS / 2 {
            return Err(validate::param(
                "projection_dim",
                p.nrows(),
                format!(
                    "(rows of the given projection) must be at most {}",
                    MAX_BITS / 2
                ),
            ));
        }
        self.params.projection_dim = p.nrows();
        self.projection = Some(Arc::new(p));
        Ok(self)
    }

    /// Reports progress (frames done, reference then query) to `p`.
    pub fn with_progress(mut self, p: Progress) -> Self {
        self.progress = Some(p);
        self
    }

    /// The sLSBH codes of `descriptors` under this matcher's projection.
    pub fn codes(&self, descriptors: ArrayView2<f32>) -> Result<Codes> {
        let p = &self.params;
        match (&self.projection, p.random_projection) {
            (Some(given), _) => slsbh(descriptors, given.view(), p.sparsity),
            (None, McnProjection::Gaussian) => {
                let g = gaussian_projection(p.projection_dim, descriptors.ncols(), p.seed);
                slsbh(descriptors, g.view(), p.sparsity)
            }
            (None, McnProjection::Hadamard) => Ok(slsbh_hadamard(
                descriptors,
                p.projection_dim,
                p.sparsity,
                p.seed,
            )),
        }
    }

    /// Runs the network on binary codes (learning on `reference`, inference on
    /// `query`) and returns its winner cells and similarities.
    pub fn run_codes(&self, reference: &Codes, query: &Codes) -> Result<McnRun> {
        if reference.frames() == 0 || query.frames() == 0 {
            return Err(Error::Shape {
                what: "MCN codes".into(),
                expected: "at least one reference and one query frame".into(),
                got: format!("{} and {} frames", reference.frames(), query.frames()),
            });
        }
        if reference.bits > MAX_BITS {
            return Err(Error::Shape {
                what: "MCN codes".into(),
                expected: format!("at most {MAX_BITS} bits"),
                got: format!("{} bits", reference.bits),
            });
        }
        if reference.bits != query.bits {
            return Err(Error::Shape {
                what: "MCN query codes".into(),
                expected: format!("{} bits like the reference", reference.bits),
                got: format!("{} bits", query.bits),
            });
        }
        for (what, c) in [("reference", reference), ("query", query)] {
            if let Some(t) = (0..c.frames()).find(|&t| c.row(t).iter().all(|&w| w == 0)) {
                return Err(Error::Shape {
                    what: format!("MCN {what} codes"),
                    expected: "at least one set bit per frame".into(),
                    got: format!("frame {t} is all zeros"),
                });
            }
        }
        let p = &self.params;
        p.check_memory(reference.frames(), query.frames())?;
        let n_con = p.connections_per_column;
        if let Some(pr) = &self.progress {
            pr.begin(reference.frames() + query.frames());
        }
        let mut net = Network::new(p);
        let mut reference_winners = Vec::with_capacity(reference.frames());
        let k = p.max_active_columns;
        let min_learning = min_activity(n_con, p.min_column_activity);
        // Blocks of 256 frames through the bit-sliced kernel on AVX2 CPUs, of
        // 32 otherwise.
        let sliced = Tables::sliced_ok(n_con);
        let step = if sliced { GROUP } else { LANES };
        for t0 in (0..reference.frames()).step_by(step) {
            let t1 = (t0 + step).min(reference.frames());
            // The older columns over the threshold, for every frame of the
            // block (few: the threshold is high). A column made within the
            // block is scored on all the block's frames when it is made.
            let known = net.columns;
            let tables = if sliced {
                Tables::wide(reference, t0..t1)
            } else {
                Tables::new(reference, t0..t1)
            };
            let block = activities_with(&net.ff, n_con, &tables);
            let lanes = block.lanes;
            let mut min = vec![u32::MAX; lanes];
            min[..t1 - t0].fill(min_learning);
            let mut candidates = block.candidates(&min, k);
            drop(block);
            let mut fresh: Vec<u16> = Vec::new();
            for t in t0..t1 {
                let j = t - t0;
                let mut c = std::mem::take(&mut candidates[j]);
                for col in known..net.columns {
                    let a = fresh[(col - known) * lanes + j];
                    if a as u32 >= min_learning {
                        c.push((a, col as u32));
                    }
                }
                net.begin_frame();
                let mut active = choose(c, k, p.ties);
                let missing = p.columns_per_pattern.saturating_sub(active.len());
                if missing > 0 {
                    let ones = reference.ones(t);
                    let first = net.columns;
                    for _ in 0..missing {
                        let c = net.new_column(&ones);
                        active.push(c);
                    }
                    let at = fresh.len();
                    fresh.resize(at + missing * lanes, 0);
                    block_activity(&net.ff[first * n_con..], n_con, &tables, &mut fresh[at..]);
                }
                net.step(&active, true);
                reference_winners.push(net.winners.clone());
            }
            if let Some(pr) = &self.progress {
                pr.add(t1 - t0);
            }
        }
        // Inference: the active columns of every query frame (independent of
        // the state), then the cell logic in order.
        // On AVX2 CPUs the query goes in groups of 256 frames through the
        // bit-sliced kernel (one group at a time, parallel over columns).
        let groups: Vec<usize> = (0..query.frames()).step_by(step).collect();
        let one_group = |&t0: &usize| -> Vec<Vec<u32>> {
            let t1 = (t0 + step).min(query.frames());
            let block = if sliced {
                activities_with(&net.ff, n_con, &Tables::wide(query, t0..t1))
            } else {
                activities(&net.ff, n_con, query, t0..t1)
            };
            let mut min = vec![u32::MAX; block.lanes];
            min[..t1 - t0].fill(0);
            let out = block
                .candidates(&min, k)
                .into_iter()
                .take(t1 - t0)
                .map(|c| choose(c, k, p.ties))
                .collect();
            if let Some(pr) = &self.progress {
                pr.add(t1 - t0);
            }
            out
        };
        let actives: Vec<Vec<Vec<u32>>> = if sliced {
            groups.iter().map(one_group).collect()
        } else {
            groups.par_iter().map(one_group).collect()
        };
        net.reset_state();
        let mut query_winners = Vec::with_capacity(query.frames());
        for active in actives.iter().flatten() {
            net.begin_frame();
            net.step(active, false);
            query_winners.push(net.winners.clone());
        }
        let similarity = jaccard(
            &reference_winners,
            &query_winners,
            net.columns * p.cells_per_column,
        );
        Ok(McnRun {
            reference_winners,
            query_winners,
            columns: net.columns,
            similarity,
        })
    }
}

/// `[reference × query]` Jaccard indices of winner sets (column-major), through
/// an inverted index from cells to the reference frames they won in.
fn jaccard(reference: &[Vec<u32>], query: &[Vec<u32>], cells: usize) -> Array2<f32> {
    let dedup = |w: &Vec<u32>| {
        let mut w = w.clone();
        w.sort_unstable();
        w.dedup();
        w
    };
    let reference: Vec<Vec<u32>> = reference.iter().map(dedup).collect();
    let mut start = vec![0u32; cells + 1];
    for w in &reference {
        for &c in w {
            start[c as usize + 1] += 1;
        }
    }
    for i in 0..cells {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut frames = vec![0u32; start[cells] as usize];
    for (r, w) in reference.iter().enumerate() {
        for &c in w {
            frames[fill[c as usize] as usize] = r as u32;
            fill[c as usize] += 1;
        }
    }
    let n_ref = reference.len();
    let mut out = vec![0f32; n_ref * query.len()];
    out.par_chunks_mut(n_ref)
        .zip(query.par_iter())
        .for_each_init(
            || vec![0u32; n_ref],
            |inter, (o, q)| {
                let q = dedup(q);
                for &c in &q {
                    if (c as usize) < cells {
                        let c = c as usize;
                        for &r in &frames[start[c] as usize..start[c + 1] as usize] {
                            inter[r as usize] += 1;
                        }
                    }
                }
                for (r, (o, i)) in o.iter_mut().zip(inter.iter_mut()).enumerate() {
                    let union = reference[r].len() + q.len() - *i as usize;
                    *o = if union == 0 {
                        0.0
                    } else {
                        (*i as f64 / union as f64) as f32
                    };
                    *i = 0;
                }
            },
        );
    Array2::from_shape_vec((n_ref, query.len()).f(), out).expect("n_ref × n_q values")
}

impl Matcher for Mcn {
    fn name(&self) -> String {
        "mcn".into()
    }

    fn params(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(&self.params).expect("params serialise");
        v["projection"] =
            serde_json::Value::from(match (&self.projection, self.params.random_projection) {
                (Some(_), _) => "given",
                (None, McnProjection::Gaussian) => "gaussian (seeded)",
                (None, McnProjection::Hadamard) => "hadamard rotations (seeded)",
            });
        v
    }

    fn match_traversals(
        &self,
        reference: ArrayView2<f32>,
        query: ArrayView2<f32>,
    ) -> Result<MatchOutput> {
        validate::cosine_pair(reference, query)?;
        let (r, q) = match (&self.projection, self.params.random_projection) {
            (None, McnProjection::Gaussian) => {
                // One projection for both traversals.
                let p = &self.params;
                let g = gaussian_projection(p.projection_dim, reference.ncols(), p.seed);
                (
                    slsbh(reference, g.view(), p.sparsity)?,
                    slsbh(query, g.view(), p.sparsity)?,
                )
            }
            _ => (self.codes(reference)?, self.codes(query)?),
        };
        let run = self.run_codes(&r, &q)?;
        Ok(MatchOutput::from_scores(ScoreMatrix::new(run.similarity)))
    }
}
