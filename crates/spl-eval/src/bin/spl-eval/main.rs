//! `spl-eval`: turns method outputs into metrics, tables and figures.
//!
//! Thin driver: argument parsing and file loading here, every metric,
//! table and figure in the `spl_eval` library.

mod args;
mod evaluate;
mod methods;
mod points;
mod tables;

use args::{EvaluateArgs, PointsArgs, SweepArgs, TablesArgs};
use clap::{Parser, Subcommand};
use spl_core::record::RunRecord;

/// Evaluate place-recognition outputs exactly as SPEC §5 says, for every method alike.
///
/// A method's output is a score matrix `[reference × query]` (`.npy`, higher = better,
/// NaN = not scored) and/or its best matches (`query,reference,score` CSV as written by
/// `spl_core::Matches::write_csv`). The PR curve uses the best matches (from the CSV,
/// or the column arg-max of the scores); recall@K needs the score matrix.
#[derive(Parser, Debug)]
#[command(name = "spl-eval", version, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Evaluate one or more methods on one reference/query pair; writes metrics.json,
    /// metrics.csv, pr_curves.csv, report.md and figures into --out.
    ///
    /// Example: spl-eval evaluate --method SPL=runs/spl --method SeqSLAM=runs/seqslam
    ///   --tolerance 10 --dataset gardens_point --reference day_left --query night_right
    ///   --tw 10 --weights offline-imagenet-vgg16 --out results/gp-dl-nr
    Evaluate(Box<EvaluateArgs>),
    /// Combine several metrics.json into tables shaped as the paper's Tables III–V,
    /// the paper's numbers beside ours.
    Tables(TablesArgs),
    /// Plot AUC against TW from a CSV `method,tw,auc` (AUC as a fraction).
    PlotTw(PointsArgs),
    /// Plot AUC against deployment latency (paper Fig. 1) from a CSV `method,latency_s,auc`.
    PlotLatency(PointsArgs),
    /// Plot AUC against the level of a query perturbation from a CSV `method,X,auc`, where X is
    /// `--x-column` (e.g. `noise`, `drift`, `speed`); writes STEM.png and STEM.svg into --out.
    ///
    /// Example: spl-eval plot-sweep sweep-noise-tol2.csv --x-column noise
    ///   --x-label "position noise σ (mean steps)" --title "D-L→N-R, tolerance 2"
    ///   --stem auc_vs_noise_tol2 --out results/figures
    PlotSweep(SweepArgs),
}

fn main() {
    let (cli, settings) = spl_core::record::parse_args::<Cli>();
    let record = RunRecord::start("spl-eval", env!("CARGO_PKG_VERSION")).with_settings(settings);
    let r = match &cli.cmd {
        Cmd::Evaluate(a) => evaluate::evaluate(a, record),
        Cmd::Tables(a) => tables::tables_cmd(a),
        Cmd::PlotTw(a) => points::points_cmd(a, false),
        Cmd::PlotLatency(a) => points::points_cmd(a, true),
        Cmd::PlotSweep(a) => points::sweep_cmd(a),
    };
    if let Err(e) = r {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
