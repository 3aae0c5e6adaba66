//! `train_log.csv`: one row per epoch, written and read back on resume.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One epoch's record (a row of `train_log.csv`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpochLog {
    /// 1-based epoch number.
    pub epoch: u64,
    /// Mean cross-entropy over the windows.
    pub loss: f64,
    /// Fraction of windows whose arg-max is their own class.
    pub top1: f64,
    /// Learning rate used in this epoch.
    pub lr: f64,
    /// Wall time of the epoch.
    pub seconds: f64,
}

/// Writes `train_log.csv` (`epoch,loss,top1,lr,seconds`) atomically.
pub fn write_log(path: &Path, log: &[EpochLog]) -> Result<()> {
    spl_core::write_atomic(path, |w| {
        writeln!(w, "epoch,loss,top1,lr,seconds")?;
        for e in log {
            writeln!(
                w,
                "{},{},{},{},{}",
                e.epoch, e.loss, e.top1, e.lr, e.seconds
            )?;
        }
        Ok(())
    })?;
    Ok(())
}

/// Reads `train_log.csv`.
pub fn read_log(path: &Path) -> Result<Vec<EpochLog>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let bad = || Error::Checkpoint {
            path: path.to_path_buf(),
            reason: format!("line {}: not epoch,loss,top1,lr,seconds", i + 1),
        };
        if f.len() != 5 {
            return Err(bad());
        }
        let p = |s: &str| s.parse::<f64>().map_err(|_| bad());
        out.push(EpochLog {
            epoch: f[0].parse().map_err(|_| bad())?,
            loss: p(f[1])?,
            top1: p(f[2])?,
            lr: p(f[3])?,
            seconds: p(f[4])?,
        });
    }
    Ok(out)
}
