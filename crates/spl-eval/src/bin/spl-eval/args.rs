//! The command line of `spl-eval`: every subcommand's options, and the
//! conversions of the evaluation's options into the library's types (the
//! ground-truth choice, the convention).

use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use spl_eval::{Convention, Coordinates, GroundTruthChoice, RecallDenominator, Thresholds};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub(crate) struct SweepArgs {
    /// CSV of points with header `method,X,auc` (X = --x-column; AUC as a fraction).
    pub(crate) points: PathBuf,
    /// Name of the CSV's second column.
    #[arg(long, default_value = "level")]
    pub(crate) x_column: String,
    /// Axis label for X (units included).
    #[arg(long)]
    pub(crate) x_label: Option<String>,
    /// Figure title.
    #[arg(long, default_value = "AUC vs query perturbation")]
    pub(crate) title: String,
    /// File stem of the figure.
    #[arg(long, default_value = "auc_vs_perturbation")]
    pub(crate) stem: String,
    /// A caption line under the figure (data, weights, settings). Repeatable.
    #[arg(long = "caption")]
    pub(crate) captions: Vec<String>,
    /// A method the perturbation leaves alone by construction (one that
    /// reads no positions, under position noise or drift): drawn as a thin
    /// dashed reference line. Repeatable.
    #[arg(long = "reference", value_name = "METHOD")]
    pub(crate) references: Vec<String>,
    #[command(flatten)]
    pub(crate) common: CommonArgs,
}

#[derive(Args, Debug)]
pub(crate) struct EvaluateArgs {
    /// A method as LABEL=DIR: DIR/scores.npy and/or DIR/matches.csv (at least one), as
    /// `spl-match` and SPL localisation write them; DIR/run.json, when present, is hashed into
    /// the report. Repeatable.
    #[arg(long = "method", value_name = "LABEL=DIR")]
    pub(crate) methods: Vec<String>,
    /// A method's score matrix as LABEL=FILE.npy ([reference × query]). Repeatable.
    #[arg(long = "scores", value_name = "LABEL=FILE")]
    pub(crate) scores: Vec<String>,
    /// A method's best matches as LABEL=FILE.csv (`query,reference,score`). Repeatable.
    #[arg(long = "matches", value_name = "LABEL=FILE")]
    pub(crate) matches: Vec<String>,

    // The ground-truth options, in their place in the help.
    #[command(flatten)]
    pub(crate) truth: GroundTruthFlags,

    /// Evaluated queries: `common` (matched by every method; default), `all`, or a list such as
    /// `9..=199` or `0..50,60`.
    #[arg(long, value_name = "SET", default_value = "common")]
    pub(crate) queries: String,
    /// Evaluated queries from a file (one index or range per line); overrides --queries.
    #[arg(long, value_name = "FILE")]
    pub(crate) queries_file: Option<PathBuf>,

    /// PR thresholds. Anything but the default is named in every output.
    #[arg(long, value_enum, default_value_t = ThresholdsArg::EveryDistinctScore)]
    pub(crate) thresholds: ThresholdsArg,
    /// Recall's denominator. Anything but the default is named in every output.
    #[arg(long, value_enum, default_value_t = RecallArg::QueriesWithTrueMatch)]
    pub(crate) recall_denominator: RecallArg,
    /// K values for recall@K (from score matrices; values above the number of places are dropped).
    #[arg(long, value_delimiter = ',', default_value = "1,5,10,20")]
    pub(crate) recall_k: Vec<usize>,

    /// Where the query jumps (a query cut into pieces, `spl-perturb --pieces`): its
    /// perturbation.json (the `jumps` it lists) or a JSON list of query frames. Adds, per
    /// method, the frames it needs to relocalise after each jump (and after the query's start).
    #[arg(long, value_name = "FILE")]
    pub(crate) jumps: Option<PathBuf>,
    /// Consecutive correct matches that count as relocalised (with --jumps).
    #[arg(long, value_name = "N", default_value_t = spl_eval::relocalisation::DEFAULT_RUN, requires = "jumps")]
    pub(crate) relocalised_after: usize,

    #[command(flatten)]
    pub(crate) experiment: ExperimentArgs,

    /// Reference images for the qualitative strip: a folder (its images in natural order, as
    /// spl-extract lists them) or a file listing one path per line. Needs --query-images.
    #[arg(long, value_name = "DIR|LIST", requires = "query_images")]
    pub(crate) reference_images: Option<PathBuf>,
    /// Query images for the qualitative strip (as --reference-images).
    #[arg(long, value_name = "DIR|LIST", requires = "reference_images")]
    pub(crate) query_images: Option<PathBuf>,
    /// Rows of the qualitative strip (evenly spaced evaluated queries).
    #[arg(long, default_value_t = 10)]
    pub(crate) strip_places: usize,
    /// Skip the figures (no font needed then).
    #[arg(long)]
    pub(crate) no_figures: bool,
    /// Print the time of each stage (load, evaluate, figures, write) to stderr.
    #[arg(long)]
    pub(crate) timings: bool,

    #[command(flatten)]
    pub(crate) common: CommonArgs,
}

/// The ground-truth options of `evaluate` (and `--n-reference`, which frame
/// alignment reads), made one [`GroundTruthChoice`] by `try_from`.
#[derive(Args, Debug)]
pub(crate) struct GroundTruthFlags {
    /// Frame ground truth: a match is correct when |predicted − true reference| ≤ N frames.
    /// Default 10 when no ground-truth option is given (the report and the terminal then say
    /// so); 0 with --ground-truth (exactly the listed references).
    #[arg(long, value_name = "N", conflicts_with = "metres")]
    pub(crate) tolerance: Option<usize>,
    /// Frame ground truth: the true reference of query j is j + N (e.g. −(TW−1) when rows are
    /// windows labelled by their first frame). Default 0 (aligned traversals).
    #[arg(
        long,
        value_name = "N",
        allow_hyphen_values = true,
        default_value_t = 0
    )]
    pub(crate) query_offset: i64,
    /// Frame ground truth from a `query,reference` CSV: one row per correct reference (a query
    /// may have several rows); queries not listed, or with an empty reference, have no true
    /// match. Needs --tolerance (use 0 for exactly the listed references).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["query_offset", "ground_truth"])]
    pub(crate) query_map: Option<PathBuf>,
    /// Ground truth as a file of correct references per query, in the forms other benchmarks
    /// ship: VPR-Bench's `ground_truth_new.npy` (a pickled object array of rows
    /// `[query, [references]]`, read without Python) or a `query,reference` CSV as --query-map.
    /// Indices are image positions in natural order (as spl-extract lists a folder). Exactly the
    /// listed references count as correct unless --tolerance N widens each by N frames.
    #[arg(long, value_name = "FILE.npy|FILE.csv", conflicts_with_all = ["query_offset", "metres", "ref_positions"])]
    pub(crate) ground_truth: Option<PathBuf>,
    /// Number of reference places when no score matrix says it (default: the number of queries).
    #[arg(long, value_name = "N")]
    pub(crate) n_reference: Option<usize>,
    /// Position ground truth: reference positions, [frames × 2] as CSV (x,y) or .npy.
    #[arg(long, value_name = "FILE", requires_all = ["query_positions", "metres"])]
    pub(crate) ref_positions: Option<PathBuf>,
    /// Position ground truth: query positions, [frames × 2] as CSV (x,y) or .npy.
    #[arg(long, value_name = "FILE", requires = "ref_positions")]
    pub(crate) query_positions: Option<PathBuf>,
    /// Position ground truth: a match is correct within this many metres.
    #[arg(long, value_name = "M", requires = "ref_positions")]
    pub(crate) metres: Option<f64>,
    /// Positions are latitude,longitude in degrees (haversine distance) instead of planar metres.
    #[arg(long, requires = "ref_positions")]
    pub(crate) lat_lon: bool,
}

#[derive(Args, Debug)]
pub(crate) struct ExperimentArgs {
    /// Dataset key, for the report and for matching the paper's numbers
    /// (gardens_point, nordland, oxford_robotcar, st_lucia).
    #[arg(long)]
    pub(crate) dataset: Option<String>,
    /// Reference traversal (e.g. day_left, summer, overcast, 190809_0845).
    #[arg(long)]
    pub(crate) reference: Option<String>,
    /// Query traversal (e.g. night_right, winter, night).
    #[arg(long)]
    pub(crate) query: Option<String>,
    /// Temporal window of the sequence methods (the paper's tables use 10).
    #[arg(long)]
    pub(crate) tw: Option<usize>,
    /// Which front-end weights produced the descriptors (free text, recorded in every report).
    #[arg(long)]
    pub(crate) weights: Option<String>,
    /// A note for the report. Repeatable.
    #[arg(long = "note")]
    pub(crate) notes: Vec<String>,
}

#[derive(Args, Debug)]
pub(crate) struct CommonArgs {
    /// Output folder (created when missing).
    #[arg(long, value_name = "DIR")]
    pub(crate) out: PathBuf,
    /// Overwrite existing output files.
    #[arg(long)]
    pub(crate) force: bool,
    /// TrueType font for figure text (default: $SPL_FONT, then common system fonts such as
    /// Debian's fonts-dejavu-core /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf).
    #[arg(long, value_name = "FILE")]
    pub(crate) font: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub(crate) struct TablesArgs {
    /// metrics.json files written by `spl-eval evaluate`.
    #[arg(required = true)]
    pub(crate) reports: Vec<PathBuf>,
    /// Markdown file to write.
    #[arg(long, value_name = "FILE")]
    pub(crate) out: PathBuf,
    /// Overwrite the output.
    #[arg(long)]
    pub(crate) force: bool,
}

#[derive(Args, Debug)]
pub(crate) struct PointsArgs {
    /// CSV of points (header `method,tw,auc` or `method,latency_s,auc`).
    pub(crate) points: PathBuf,
    /// A caption line under the figure (data, weights, settings). Repeatable.
    #[arg(long = "caption")]
    pub(crate) captions: Vec<String>,
    #[command(flatten)]
    pub(crate) common: CommonArgs,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum ThresholdsArg {
    /// Every distinct best-match confidence (the exact curve, SPEC §5).
    EveryDistinctScore,
    /// VPR_Tutorial's np.linspace(max, min, 100).
    #[value(name = "vpr-tutorial-linspace-100")]
    VprTutorialLinspace100,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum RecallArg {
    /// Queries of the set that have a true match (SPEC §5, VPR_Tutorial).
    QueriesWithTrueMatch,
    /// Queries whose best match is correct (VPR-Bench, Delta Descriptors).
    CorrectBestMatches,
}

impl TryFrom<&GroundTruthFlags> for GroundTruthChoice {
    type Error = anyhow::Error;

    /// The one ground truth the options ask for. Clap has refused every
    /// combination that contradicts itself (the errors below repeat its
    /// words); with positions, `--query-map` and `--query-offset` are not
    /// read, as they never were.
    fn try_from(f: &GroundTruthFlags) -> Result<Self> {
        if let Some(reference_positions) = &f.ref_positions {
            let (Some(query_positions), Some(metres)) = (&f.query_positions, f.metres) else {
                bail!("--ref-positions needs --query-positions and --metres");
            };
            if f.tolerance.is_some() {
                bail!("the argument '--tolerance <N>' cannot be used with '--metres <M>'");
            }
            return Ok(GroundTruthChoice::Positions {
                reference_positions: reference_positions.clone(),
                query_positions: query_positions.clone(),
                metres,
                coordinates: if f.lat_lon {
                    Coordinates::LatLonDegrees
                } else {
                    Coordinates::PlanarMetres
                },
            });
        }
        let tolerance = f.tolerance;
        Ok(match (&f.query_map, &f.ground_truth) {
            (Some(_), Some(_)) => bail!(
                "the argument '--query-map <FILE>' cannot be used with '--ground-truth <FILE.npy|FILE.csv>'"
            ),
            (Some(path), None) => GroundTruthChoice::QueryMap {
                path: path.clone(),
                tolerance,
            },
            (None, Some(path)) => GroundTruthChoice::File {
                path: path.clone(),
                tolerance,
            },
            (None, None) => GroundTruthChoice::Frames {
                tolerance,
                query_offset: f.query_offset,
            },
        })
    }
}

impl EvaluateArgs {
    /// The PR convention the options name.
    pub(crate) fn convention(&self) -> Convention {
        Convention {
            thresholds: match self.thresholds {
                ThresholdsArg::EveryDistinctScore => Thresholds::EveryDistinctScore,
                ThresholdsArg::VprTutorialLinspace100 => Thresholds::VprTutorialLinspace100,
            },
            recall: match self.recall_denominator {
                RecallArg::QueriesWithTrueMatch => RecallDenominator::QueriesWithTrueMatch,
                RecallArg::CorrectBestMatches => RecallDenominator::CorrectBestMatches,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Flags {
        #[command(flatten)]
        truth: GroundTruthFlags,
    }

    /// Every choice's options parse back into the same choice.
    #[test]
    fn every_choice_round_trips_through_its_options() {
        let choices = [
            GroundTruthChoice::frames(2),
            GroundTruthChoice::Frames {
                tolerance: None,
                query_offset: 0,
            },
            GroundTruthChoice::Frames {
                tolerance: Some(0),
                query_offset: -9,
            },
            GroundTruthChoice::QueryMap {
                path: "m.csv".into(),
                tolerance: None,
            },
            GroundTruthChoice::File {
                path: "gt.npy".into(),
                tolerance: Some(3),
            },
            GroundTruthChoice::Positions {
                reference_positions: "r.csv".into(),
                query_positions: "q.csv".into(),
                metres: 12.5,
                coordinates: Coordinates::LatLonDegrees,
            },
        ];
        for c in choices {
            let argv = std::iter::once("spl-eval".to_string()).chain(c.to_args());
            let flags = Flags::try_parse_from(argv).unwrap();
            assert_eq!(GroundTruthChoice::try_from(&flags.truth).unwrap(), c);
        }
    }
}
