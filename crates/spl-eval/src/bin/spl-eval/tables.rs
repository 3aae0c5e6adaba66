//! `spl-eval tables`: several metrics.json combined into the paper-shaped
//! tables, with the inputs' digests.

use crate::args::TablesArgs;
use anyhow::{Context, Result};
use spl_eval::{Outputs, Report};

pub(crate) fn tables_cmd(a: &TablesArgs) -> Result<()> {
    let reports = a
        .reports
        .iter()
        .map(|p| Report::read_json(p).with_context(|| format!("reading {}", p.display())))
        .collect::<Result<Vec<_>>>()?;
    let mut md = spl_eval::tables::multi_run_tables(&reports);
    md.push_str("\n## Inputs\n\n| Report | SHA-256 |\n|---|---|\n");
    for p in &a.reports {
        md.push_str(&format!(
            "| `{}` | `{}` |\n",
            p.display(),
            spl_core::sha256_file(p)?
        ));
    }
    let mut files = Outputs::default();
    files.add(a.out.clone(), md);
    files.write(a.force)?;
    println!("{}", a.out.display());
    Ok(())
}
