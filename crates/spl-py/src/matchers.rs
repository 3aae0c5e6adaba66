//! One function per `spl-match` subcommand, with its options as keyword
//! arguments (the flag's name with `_` for `-`). An option left out (None)
//! takes the library's default, which is the CLI's.

use crate::arrays::{pixel_params, Matches, Traversal};
use crate::{choice, error};
use numpy::{AllowTypeChange, PyArrayLike2};
use pyo3::prelude::*;
use spl_baselines::run::{self, MatrixKind, MethodSpec};
use spl_baselines::{
    AbleParams, DeltaParams, Difference, FusionParams, HmmParams, IsmParams, McnParams, OprParams,
    PairwiseParams, PixelParams, SeqSlamParams, VprParams,
};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(pairwise, m)?)?;
    m.add_function(wrap_pyfunction!(seqslam, m)?)?;
    m.add_function(wrap_pyfunction!(delta, m)?)?;
    m.add_function(wrap_pyfunction!(hmm, m)?)?;
    m.add_function(wrap_pyfunction!(able, m)?)?;
    m.add_function(wrap_pyfunction!(opr, m)?)?;
    m.add_function(wrap_pyfunction!(vpr, m)?)?;
    m.add_function(wrap_pyfunction!(ism, m)?)?;
    m.add_function(wrap_pyfunction!(mcn, m)?)?;
    m.add_function(wrap_pyfunction!(fusion, m)?)?;
    Ok(())
}

/// `p.$set(v)` for each option given.
macro_rules! given {
    ($p:ident; $($set:ident = $v:expr),* $(,)?) => {
        $(if let Some(v) = $v { $p = $p.$set(v); })*
    };
}

/// The inputs every matcher takes: two traversals (arrays or image folders
/// with the pixel front-end's options), or a precomputed matrix.
struct Inputs<'py> {
    reference: Option<Bound<'py, PyAny>>,
    query: Option<Bound<'py, PyAny>>,
    matrix: Option<PyArrayLike2<'py, f32, AllowTypeChange>>,
    matrix_kind: &'py str,
    pixel: PixelParams,
}

impl<'py> Inputs<'py> {
    fn traversals(
        reference: Option<Bound<'py, PyAny>>,
        query: Option<Bound<'py, PyAny>>,
        pixel: PixelParams,
    ) -> Self {
        Inputs {
            reference,
            query,
            matrix: None,
            matrix_kind: "difference",
            pixel,
        }
    }

    /// Whether either traversal is an array (descriptors), not a folder.
    fn any_array(&self) -> PyResult<bool> {
        for t in [&self.reference, &self.query].into_iter().flatten() {
            if !Traversal::extract("traversal", t)?.is_folder() {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Runs `method` on the inputs with the GIL released.
    fn run(
        self,
        py: Python<'py>,
        method: MethodSpec,
        positions: Option<(ndarray::Array2<f64>, ndarray::Array2<f64>)>,
    ) -> PyResult<Matches> {
        let matched =
            match (self.matrix, self.reference, self.query) {
                (Some(m), None, None) => {
                    let kind: MatrixKind = choice("matrix_kind", self.matrix_kind)?;
                    let d = m.as_array().to_owned();
                    py.detach(|| run::match_matrix(&method, &d, kind))
                }
                (None, Some(r), Some(q)) => {
                    let r = Traversal::extract("reference", &r)?;
                    let q = Traversal::extract("query", &q)?;
                    let (r, q) = (r.rows(py, &self.pixel)?, q.rows(py, &self.pixel)?);
                    let (r, q) = (r.view(), q.view());
                    py.detach(|| run::match_traversals(&method, r, q, positions, None))
                }
                (Some(_), _, _) => {
                    return Err(crate::SplError::new_err(
                        "give reference and query, or matrix, not both",
                    ))
                }
                _ => return Err(crate::SplError::new_err(
                    "give reference and query (arrays [frames × dim] or image folders), or matrix",
                )),
            }
            .map_err(error)?;
        for w in &matched.warnings {
            PyErr::warn(
                py,
                &py.get_type::<pyo3::exceptions::PyUserWarning>(),
                &std::ffi::CString::new(format!("spl.{}: {w}", matched.method))?,
                1,
            )?;
        }
        Ok(Matches::of(matched))
    }

    /// SeqSLAM's and HMM's `difference`: the one given, else `sad` with
    /// the CLI's note as a warning when it meets descriptors.
    fn difference(&self, py: Python<'py>, method: &str, d: Option<&str>) -> PyResult<Difference> {
        if let Some(d) = d {
            return choice("difference", d);
        }
        if self.matrix.is_none() && self.any_array()? {
            let note = format!(
                "spl.{method}: difference='sad' (the default, OpenSeqSLAM's for patch-normalised \
                 pixels) on descriptors; difference='cosine' usually suits CNN descriptors better"
            );
            PyErr::warn(
                py,
                &py.get_type::<pyo3::exceptions::PyUserWarning>(),
                &std::ffi::CString::new(note)?,
                2,
            )?;
        }
        Ok(Difference::Sad)
    }
}

/// Single-frame matching: cosine similarity or negative L2 distance.
#[pyfunction]
#[pyo3(signature = (reference=None, query=None, *, metric=None, matrix=None, matrix_kind="difference", resize=None, patch=8, no_patch_norm=false))]
fn pairwise<'py>(
    py: Python<'py>,
    reference: Option<Bound<'py, PyAny>>,
    query: Option<Bound<'py, PyAny>>,
    metric: Option<&str>,
    matrix: Option<PyArrayLike2<'py, f32, AllowTypeChange>>,
    matrix_kind: &'py str,
    resize: Option<(u32, u32)>,
    patch: usize,
    no_patch_norm: bool,
) -> PyResult<Matches> {
    let mut p = PairwiseParams::new();
    given!(p; metric = metric.map(|m| choice("metric", m)).transpose()?);
    let inputs = Inputs {
        matrix,
        matrix_kind,
        ..Inputs::traversals(reference, query, pixel_params(resize, patch, no_patch_norm))
    };
    inputs.run(py, MethodSpec::Pairwise(p), None)
}

/// SeqSLAM exactly as OpenSeqSLAM (see `spl-match seqslam --help`).
#[pyfunction]
#[pyo3(signature = (reference=None, query=None, *, ds=None, vmin=None, vmax=None, r_window=None, window=None, difference=None, no_contrast=false, contrast_r=None, matrix=None, matrix_kind="difference", resize=None, patch=8, no_patch_norm=false))]
fn seqslam<'py>(
    py: Python<'py>,
    reference: Option<Bound<'py, PyAny>>,
    query: Option<Bound<'py, PyAny>>,
    ds: Option<usize>,
    vmin: Option<f64>,
    vmax: Option<f64>,
    r_window: Option<usize>,
    window: Option<&str>,
    difference: Option<&str>,
    no_contrast: bool,
    contrast_r: Option<usize>,
    matrix: Option<PyArrayLike2<'py, f32, AllowTypeChange>>,
    matrix_kind: &'py str,
    resize: Option<(u32, u32)>,
    patch: usize,
    no_patch_norm: bool,
) -> PyResult<Matches> {
    let inputs = Inputs {
        matrix,
        matrix_kind,
        ..Inputs::traversals(reference, query, pixel_params(resize, patch, no_patch_norm))
    };
    let mut p = SeqSlamParams::new()
        .difference(inputs.difference(py, "seqslam", difference)?)
        .contrast_enhancement(!no_contrast);
    given!(p; ds = ds, vmin = vmin, vmax = vmax, r_window = r_window,
        window = window.map(|w| choice("window", w)).transpose()?, contrast_r = contrast_r);
    inputs.run(py, MethodSpec::SeqSlam(p), None)
}

/// Delta Descriptors matched by cosine similarity.
#[pyfunction]
#[pyo3(signature = (reference, query, *, l=None, resize=None, patch=8, no_patch_norm=false))]
fn delta<'py>(
    py: Python<'py>,
    reference: Bound<'py, PyAny>,
    query: Bound<'py, PyAny>,
    l: Option<usize>,
    resize: Option<(u32, u32)>,
    patch: usize,
    no_patch_norm: bool,
) -> PyResult<Matches> {
    let mut p = DeltaParams::new();
    given!(p; l = l);
    Inputs::traversals(
        Some(reference),
        Some(query),
        pixel_params(resize, patch, no_patch_norm),
    )
    .run(py, MethodSpec::Delta(p), None)
}

/// HMM after Hansen & Browning 2014 (Viterbi over the last `length` frames).
#[pyfunction]
#[pyo3(signature = (reference=None, query=None, *, length=None, min_step=None, max_step=None, p_advance=None, no_place_prior=false, r_window=None, difference=None, no_contrast=false, contrast_r=None, matrix=None, matrix_kind="difference", resize=None, patch=8, no_patch_norm=false))]
fn hmm<'py>(
    py: Python<'py>,
    reference: Option<Bound<'py, PyAny>>,
    query: Option<Bound<'py, PyAny>>,
    length: Option<usize>,
    min_step: Option<usize>,
    max_step: Option<usize>,
    p_advance: Option<f64>,
    no_place_prior: bool,
    r_window: Option<usize>,
    difference: Option<&str>,
    no_contrast: bool,
    contrast_r: Option<usize>,
    matrix: Option<PyArrayLike2<'py, f32, AllowTypeChange>>,
    matrix_kind: &'py str,
    resize: Option<(u32, u32)>,
    patch: usize,
    no_patch_norm: bool,
) -> PyResult<Matches> {
    let inputs = Inputs {
        matrix,
        matrix_kind,
        ..Inputs::traversals(reference, query, pixel_params(resize, patch, no_patch_norm))
    };
    let mut p = HmmParams::new()
        .difference(inputs.difference(py, "hmm", difference)?)
        .contrast_enhancement(!no_contrast)
        .place_prior(!no_place_prior);
    given!(p; length = length, min_step = min_step, max_step = max_step,
        p_advance = p_advance, r_window = r_window, contrast_r = contrast_r);
    inputs.run(py, MethodSpec::Hmm(p), None)
}

/// ABLE: distance of the concatenated descriptors of the last `length` frames.
#[pyfunction]
#[pyo3(signature = (reference=None, query=None, *, length=None, distance=None, matrix=None, matrix_kind="difference", resize=None, patch=8, no_patch_norm=false))]
fn able<'py>(
    py: Python<'py>,
    reference: Option<Bound<'py, PyAny>>,
    query: Option<Bound<'py, PyAny>>,
    length: Option<usize>,
    distance: Option<&str>,
    matrix: Option<PyArrayLike2<'py, f32, AllowTypeChange>>,
    matrix_kind: &'py str,
    resize: Option<(u32, u32)>,
    patch: usize,
    no_patch_norm: bool,
) -> PyResult<Matches> {
    let mut p = AbleParams::new();
    given!(p; length = length, distance = distance.map(|d| choice("distance", d)).transpose()?);
    let inputs = Inputs {
        matrix,
        matrix_kind,
        ..Inputs::traversals(reference, query, pixel_params(resize, patch, no_patch_norm))
    };
    inputs.run(py, MethodSpec::Able(p), None)
}

/// OPR: lazy best-first search in the data-association graph.
#[pyfunction]
#[pyo3(signature = (reference=None, query=None, *, fan_out=None, expansion_rate=None, non_match_cost=None, output=None, matrix=None, matrix_kind="similarity", resize=None, patch=8, no_patch_norm=false))]
fn opr<'py>(
    py: Python<'py>,
    reference: Option<Bound<'py, PyAny>>,
    query: Option<Bound<'py, PyAny>>,
    fan_out: Option<usize>,
    expansion_rate: Option<f64>,
    non_match_cost: Option<f64>,
    output: Option<&str>,
    matrix: Option<PyArrayLike2<'py, f32, AllowTypeChange>>,
    matrix_kind: &'py str,
    resize: Option<(u32, u32)>,
    patch: usize,
    no_patch_norm: bool,
) -> PyResult<Matches> {
    let mut p = OprParams::new();
    given!(p; fan_out = fan_out, expansion_rate = expansion_rate, non_match_cost = non_match_cost,
        output = output.map(|o| choice("output", o)).transpose()?);
    let inputs = Inputs {
        matrix,
        matrix_kind,
        ..Inputs::traversals(reference, query, pixel_params(resize, patch, no_patch_norm))
    };
    inputs.run(py, MethodSpec::Opr(p), None)
}

/// VPR: OPR's lazy search that relocalises by hashing when lost.
#[pyfunction]
#[pyo3(signature = (reference, query, *, fan_out=None, expansion_rate=None, non_match_cost=None, lost_window=None, lost_ratio=None, candidate_fraction=None, output=None, resize=None, patch=8, no_patch_norm=false))]
fn vpr<'py>(
    py: Python<'py>,
    reference: Bound<'py, PyAny>,
    query: Bound<'py, PyAny>,
    fan_out: Option<usize>,
    expansion_rate: Option<f64>,
    non_match_cost: Option<f64>,
    lost_window: Option<usize>,
    lost_ratio: Option<f64>,
    candidate_fraction: Option<f64>,
    output: Option<&str>,
    resize: Option<(u32, u32)>,
    patch: usize,
    no_patch_norm: bool,
) -> PyResult<Matches> {
    let mut p = VprParams::new();
    given!(p; fan_out = fan_out, expansion_rate = expansion_rate, non_match_cost = non_match_cost,
        lost_window = lost_window, lost_ratio = lost_ratio, candidate_fraction = candidate_fraction,
        output = output.map(|o| choice("output", o)).transpose()?);
    Inputs::traversals(
        Some(reference),
        Some(query),
        pixel_params(resize, patch, no_patch_norm),
    )
    .run(py, MethodSpec::Vpr(p), None)
}

/// ISM: the shortest path through the data-association graph (offline).
#[pyfunction]
#[pyo3(signature = (reference=None, query=None, *, fan_out=None, non_matching_cost=None, fan_out_window=None, matrix=None, matrix_kind="difference", resize=None, patch=8, no_patch_norm=false))]
fn ism<'py>(
    py: Python<'py>,
    reference: Option<Bound<'py, PyAny>>,
    query: Option<Bound<'py, PyAny>>,
    fan_out: Option<usize>,
    non_matching_cost: Option<f64>,
    fan_out_window: Option<&str>,
    matrix: Option<PyArrayLike2<'py, f32, AllowTypeChange>>,
    matrix_kind: &'py str,
    resize: Option<(u32, u32)>,
    patch: usize,
    no_patch_norm: bool,
) -> PyResult<Matches> {
    let mut p = IsmParams::new();
    given!(p; fan_out = fan_out, non_matching_cost = non_matching_cost,
        window = fan_out_window.map(|w| choice("fan_out_window", w)).transpose()?);
    let inputs = Inputs {
        matrix,
        matrix_kind,
        ..Inputs::traversals(reference, query, pixel_params(resize, patch, no_patch_norm))
    };
    inputs.run(py, MethodSpec::Ism(p), None)
}

/// MCN: sLSBH codes into a minicolumn network that learns the reference.
#[pyfunction]
#[pyo3(signature = (reference, query, *, projection_dim=None, sparsity=None, cells_per_column=None, connections_per_column=None, min_column_activity=None, columns_per_pattern=None, max_active_columns=None, prob_additional_connection=None, ties=None, projection=None, seed=None, resize=None, patch=8, no_patch_norm=false))]
fn mcn<'py>(
    py: Python<'py>,
    reference: Bound<'py, PyAny>,
    query: Bound<'py, PyAny>,
    projection_dim: Option<usize>,
    sparsity: Option<f64>,
    cells_per_column: Option<usize>,
    connections_per_column: Option<usize>,
    min_column_activity: Option<f64>,
    columns_per_pattern: Option<usize>,
    max_active_columns: Option<usize>,
    prob_additional_connection: Option<f64>,
    ties: Option<&str>,
    projection: Option<&str>,
    seed: Option<u64>,
    resize: Option<(u32, u32)>,
    patch: usize,
    no_patch_norm: bool,
) -> PyResult<Matches> {
    let mut p = McnParams::new();
    given!(p; projection_dim = projection_dim, sparsity = sparsity,
        cells_per_column = cells_per_column, connections_per_column = connections_per_column,
        min_column_activity = min_column_activity, columns_per_pattern = columns_per_pattern,
        max_active_columns = max_active_columns,
        prob_additional_connection = prob_additional_connection,
        ties = ties.map(|t| choice("ties", t)).transpose()?,
        random_projection = projection.map(|t| choice("projection", t)).transpose()?,
        seed = seed);
    Inputs::traversals(
        Some(reference),
        Some(query),
        pixel_params(resize, patch, no_patch_norm),
    )
    .run(py, MethodSpec::Mcn(p), None)
}

/// The fusion filter's parameters from its keyword arguments (shared with
/// `spl.FusionFilter`).
#[allow(clippy::type_complexity)]
pub(crate) fn fusion_params(
    no_vision: bool,
    vision_outlier: Option<f64>,
    vision_factors: Option<Vec<f64>>,
    vision_snr: Option<f64>,
    sigma_steps: Option<Vec<f64>>,
    position_outlier: Option<f64>,
    speeds: Option<Vec<f64>>,
    speed_prior: Option<Vec<f64>>,
    jump: Option<f64>,
    forget: Option<f64>,
    confidence_radius: Option<usize>,
    hub_frames: Option<f64>,
    similarity_dim: Option<usize>,
    rescore: Option<usize>,
) -> FusionParams {
    let mut p = FusionParams::new()
        .vision(!no_vision)
        .vision_snr(vision_snr)
        .similarity_dim(similarity_dim);
    given!(p; vision_outlier = vision_outlier, vision_factors = vision_factors,
        sigma_steps = sigma_steps, position_outlier = position_outlier, speeds = speeds,
        speed_prior = speed_prior, jump = jump, forget = forget,
        confidence_radius = confidence_radius, hub_frames = hub_frames, rescore = rescore);
    p
}

/// Positions `[frames × 2]` from an array or a CSV/.npy file (as `spl-match`
/// reads them).
pub(crate) fn positions(what: &str, obj: &Bound<'_, PyAny>) -> PyResult<ndarray::Array2<f64>> {
    if let Ok(p) = obj.extract::<std::path::PathBuf>() {
        return spl_core::positions::read(&p).map_err(error);
    }
    let a = obj
        .extract::<PyArrayLike2<'_, f64, AllowTypeChange>>()
        .map_err(|e| {
            crate::SplError::new_err(format!(
                "{what}: needs a [frames × 2] array of x,y or a CSV/.npy file ({e})"
            ))
        })?;
    let a = a.as_array().to_owned();
    spl_core::perturb::check_positions(what, a.view()).map_err(error)?;
    Ok(a)
}

/// The fusion filter of vision and positions (not in the paper).
#[pyfunction]
#[pyo3(signature = (reference, query, *, reference_positions=None, query_positions=None, no_vision=false, vision_outlier=None, vision_factors=None, vision_snr=None, sigma_steps=None, position_outlier=None, speeds=None, speed_prior=None, jump=None, forget=None, confidence_radius=None, hub_frames=None, similarity_dim=None, rescore=None, resize=None, patch=8, no_patch_norm=false))]
fn fusion<'py>(
    py: Python<'py>,
    reference: Bound<'py, PyAny>,
    query: Bound<'py, PyAny>,
    reference_positions: Option<Bound<'py, PyAny>>,
    query_positions: Option<Bound<'py, PyAny>>,
    no_vision: bool,
    vision_outlier: Option<f64>,
    vision_factors: Option<Vec<f64>>,
    vision_snr: Option<f64>,
    sigma_steps: Option<Vec<f64>>,
    position_outlier: Option<f64>,
    speeds: Option<Vec<f64>>,
    speed_prior: Option<Vec<f64>>,
    jump: Option<f64>,
    forget: Option<f64>,
    confidence_radius: Option<usize>,
    hub_frames: Option<f64>,
    similarity_dim: Option<usize>,
    rescore: Option<usize>,
    resize: Option<(u32, u32)>,
    patch: usize,
    no_patch_norm: bool,
) -> PyResult<Matches> {
    let params = fusion_params(
        no_vision,
        vision_outlier,
        vision_factors,
        vision_snr,
        sigma_steps,
        position_outlier,
        speeds,
        speed_prior,
        jump,
        forget,
        confidence_radius,
        hub_frames,
        similarity_dim,
        rescore,
    );
    let pos = match (reference_positions, query_positions) {
        (Some(r), Some(q)) => Some((
            positions("reference_positions", &r)?,
            positions("query_positions", &q)?,
        )),
        (None, None) => None,
        _ => {
            return Err(crate::SplError::new_err(
                "give both reference_positions and query_positions, or neither",
            ))
        }
    };
    if no_vision && pos.is_none() {
        return Err(crate::SplError::new_err(
            "no_vision (positions only) needs reference_positions and query_positions",
        ));
    }
    Inputs::traversals(
        Some(reference),
        Some(query),
        pixel_params(resize, patch, no_patch_norm),
    )
    .run(
        py,
        MethodSpec::Fusion {
            params,
            positions: None,
        },
        pos,
    )
}
