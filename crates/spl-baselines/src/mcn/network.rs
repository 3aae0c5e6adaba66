//! The minicolumn network's cell logic: columns, their cells' prediction
//! connections, bursting, winner cells and learning, one frame at a time.

use super::params::McnParams;
use super::rng::{splitmix_mix, McnRng, NETWORK_STREAM};
use std::collections::HashSet;
use std::hash::{BuildHasherDefault, Hasher};

/// The network while it runs.
pub(super) struct Network<'p> {
    p: &'p McnParams,
    /// `columns × connections_per_column` input bits.
    pub(super) ff: Vec<u16>,
    pub(super) columns: usize,
    /// Outgoing prediction connections of each cell.
    conn: Vec<Vec<u32>>,
    /// Per column, the target cells some cell of the column predicts (one small
    /// set per column keeps the look-ups of a frame in a few cache lines; one
    /// table of all pairs missed the cache on nearly every look-up).
    col_targets: Vec<HashSet<u32, BuildHasherDefault<MixHasher>>>,
    pred: Vec<bool>,
    pred_set: Vec<u32>,
    prev_pred: Vec<bool>,
    prev_pred_set: Vec<u32>,
    pub(super) winners: Vec<u32>,
    prev_winners: Vec<u32>,
    bursted: Vec<u32>,
    rng: McnRng,
}

impl<'p> Network<'p> {
    pub(super) fn new(p: &'p McnParams) -> Self {
        Network {
            p,
            ff: Vec::new(),
            columns: 0,
            conn: Vec::new(),
            col_targets: Vec::new(),
            pred: Vec::new(),
            pred_set: Vec::new(),
            prev_pred: Vec::new(),
            prev_pred_set: Vec::new(),
            winners: Vec::new(),
            prev_winners: Vec::new(),
            bursted: Vec::new(),
            rng: McnRng::new(p.seed ^ NETWORK_STREAM),
        }
    }

    pub(super) fn begin_frame(&mut self) {
        std::mem::swap(&mut self.prev_winners, &mut self.winners);
        self.winners.clear();
        std::mem::swap(&mut self.prev_pred, &mut self.pred);
        std::mem::swap(&mut self.prev_pred_set, &mut self.pred_set);
        for &c in &self.pred_set {
            self.pred[c as usize] = false;
        }
        self.pred_set.clear();
        self.bursted.clear();
    }

    /// Forgets all predictions and winners (before the query).
    pub(super) fn reset_state(&mut self) {
        for &c in &self.pred_set {
            self.pred[c as usize] = false;
        }
        for &c in &self.prev_pred_set {
            self.prev_pred[c as usize] = false;
        }
        self.pred_set.clear();
        self.prev_pred_set.clear();
        self.winners.clear();
        self.prev_winners.clear();
    }

    pub(super) fn new_column(&mut self, ones: &[u32]) -> u32 {
        for _ in 0..self.p.connections_per_column {
            let k = self.rng.below(ones.len());
            self.ff.push(ones[k] as u16);
        }
        let cells = self.p.cells_per_column;
        self.conn.extend((0..cells).map(|_| Vec::new()));
        self.col_targets.push(HashSet::default());
        self.pred.extend(std::iter::repeat_n(false, cells));
        self.prev_pred.extend(std::iter::repeat_n(false, cells));
        self.columns += 1;
        (self.columns - 1) as u32
    }

    fn predict_from(&mut self, cell: usize) {
        for &t in &self.conn[cell] {
            if !self.pred[t as usize] {
                self.pred[t as usize] = true;
                self.pred_set.push(t);
            }
        }
    }

    fn predict_from_column(&mut self, col: usize) {
        let cells = self.p.cells_per_column;
        for cell in col * cells..(col + 1) * cells {
            self.predict_from(cell);
        }
    }

    /// The cell logic of one frame over `active` columns (in processing order).
    pub(super) fn step(&mut self, active: &[u32], learning: bool) {
        let cells = self.p.cells_per_column;
        for &col in active {
            let col = col as usize;
            let base = col * cells;
            let mut any = false;
            for cell in base..base + cells {
                if self.prev_pred[cell] {
                    any = true;
                    self.predict_from(cell);
                    self.winners.push(cell as u32);
                }
            }
            if any {
                continue;
            }
            // Burst.
            self.bursted.push(col as u32);
            self.predict_from_column(col);
            if learning {
                let mut n_con: Vec<usize> =
                    (base..base + cells).map(|c| self.conn[c].len()).collect();
                for &w in &self.prev_winners {
                    if w as usize / cells == col {
                        n_con[w as usize % cells] += cells;
                    }
                }
                let min = *n_con.iter().min().expect("cells ≥ 1");
                let candidates: Vec<usize> = (0..cells).filter(|&i| n_con[i] == min).collect();
                let pick = if candidates.len() == 1 {
                    candidates[0]
                } else {
                    candidates[self.rng.below(candidates.len())]
                };
                self.winners.push((base + pick) as u32);
            } else {
                let before = self.winners.len();
                for cell in base..base + cells {
                    if !self.conn[cell].is_empty() {
                        self.winners.push(cell as u32);
                    }
                }
                if self.winners.len() == before {
                    let pick = self.rng.below(cells);
                    self.winners.push((base + pick) as u32);
                }
            }
        }
        if learning {
            self.learn();
            for i in 0..self.bursted.len() {
                let col = self.bursted[i] as usize;
                self.predict_from_column(col);
            }
        }
    }

    fn learn(&mut self) {
        let cells = self.p.cells_per_column;
        for i in 0..self.prev_winners.len() {
            let prev = self.prev_winners[i];
            let prev_col = prev as usize / cells;
            for j in 0..self.winners.len() {
                let cur = self.winners[j];
                if cur as usize / cells == prev_col {
                    continue;
                }
                let existing = self.col_targets[prev_col].contains(&cur);
                if !existing || self.rng.unit() <= self.p.prob_additional_connection {
                    let list = &mut self.conn[prev as usize];
                    if !list.contains(&cur) {
                        list.push(cur);
                        self.col_targets[prev_col].insert(cur);
                    }
                }
            }
        }
    }
}

/// Hashes the target cells of a column's learned connections with SplitMix64's
/// output mix: a few multiplies, against SipHash's rounds, and every output bit
/// depends on every key bit.
#[derive(Default)]
struct MixHasher(u64);

impl Hasher for MixHasher {
    fn finish(&self) -> u64 {
        splitmix_mix(self.0)
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = self.0.rotate_left(8) ^ b as u64;
        }
    }

    fn write_u32(&mut self, x: u32) {
        self.0 ^= x as u64;
    }
}
