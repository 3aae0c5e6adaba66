//! The figures the report draws itself (sweeps, AUC against TW, AUC against
//! latency), with `spl_eval::plot` in this process: the same points CSV,
//! caption, chart and files as `spl-eval plot-sweep`, `plot-tw` and
//! `plot-latency` make.

use anyhow::{Context, Result};
use spl_eval::{io, plot};
use std::path::{Path, PathBuf};

/// A figure that could not be drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct Failure {
    /// The figure's PNG, relative to the run folder.
    pub figure: String,
    /// Why, with the whole error chain.
    pub reason: String,
}

/// The kind of chart, with what it needs beyond the points.
pub(super) enum Chart<'a> {
    /// AUC against TW (`plot-tw`; x column `tw`).
    Tw,
    /// AUC against deployment latency on a log axis (`plot-latency`; x
    /// column `latency_s`).
    Latency,
    /// AUC against a perturbation's level (`plot-sweep`).
    Level {
        /// The CSV's x column.
        x_column: &'a str,
        title: &'a str,
        x_label: &'a str,
        /// The methods the perturbation leaves alone by construction:
        /// drawn as reference lines.
        references: &'a [String],
    },
}

impl Chart<'_> {
    fn x_column(&self) -> &str {
        match self {
            Chart::Tw => "tw",
            Chart::Latency => "latency_s",
            Chart::Level { x_column, .. } => x_column,
        }
    }
}

/// One figure to draw: its points as CSV text and where it goes.
pub(super) struct Figure<'a> {
    pub chart: Chart<'a>,
    /// Where the points CSV is written (and read back from, as the figure's
    /// input).
    pub csv: PathBuf,
    /// The CSV's content (`method,X,auc`).
    pub points: String,
    /// Caption lines under the plot (at most three once wrapped); the
    /// provenance sidecar repeats them and adds the CSV's hash and the
    /// library's version.
    pub caption: Vec<String>,
    /// Folder of `STEM.png` and `STEM.svg`.
    pub out: PathBuf,
    pub stem: &'a str,
}

/// The sidecar of a figure's provenance, beside its points CSV
/// (`STEM.provenance.txt` for `STEM.csv`).
pub(super) fn provenance_path(csv: &Path) -> PathBuf {
    csv.with_extension("provenance.txt")
}

/// The chart of a figure whose points CSV is written: the CSV read back,
/// the caption on the image and the CSV's hash and the library's version
/// in the provenance.
pub(super) fn chart(f: &Figure) -> Result<plot::Figure> {
    let points = io::read_points(&f.csv, f.chart.x_column())
        .with_context(|| format!("reading {}", f.csv.display()))?;
    let text = plot::points_caption(&f.csv, &f.caption)?;
    Ok(match &f.chart {
        Chart::Tw => plot::auc_vs_tw_chart(&points, text),
        Chart::Latency => plot::auc_vs_latency_chart(&points, text)?,
        Chart::Level {
            title,
            x_label,
            references,
            ..
        } => plot::auc_vs_level_chart(&points, title, x_label, text, references),
    }
    .into())
}

/// Writes the figure's points CSV, then draws the figure (overwriting an
/// older one) and writes its provenance beside the CSV
/// ([`provenance_path`]). Returns the PNG's path, or the error that
/// stopped it.
pub(super) fn draw(f: &Figure) -> Result<PathBuf> {
    spl_core::write_atomic(&f.csv, |w| w.write_all(f.points.as_bytes()))
        .with_context(|| format!("writing {}", f.csv.display()))?;
    plot::load_font(None)?;
    let chart = chart(f)?;
    plot::write_chart(&chart, &f.out, f.stem, true)?;
    let side = provenance_path(&f.csv);
    let text = plot::provenance_text(chart.provenance());
    spl_core::write_atomic(&side, |w| w.write_all(text.as_bytes()))
        .with_context(|| format!("writing {}", side.display()))?;
    Ok(f.out.join(format!("{}.png", f.stem)))
}

/// [`draw`], recording a failure under `figure` (the PNG's path relative to
/// the run folder). Returns whether the figure was drawn; the reason when
/// not.
pub(super) fn draw_or_record(
    f: &Figure,
    figure: &str,
    failed: &mut Vec<Failure>,
) -> std::result::Result<(), String> {
    draw(f).map(|_| ()).map_err(|e| {
        let reason = format!("{e:#}");
        failed.push(Failure {
            figure: figure.into(),
            reason: reason.clone(),
        });
        reason
    })
}

/// The error `spl reproduce` ends with when figures failed, naming each.
pub(super) fn failures_error(report: &Path, failed: &[Failure]) -> anyhow::Error {
    anyhow::anyhow!(
        "{} written, but {} figure(s) could not be drawn: {}",
        report.display(),
        failed.len(),
        failed
            .iter()
            .map(|f| format!("{} ({})", f.figure, f.reason))
            .collect::<Vec<_>>()
            .join("; ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tw_figure(dir: &Path) -> Figure<'static> {
        Figure {
            chart: Chart::Tw,
            csv: dir.join("figures/auc_vs_tw_tol2.csv"),
            points: "method,tw,auc\nSPL,4,0.5\nSPL,10,0.75\n".into(),
            caption: vec!["a caption".into()],
            out: dir.join("figures/auc_vs_tw_tol2"),
            stem: "auc_vs_tw",
        }
    }

    #[test]
    fn a_figure_that_cannot_be_written_is_recorded_with_its_reason() {
        let tmp = tempfile::tempdir().unwrap();
        // The run folder is a file: nothing can be written under it.
        let run = tmp.path().join("run");
        std::fs::write(&run, b"not a folder").unwrap();
        let mut failed = Vec::new();
        let r = draw_or_record(&tw_figure(&run), "figures/x.png", &mut failed);
        let reason = r.unwrap_err();
        assert!(reason.contains("auc_vs_tw_tol2.csv"), "{reason}");
        assert_eq!(
            failed,
            vec![Failure {
                figure: "figures/x.png".into(),
                reason
            }]
        );
        let e = failures_error(Path::new("run/REPORT.md"), &failed).to_string();
        assert!(
            e.starts_with(
                "run/REPORT.md written, but 1 figure(s) could not be drawn: figures/x.png ("
            ),
            "{e}"
        );
    }

    #[test]
    fn a_drawn_figure_has_its_csv_png_and_svg() {
        if plot::find_font(None).is_err() {
            eprintln!("no font on this machine: drawing not tested");
            return;
        }
        let tmp = tempfile::tempdir().unwrap();
        let f = tw_figure(tmp.path());
        let png = draw(&f).unwrap();
        assert_eq!(png, f.out.join("auc_vs_tw.png"));
        assert!(png.is_file() && f.out.join("auc_vs_tw.svg").is_file());
        assert_eq!(std::fs::read_to_string(&f.csv).unwrap(), f.points);
        // The provenance is beside the CSV, not on the image.
        let side = std::fs::read_to_string(provenance_path(&f.csv)).unwrap();
        assert!(side.starts_with("a caption\npoints: "), "{side}");
        assert!(
            side.contains("sha256:") && side.contains("spl-eval "),
            "{side}"
        );
    }
}
