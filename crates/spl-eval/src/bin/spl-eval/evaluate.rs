//! `spl-eval evaluate`: the methods and the ground truth read, every metric
//! computed by the library, the report and its figures written as one run.

use crate::args::EvaluateArgs;
use crate::methods::{self, Loaded};
use anyhow::{bail, Context, Result};
use spl_core::record::RunRecord;
use spl_eval::{
    io, plot, strip, EvalSettings, Experiment, GroundTruth, GroundTruthChoice, InputFile,
    MethodInput, Outputs, Provenance, QuerySelection, Report,
};
use std::path::{Path, PathBuf};

/// Every file `spl-eval evaluate` may write into its folder: a new run
/// replaces all of them (an older run's figures are not kept beside a run
/// without figures).
const EVALUATE_OUTPUTS: [&str; 19] = [
    "metrics.json",
    "metrics.csv",
    "pr_curves.csv",
    "report.md",
    "pr.png",
    "pr.svg",
    "pr-learned.png",
    "pr-learned.svg",
    "pr-classical.png",
    "pr-classical.svg",
    "pr-beyond.png",
    "pr-beyond.svg",
    "auc_vs_tolerance.png",
    "auc_vs_tolerance.svg",
    "auc_summary.png",
    "auc_summary.svg",
    FIGURES_PROVENANCE,
    "strip.png",
    "strip.svg",
];

/// The provenance of the evaluation's figures (PR, tolerance, summary,
/// strip: their inputs with SHA-256, the tool), beside them: the images
/// carry a one-line caption.
const FIGURES_PROVENANCE: &str = "figures.provenance.txt";

pub(crate) fn evaluate(a: &EvaluateArgs, mut record: RunRecord) -> Result<()> {
    let mut clock = Clock::new(a.timings);
    let choice = GroundTruthChoice::try_from(&a.truth)?;
    let Loaded {
        methods,
        mut inputs,
        folder_notes,
    } = methods::load(a)?;
    // Every ground truth is by original frame; the methods must agree on them.
    let frames = spl_eval::common_frames(&methods)?;
    let mut notes = a.experiment.notes.clone();
    notes.extend(folder_notes);
    let rows = spl_eval::truth::Rows::of(&methods, &frames, a.truth.n_reference);
    let gt = spl_eval::truth::build(&choice, &rows, &mut inputs, &mut notes)?;
    let selection = selection(a, &gt, &mut inputs)?;
    let mut settings = EvalSettings::paper(&gt);
    settings.convention = a.convention();
    settings.recall_ks = a.recall_k.clone();
    if let Some(p) = &a.jumps {
        let n_query = methods[0].matches.best.len();
        let at = read_jumps(p)?;
        inputs.push(InputFile::hash("", "jumps", p)?);
        let j = spl_eval::relocalisation::Jumps::new(at, a.relocalised_after, n_query)
            .with_context(|| format!("--jumps {}", p.display()))?;
        settings.jumps = Some(j);
    }
    clock.lap("load inputs (read, sha256)");
    let evaluation = spl_eval::evaluate(&methods, &gt, &selection, &settings)?;
    record.resolve("tolerance", gt.tolerance());
    record.resolve("eval_settings", &settings);
    clock.lap("evaluate (every metric and sweep)");
    let image_lists = match (&a.reference_images, &a.query_images) {
        (Some(r), Some(q)) => Some((
            spl_core::images::from_path(r)?,
            spl_core::images::from_path(q)?,
        )),
        _ => None,
    };
    let e = &a.experiment;
    let report = Report {
        provenance: Provenance::new(
            std::env::args().collect(),
            inputs,
            Experiment {
                dataset: e.dataset.clone(),
                reference: e.reference.clone(),
                query: e.query.clone(),
                tw: e.tw,
                weights: e.weights.clone(),
                notes,
            },
        ),
        evaluation,
    };
    let out = &a.common.out;
    let mut files = Outputs::default();
    let figures = match (a.no_figures, &image_lists) {
        (false, images) => figures(a, &report, images.as_ref(), &methods, &gt, &mut files)?,
        (true, Some(_)) => {
            bail!("--no-figures and --reference-images/--query-images contradict each other")
        }
        (true, None) => Vec::new(),
    };
    clock.lap("figures");
    let fig_refs: Vec<&str> = figures.iter().map(String::as_str).collect();
    // `report.to_json()` with the run record as one more field, `"record"`.
    let metrics = serde_json::to_string_pretty(&record.attach(&report))? + "\n";
    files.add(out.join("metrics.json"), metrics);
    files.add(out.join("metrics.csv"), report.metrics_csv());
    files.add(out.join("pr_curves.csv"), report.pr_csv());
    files.add(out.join("report.md"), report.markdown(&fig_refs));
    // One unit: claimed, written beside the folder and swapped in whole,
    // with metrics.json naming the run and the other files by digest.
    files.write_run(out, &EVALUATE_OUTPUTS, "metrics.json", a.common.force)?;
    clock.lap("render and write outputs");
    print_summary(&report, &files);
    Ok(())
}

/// The query frames where a piece starts: the `jumps` of a perturbation.json,
/// or a JSON list.
fn read_jumps(p: &Path) -> Result<Vec<usize>> {
    let bytes = std::fs::metadata(p)
        .with_context(|| format!("--jumps {}", p.display()))?
        .len();
    if bytes > 64 << 20 {
        bail!(
            "--jumps {}: {bytes} bytes, more than a list of jumps needs (64 MiB)",
            p.display()
        );
    }
    let text = std::fs::read_to_string(p).with_context(|| format!("--jumps {}", p.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("--jumps {}: not JSON", p.display()))?;
    let list = v.get("jumps").unwrap_or(&v);
    serde_json::from_value(list.clone()).with_context(|| {
        format!(
            "--jumps {}: needs a list of query frames, or an object whose `jumps` is one",
            p.display()
        )
    })
}

/// The evaluated queries: `--queries-file`, else `--queries`; explicit sets
/// name original query frames.
fn selection(
    a: &EvaluateArgs,
    gt: &GroundTruth,
    inputs: &mut Vec<InputFile>,
) -> Result<QuerySelection> {
    Ok(match (&a.queries_file, a.queries.as_str()) {
        (Some(p), _) => {
            inputs.push(InputFile::hash("", "query-list", p)?);
            QuerySelection::Explicit(
                gt.query_columns(&io::read_query_list(p)?)
                    .with_context(|| format!("--queries-file {}", p.display()))?,
            )
        }
        (None, "common") => QuerySelection::Common,
        (None, "all") => QuerySelection::All,
        (None, list) => QuerySelection::Explicit(
            gt.query_columns(&io::parse_query_list(list)?)
                .context("--queries")?,
        ),
    })
}

/// Renders the PR figures (every method, and each group of methods), the
/// AUC-vs-tolerance figure, the AUC summary at ±2/±10 and, when `images`
/// (reference, query) are given, the strip of the methods' top-1 matches
/// into `files`, with the figures' provenance in [`FIGURES_PROVENANCE`];
/// returns the PNG names the report shows.
fn figures(
    a: &EvaluateArgs,
    report: &Report,
    images: Option<&(Vec<PathBuf>, Vec<PathBuf>)>,
    methods: &[MethodInput],
    gt: &GroundTruth,
    files: &mut Outputs,
) -> Result<Vec<String>> {
    let out = &a.common.out;
    let mut figures = Vec::new();
    plot::load_font(a.common.font.as_deref())?;
    let mut charts: Vec<(String, plot::Figure)> =
        vec![("pr".into(), plot::pr_chart(report).into())];
    for (g, c) in plot::pr_group_charts(report) {
        charts.push((format!("pr-{}", g.key()), c.into()));
    }
    charts.push((
        "auc_vs_tolerance".into(),
        plot::auc_vs_tolerance_chart(report).into(),
    ));
    charts.push(("auc_summary".into(), plot::auc_summary_chart(report).into()));
    for (stem, chart) in &charts {
        add_figure(
            files,
            &mut figures,
            out,
            stem,
            plot::render(chart, &out.join(stem))?,
        );
    }
    files.add(
        out.join(FIGURES_PROVENANCE),
        plot::provenance_text(&plot::provenance(report)),
    );
    if let Some((refs, qs)) = images {
        let input = strip::StripInput {
            title: plot_title(report, "Top-1 matches"),
            // One line on the image; the rest is in FIGURES_PROVENANCE.
            caption: plot::short_caption(report),
            methods: methods
                .iter()
                .map(|m| (m.label.as_str(), &m.matches))
                .collect(),
            gt,
            queries: &report.evaluation.queries,
            reference_images: refs,
            query_images: qs,
            n_places: a.strip_places,
        };
        add_figure(
            files,
            &mut figures,
            out,
            "strip",
            strip::strip(&input, &out.join("strip"))?,
        );
    }
    Ok(figures)
}

/// Stage timings for --timings.
struct Clock {
    on: bool,
    last: std::time::Instant,
}

impl Clock {
    fn new(on: bool) -> Self {
        Clock {
            on,
            last: std::time::Instant::now(),
        }
    }

    fn lap(&mut self, what: &str) {
        let now = std::time::Instant::now();
        if self.on {
            eprintln!("timing: {what}: {:.3} s", (now - self.last).as_secs_f64());
        }
        self.last = now;
    }
}

fn plot_title(report: &Report, what: &str) -> String {
    let e = &report.provenance.experiment;
    match (&e.dataset, &e.reference, &e.query) {
        (Some(d), Some(r), Some(q)) => format!(
            "{what} — {d}: {r} → {q}, tolerance {}",
            report.evaluation.ground_truth.tolerance
        ),
        _ => format!(
            "{what}, tolerance {}",
            report.evaluation.ground_truth.tolerance
        ),
    }
}

fn add_figure(
    files: &mut Outputs,
    names: &mut Vec<String>,
    out: &Path,
    stem: &str,
    r: plot::Rendered,
) {
    files.add(out.join(format!("{stem}.png")), r.png);
    files.add(out.join(format!("{stem}.svg")), r.svg);
    names.push(format!("{stem}.png"));
}

fn print_summary(report: &Report, files: &Outputs) {
    let ev = &report.evaluation;
    for n in &report.provenance.experiment.notes {
        if n.starts_with("no --tolerance given")
            || n.starts_with("tolerance 0: exactly")
            || n.ends_with("could not be checked to be one run's")
        {
            eprintln!("spl-eval: {n}");
        }
    }
    eprintln!("convention {}; {}", ev.convention, ev.queries.describe());
    if let Some(sk) = &ev.ground_truth.skipped_frames {
        eprintln!(
            "frames skipped at extraction: {}; ground truth is by original frame",
            sk.describe()
        );
    }
    for m in &ev.methods {
        eprintln!(
            "{:>16}: AUC {:.4}  R@100P {:.4}  R@1 {:.4}  (tolerance {})",
            m.label, m.auc, m.recall_at_100_precision, m.recall_at_1, ev.ground_truth.tolerance
        );
    }
    for p in files.paths() {
        println!("{}", p.display());
    }
}
