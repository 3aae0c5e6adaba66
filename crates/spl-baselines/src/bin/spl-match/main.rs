//! `spl-match`: run a classical place-recognition method on two traversals.
//!
//! Thin driver: the command line (`cli`, each method's arguments and
//! parameters in `methods`, the options they share in `common`), the
//! progress bar and the report here; loading, matching and writing live in
//! `spl_baselines::run`.

mod cli;
mod common;
mod errors;
mod methods;

use anyhow::{Context, Result};
use cli::Cli;
use indicatif::{ProgressBar, ProgressStyle};
use spl_baselines::difference::Progress;
use spl_baselines::run::{run, MatchInputs, RunConfig, RunSummary};
use std::process::ExitCode;

fn main() -> ExitCode {
    match real_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn real_main() -> Result<()> {
    let (cli, settings) = spl_core::record::parse_args::<Cli>();
    let subcommand = cli.method.name();
    let record = spl_core::record::RunRecord::start("spl-match", env!("CARGO_PKG_VERSION"))
        .with_settings(settings);
    let mut notes = Vec::new();
    let (spec, common) = cli.method.into_parts(&mut notes);
    if let Some(n) = common.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("setting up the worker threads")?;
    }
    let inputs = common.inputs()?;
    let bar = (!common.quiet).then(progress_bar);
    let progress = bar.clone().map(|b| {
        let total = b.clone();
        Progress::new(move |n| b.inc(n as u64)).with_total(move |n| total.set_length(n as u64))
    });
    let cfg = RunConfig {
        method: spec,
        inputs,
        pixel: common.pixel(),
        out: common.out,
        force: common.force,
        command: std::env::args().collect(),
        record: Some(record),
        progress,
    };
    let (reference, query) = match &cfg.inputs {
        MatchInputs::Traversals { reference, query } => {
            (Some(reference.as_path()), Some(query.as_path()))
        }
        MatchInputs::Matrix { .. } => (None, None),
    };
    let summary = run(&cfg)
        .map_err(|e| errors::for_the_command_line(e, subcommand, reference, query))
        .context("spl-match failed")?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    report(&summary);
    for n in notes {
        eprintln!("{n}");
    }
    Ok(())
}

/// The progress bar of the matching.
fn progress_bar() -> ProgressBar {
    let b = ProgressBar::new(0);
    b.set_style(
        ProgressStyle::with_template("matching [{bar:40}] {pos}/{len} queries ({eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    b
}

/// What the run did, on stderr: sizes, time and outputs, and the frames the
/// rows stand for where spl-extract left frames out.
fn report(summary: &RunSummary) {
    eprintln!(
        "{}: {} queries × {} references, {} matched, {:.2} s; wrote {}",
        summary.method,
        summary.n_query,
        summary.n_reference,
        summary.matched,
        summary.match_seconds,
        summary.out.display()
    );
    for (side, f) in [
        ("reference", &summary.frames.reference),
        ("query", &summary.frames.query),
    ] {
        if let Some(f) = f {
            eprintln!(
                "{side}: {} rows stand for frames {}..={} (spl-extract --skip-bad left {} out); \
                 matched over rows, run.json records each row's frame for spl-eval",
                f.len(),
                f.first().copied().unwrap_or(0),
                f.last().copied().unwrap_or(0),
                f.last().map_or(0, |&l| l + 1 - f.len())
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::errors::{option_for, options_in};

    #[test]
    fn library_parameters_are_named_as_the_options_typed() {
        assert_eq!(
            option_for("mcn", "columns_per_pattern").as_deref(),
            Some("--columns-per-pattern")
        );
        assert_eq!(
            option_for("mcn", "random_projection").as_deref(),
            Some("--projection")
        );
        assert_eq!(
            option_for("ism", "window").as_deref(),
            Some("--fan-out-window")
        );
        assert_eq!(option_for("seqslam", "window").as_deref(), Some("--window"));
        assert_eq!(option_for("delta", "l").as_deref(), Some("--l"));
        assert_eq!(
            option_for("seqslam", "matrix_kind").as_deref(),
            Some("--matrix-kind")
        );
        assert_eq!(
            option_for("ism", "cost matrix [reference 0, query 1]"),
            None
        );
        assert_eq!(
            options_in(
                "mcn",
                "is larger than max_active_columns = 10 (with cells_per_column = 4, not \
                 xmax_active_columns = 1)"
            ),
            "is larger than --max-active-columns = 10 (with --cells-per-column = 4, not \
             xmax_active_columns = 1)"
        );
        assert_eq!(
            options_in(
                "seqslam",
                "with ds = 10, vmin = 0.8 and vmax = 1e9; ds + 1 frames"
            ),
            "with --ds = 10, --vmin = 0.8 and --vmax = 1e9; ds + 1 frames"
        );
    }
}
