//! `spl run`: a user's own route — two image folders (reference and query)
//! or two files of descriptors (or both), positions when the user has them,
//! and ground truth in the form they have — planned as one experiment of the
//! same stage graph as `spl reproduce`: descriptors of both folders (unless
//! given), the learned models the inputs allow, every classical method on
//! the same descriptors (and on the images when given), one evaluation.

use super::family::{self, Family, PairSpec, Source, Truth, MODELS, SPL_DESCRIPTORS};
use crate::inputs::{prepare_frames, read_given, Frames, GivenDescriptors, TraversalInputs};
use crate::plan::{PaperDataset, Plan, Skipped};
use crate::planner::Planner;
use crate::settings::Settings;
use crate::stage::StageCache;
use crate::tools::{GroundTruth, Schedule, TorchModel};
use anyhow::{bail, Context, Result};
use spl_data::{LocalProjection, PositionUnit, Positions};
use std::path::{Path, PathBuf};

/// One side of a route: its image folder, its descriptors (a `.npy`
/// `[frames × D]`), or both, and optionally its positions (`x,y` or
/// `latitude,longitude` rows, one per frame: image in natural order, or
/// descriptor row).
#[derive(Clone, Debug, Default)]
pub struct Side {
    pub images: Option<PathBuf>,
    pub descriptors: Option<PathBuf>,
    pub positions: Option<PathBuf>,
}

/// How a route's matches are judged.
#[derive(Clone, Debug)]
pub enum RouteTruth {
    /// Query image `j` shows the place of reference image `j`; a match
    /// within this many frames is correct.
    Tolerance(usize),
    /// A file of correct references per query (VPR-Bench `.npy` or
    /// `query,reference` CSV), widened by a tolerance when given.
    File {
        path: PathBuf,
        tolerance: Option<usize>,
    },
    /// A match within this many metres of the query's position (needs both
    /// sides' positions).
    Radius(f64),
}

/// A route given to `spl run`.
#[derive(Clone, Debug)]
pub struct Route {
    pub reference: Side,
    pub query: Side,
    pub truth: RouteTruth,
    /// Positions are latitude, longitude in degrees (projected to local metres).
    pub lat_lon: bool,
    /// A TorchScript descriptor network to extract with instead of the run's
    /// weights (`--model`): the file, `--normalise`, `--l2-normalise`.
    pub model: Option<(PathBuf, String, bool)>,
}

/// A side's frames: its images (natural order), its given descriptors and
/// its positions, each count checked against the others.
fn frames(cache: &StageCache, name: &str, side: &Side, lat_lon: bool) -> Result<Frames> {
    // An empty folder is an error there, naming it.
    let images = match &side.images {
        Some(dir) => spl_core::images::list_images(dir).with_context(|| format!("--{name}"))?,
        None => Vec::new(),
    };
    let given = match &side.descriptors {
        Some(p) => Some(read_given(cache, &format!("--{name}-descriptors"), p)?),
        None => None,
    };
    let (n, of, short) = match (&side.images, &given) {
        (Some(dir), Some(g)) if g.rows != images.len() => bail!(
            "--{name}-descriptors {}: {} rows, but --{name} {} has {} images (one row per image, in natural order of the names)",
            g.path.display(),
            g.rows,
            dir.display(),
            images.len()
        ),
        (_, Some(g)) => (
            g.rows,
            format!("{} has {} rows", g.path.display(), g.rows),
            format!("--{name}-descriptors {}: {} row(s)", g.path.display(), g.rows),
        ),
        (Some(dir), None) => (
            images.len(),
            format!("{} has {} images", dir.display(), images.len()),
            format!("--{name} {}: {} image(s)", dir.display(), images.len()),
        ),
        (None, None) => bail!("--{name}: give an image folder or --{name}-descriptors"),
    };
    if n < MIN_FRAMES {
        bail!("{short}; a route needs at least {MIN_FRAMES} on each side (no method matches a sequence of one)");
    }
    let positions = match &side.positions {
        None => None,
        Some(p) => {
            let data =
                spl_core::positions::read(p).with_context(|| format!("--{name}-positions"))?;
            if data.nrows() != n {
                bail!(
                    "--{name}-positions {}: {} rows, but {of} (one row per frame, in natural order of the names)",
                    p.display(),
                    data.nrows(),
                );
            }
            let unit = if lat_lon {
                PositionUnit::Degrees
            } else {
                PositionUnit::Metres
            };
            Some(
                Positions::new(data, unit)
                    .with_context(|| format!("--{name}-positions {}", p.display()))?,
            )
        }
    };
    Ok(Frames {
        images,
        given,
        positions,
    })
}

/// The aspect-ratio change of the 224×224 resize on a side's first image,
/// as a line for the report.
fn resize_line(name: &str, first: &Path) -> String {
    match image::image_dimensions(first) {
        Ok((w, h)) => {
            // The squeeze of the longer side relative to the shorter one.
            let aspect = 1.0 - (w.min(h) as f64 / w.max(h) as f64);
            if aspect > 0.10 {
                format!(
                    "{name} images are {w}×{h}: the CNN's 224×224 resize (`--resize exact`, as in the paper's pipeline) changes their aspect ratio by {:.0} %",
                    aspect * 100.0
                )
            } else {
                format!("{name} images are {w}×{h}, resized to 224×224 for the CNN")
            }
        }
        Err(e) => format!(
            "{name}: the size of {} could not be read ({e})",
            first.display()
        ),
    }
}

/// Builds the plan of `route`. With `dry`, missing tools do not stop planning.
pub fn build(cache: &StageCache, s: &Settings, route: &Route, dry: bool) -> Result<Plan> {
    let (reference, query, projection) = load_sides(cache, route)?;
    let (nr, nq) = (frame_count(&reference), frame_count(&query));
    if let RouteTruth::File { path, .. } = &route.truth {
        let source = if route.reference.images.is_some() {
            format!("the reference folder has {nr} images")
        } else {
            format!("the reference descriptors have {nr} rows")
        };
        check_truth_file(path, (nr, &source), nq)?;
    }
    let mut p = Planner {
        cache,
        s,
        tools: super::tool_hashes(cache, s, dry)?,
        plan: Plan::default(),
    };
    let lines: Vec<String> = [("reference", &reference), ("query", &query)]
        .iter()
        .filter_map(|(name, f)| f.images.first().map(|first| resize_line(name, first)))
        .collect();
    let rin = prepare_frames(
        cache,
        ("route", "reference"),
        reference,
        projection.as_ref(),
    )?;
    let qin = prepare_frames(cache, ("route", "query"), query, projection.as_ref())?;
    let same = same_frames(route, &rin, &qin);
    let with_positions = route.reference.positions.is_some();
    let data = &mut p.plan.data;
    data.push(format!(
        "Reference: {}{}). Query: {}{}).",
        side_note(&route.reference, &rin),
        positions_note(&route.reference),
        side_note(&route.query, &qin),
        positions_note(&route.query),
    ));
    data.push(format!(
        "Positions: {}.",
        match (with_positions, &projection) {
            (false, _) => "none given, so only the learned model on descriptors alone (SPL-descriptors-only) runs beside the classical methods".to_string(),
            (true, Some(pr)) => format!("latitude/longitude projected to local metres (transverse Mercator centred at {:.4}°N {:.4}°E), standardised per axis on the reference by spl-train", pr.lat0, pr.lon0),
            (true, None) => "as given (planar, metres or any consistent unit), standardised per axis on the reference by spl-train".into(),
        }
    ));
    data.extend(lines.iter().map(|l| format!("{l}.")));
    let images = route.reference.images.is_some();
    data.push(format!(
        "Ground truth: {}.",
        truth_line(&route.truth, images)
    ));
    data.extend(same.map(|w| format!("**Warning:** {w}.")));
    if nq < 2 * s.tw {
        data.push(format!(
            "**A short route:** the query has {nq} frames and TW is {}: a sequence method of that length scores only the query frames its sequence has reached (about the last {}), and every method is evaluated on the queries all of them scored, so few queries are judged; a smaller `--tw` judges more.",
            s.tw,
            (nq + 1).saturating_sub(s.tw).max(1)
        ));
    }
    let f = family(cache, s, route, (rin, qin))?;
    family::plan(&mut p, &f)?;
    let mut plan = p.plan;
    if !with_positions {
        plan.skipped.push(Skipped {
            what: "SPL, the DeepSeqSLAM baseline and SPL on positions only".into(),
            why: "they read positions; give --reference-positions and --query-positions (one x,y row per frame) to run them".into(),
        });
    }
    plan.skipped.push(Skipped {
        what: "The paper's numbers".into(),
        why: "the paper has none for this route; its tables are `spl reproduce`'s".into(),
    });
    super::sort_stages(&mut plan);
    Ok(plan)
}

/// The frames of a loaded side: its given descriptors' rows, else its images.
fn frame_count(f: &Frames) -> usize {
    f.given.as_ref().map_or(f.images.len(), |g| g.rows)
}

/// The warning (also printed) when the reference and the query are the same
/// frames: the same descriptors when both sides have them given, else the
/// same images.
fn same_frames(route: &Route, rin: &TraversalInputs, qin: &TraversalInputs) -> Option<String> {
    let (what, r, q) = match (&rin.given, &qin.given) {
        (Some(r), Some(q)) => (
            "descriptors",
            (r.sha == q.sha).then(|| r.path.display().to_string()),
            q.path.display().to_string(),
        ),
        _ => (
            "images",
            (!rin.images_sha.is_empty() && rin.images_sha == qin.images_sha)
                .then(|| shown(&route.reference.images)),
            shown(&route.query.images),
        ),
    };
    let warning = format!(
        "the reference and the query are the same {what} ({} and {q}): every method matches each frame to itself, so the results say nothing about recognising a place under other conditions",
        r?
    );
    eprintln!("spl run: warning: {warning}");
    Some(warning)
}

/// A path the user gave, for the report (empty when none).
fn shown(p: &Option<PathBuf>) -> String {
    p.as_ref()
        .map_or(String::new(), |p| p.display().to_string())
}

/// `DIR (N images)`, `descriptors FILE (N rows, D-d)` or both, for the
/// report's data line.
fn side_note(side: &Side, inp: &TraversalInputs) -> String {
    match (&side.images, &inp.given) {
        (Some(dir), None) => format!("{} ({} images", dir.display(), inp.frames),
        (None, Some(g)) => format!(
            "descriptors {} ({} rows, {}-d",
            g.path.display(),
            g.rows,
            g.dim
        ),
        (Some(dir), Some(g)) => format!(
            "descriptors {} ({} rows, {}-d) of the images {} ({} images",
            g.path.display(),
            g.rows,
            g.dim,
            dir.display(),
            inp.images.len()
        ),
        (None, None) => "(".into(),
    }
}

/// Both sides of `route` loaded and checked, and the projection of
/// latitude/longitude positions (`--lat-lon`) to local metres.
fn load_sides(
    cache: &StageCache,
    route: &Route,
) -> Result<(Frames, Frames, Option<LocalProjection>)> {
    let positions = (
        route.reference.positions.is_some(),
        route.query.positions.is_some(),
    );
    if positions.0 != positions.1 {
        bail!(
            "give positions for both sides (--reference-positions and --query-positions) or for neither: the learned models read the reference's at training and the query's at localisation"
        );
    }
    let with_positions = positions.0;
    if matches!(route.truth, RouteTruth::Radius(_)) && !with_positions {
        bail!("--radius judges matches by position: it needs --reference-positions and --query-positions");
    }
    let reference = frames(cache, "reference", &route.reference, route.lat_lon)?;
    let query = frames(cache, "query", &route.query, route.lat_lon)?;
    if let (Some(r), Some(q)) = (&reference.given, &query.given) {
        if r.dim != q.dim {
            bail!(
                "--reference-descriptors {} is {}-d, --query-descriptors {} is {}-d: the methods compare reference and query rows, so both need the same dimension",
                r.path.display(),
                r.dim,
                q.path.display(),
                q.dim
            );
        }
    }
    let projection = if route.lat_lon && with_positions {
        let all: Vec<&Positions> = [&reference, &query]
            .iter()
            .filter_map(|t| t.positions.as_ref())
            .collect();
        Some(
            LocalProjection::fit(&all)
                .context("--lat-lon: the positions are not latitude, longitude in degrees")?,
        )
    } else {
        None
    };
    Ok((reference, query, projection))
}

/// `, positions FILE` when the side has them.
fn positions_note(side: &Side) -> String {
    side.positions
        .as_ref()
        .map_or(String::new(), |p| format!(", positions {}", p.display()))
}

/// The report's line on how the route's matches are judged.
/// `images`: the frames are images (else descriptor rows).
fn truth_line(truth: &RouteTruth, images: bool) -> String {
    let (frame, order, listed) = match images {
        true => (
            "image",
            " (natural order of the names)",
            " in natural order",
        ),
        false => ("descriptor row", "", ""),
    };
    match truth {
        RouteTruth::Tolerance(t) => format!(
            "by frame index: query {frame} j shows the place of reference {frame} j{order}, a match within ±{t} frames is correct (`--tolerance`; {} when not given)",
            DEFAULT_TOLERANCE
        ),
        RouteTruth::File { path, tolerance } => format!(
            "the correct references of each query as {} lists them (indices of the {frame}s{listed}){}",
            path.display(),
            match tolerance {
                Some(t) => format!(", each widened by ±{t} frames (`--tolerance`)"),
                None => ", exactly those (tolerance 0)".into(),
            }
        ),
        RouteTruth::Radius(m) => format!(
            "by position: a match within {m} m of the query's position is correct (`--radius`)"
        ),
    }
}

/// The route as a [`Family`] of one pair on the CNN front-end, or on the
/// descriptors given.
fn family(
    cache: &StageCache,
    s: &Settings,
    route: &Route,
    (rin, qin): (TraversalInputs, TraversalInputs),
) -> Result<Family> {
    let with_positions = route.reference.positions.is_some();
    let truth = match &route.truth {
        RouteTruth::Tolerance(_) => Truth::Frames,
        RouteTruth::Radius(m) => Truth::Metres(*m),
        RouteTruth::File { path, tolerance } => Truth::File(GroundTruth::file(
            std::path::absolute(path)
                .with_context(|| format!("--ground-truth {}", path.display()))?,
            cache
                .file_sha(path)
                .with_context(|| format!("--ground-truth {}", path.display()))?,
            *tolerance,
        )),
    };
    let pair = PairSpec {
        id: "route".into(),
        reference: "reference".into(),
        query: "query".into(),
        title: format!(
            "{} → {}",
            side_name(&route.reference),
            side_name(&route.query)
        ),
        tables: Vec::new(),
        hook: None,
        positions_variant: false,
    };
    let epochs = format!("{} epochs (`--epochs`)", s.large_epochs);
    let source = match given_source(&rin, &qin) {
        Some(given) => given,
        None => Source::Cnn {
            bayer: None,
            model: torch_model(cache, route)?,
        },
    };
    // What the fusion rows' descriptions say they fuse.
    let front = match &source {
        Source::Given { .. } => "the given descriptors",
        Source::Cnn { model: Some(_), .. } => "the TorchScript network's descriptors",
        _ => "the CNN descriptors",
    };
    Ok(Family {
        models: if with_positions {
            MODELS.to_vec()
        } else {
            vec![SPL_DESCRIPTORS]
        },
        truth,
        training: format!(
            "{}, plateau on top-1, TW {}{}, seed 0",
            Schedule::PAPER.describe(&epochs),
            s.tw,
            if with_positions {
                ", positions standardised per axis on the reference"
            } else {
                ""
            }
        ),
        classical: super::family::classical_on(s.tw, front),
        source,
        ..Family::cnn(
            "route",
            PaperDataset::Route,
            vec![("reference".into(), rin), ("query".into(), qin)],
            vec!["reference".into()],
            vec![pair],
            s,
        )
    })
}

/// The route's TorchScript network (`--model`), with its digest.
fn torch_model(cache: &StageCache, route: &Route) -> Result<Option<TorchModel>> {
    let Some((path, normalise, l2_normalise)) = &route.model else {
        return Ok(None);
    };
    let sha = cache
        .file_sha(path)
        .with_context(|| format!("--model {}", path.display()))?;
    Ok(Some(TorchModel {
        path: path.clone(),
        sha,
        normalise: normalise.clone(),
        l2_normalise: *l2_normalise,
    }))
}

/// The front-end of a route whose descriptors are given (both sides, as
/// `spl run` requires), saying where they came from.
fn given_source(rin: &TraversalInputs, qin: &TraversalInputs) -> Option<Source> {
    let line = |g: &GivenDescriptors| g.line();
    let (r, q) = (rin.given.as_ref()?, qin.given.as_ref()?);
    Some(Source::Given {
        line: format!(
            "descriptors given: reference {}, query {}",
            line(r),
            line(q)
        ),
    })
}

impl RouteTruth {
    /// The frame tolerance the evaluation applies: `--tolerance` (default
    /// [`DEFAULT_TOLERANCE`]), and for a ground-truth file its listed
    /// references exactly unless `--tolerance` widens them (spl-eval's rule).
    /// Judged by position, the frame tables do not apply; the default.
    pub fn frame_tolerance(&self) -> usize {
        match self {
            RouteTruth::Tolerance(t) => *t,
            RouteTruth::File { tolerance, .. } => tolerance.unwrap_or(0),
            RouteTruth::Radius(_) => DEFAULT_TOLERANCE,
        }
    }
}

/// The frame tolerance of `spl run` when no ground truth is given.
pub const DEFAULT_TOLERANCE: usize = 2;

/// The fewest images a side of a route may have.
pub const MIN_FRAMES: usize = 2;

/// Reads a `--ground-truth` file as `spl-eval` will, at planning, and checks
/// its indices against the two folders, so that a bad file stops the run
/// before any extraction or training.
fn check_truth_file(
    path: &Path,
    (n_reference, reference): (usize, &str),
    n_query: usize,
) -> Result<()> {
    let flag = || format!("--ground-truth {}", path.display());
    // The reader's errors name the file; it bounds the query indices by the
    // query folder's images before it allocates for them.
    let map = spl_eval::io::read_ground_truth_for(path, Some(n_query))
        .with_context(|| format!("--ground-truth (the query has {n_query} frames)"))?;
    if let Some(r) = map
        .iter()
        .flatten()
        .copied()
        .filter(|&r| r >= n_reference)
        .max()
    {
        bail!(
            "{}: reference {r} is listed, but {reference} (0..{n_reference}; are the indices 1-based, or of another image list?)",
            flag()
        );
    }
    if map.iter().all(Vec::is_empty) {
        bail!("{}: lists no correct reference for any query", flag());
    }
    Ok(())
}

/// A side's name for the experiment's title: its folder's last component,
/// else its descriptors file's stem.
fn side_name(side: &Side) -> String {
    match (&side.images, &side.descriptors) {
        (Some(dir), _) => folder_name(dir),
        (None, Some(f)) => f.file_stem().map_or_else(
            || f.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        ),
        (None, None) => String::new(),
    }
}

/// The last component of a folder.
fn folder_name(p: &Path) -> String {
    std::path::absolute(p)
        .ok()
        .and_then(|a| a.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| p.display().to_string())
}
