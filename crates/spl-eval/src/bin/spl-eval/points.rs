//! `spl-eval plot-tw`, `plot-latency` and `plot-sweep`: figures of AUC
//! against TW, latency or a perturbation's level, from points CSVs.

use crate::args::{CommonArgs, PointsArgs, SweepArgs};
use anyhow::{bail, Context, Result};
use spl_eval::{io, plot};
use std::path::Path;

/// Reads a points CSV and the caption lines that name it and this tool.
fn points_and_caption(
    path: &Path,
    x: &str,
    captions: &[String],
) -> Result<(Vec<io::Point>, plot::Captions)> {
    let points = io::read_points(path, x).with_context(|| format!("reading {}", path.display()))?;
    let caption = plot::points_caption(path, captions)?;
    Ok((points, caption))
}

/// Renders one chart as STEM.png / STEM.svg into `common.out`.
fn write_chart(common: &CommonArgs, stem: &str, chart: plot::LineChart) -> Result<()> {
    for p in plot::write_chart(&chart.into(), &common.out, stem, common.force)? {
        println!("{}", p.display());
    }
    Ok(())
}

pub(crate) fn points_cmd(a: &PointsArgs, latency: bool) -> Result<()> {
    let x = if latency { "latency_s" } else { "tw" };
    let (points, caption) = points_and_caption(&a.points, x, &a.captions)?;
    plot::load_font(a.common.font.as_deref())?;
    let (stem, chart) = if latency {
        (
            "auc_vs_latency",
            plot::auc_vs_latency_chart(&points, caption)?,
        )
    } else {
        ("auc_vs_tw", plot::auc_vs_tw_chart(&points, caption))
    };
    write_chart(&a.common, stem, chart)
}

pub(crate) fn sweep_cmd(a: &SweepArgs) -> Result<()> {
    if a.stem.is_empty() || a.stem.contains('/') {
        bail!("--stem {:?}: expected a file stem without '/'", a.stem);
    }
    let (points, caption) = points_and_caption(&a.points, &a.x_column, &a.captions)?;
    plot::load_font(a.common.font.as_deref())?;
    let x_label = a.x_label.clone().unwrap_or_else(|| a.x_column.clone());
    let chart = plot::auc_vs_level_chart(&points, &a.title, &x_label, caption, &a.references);
    write_chart(&a.common, &a.stem, chart)
}
