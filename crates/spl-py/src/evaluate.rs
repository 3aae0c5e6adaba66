//! `spl.evaluate`: the evaluation of `spl-eval evaluate` on `Matches`.

use crate::arrays::Matches;
use crate::{error, SplError};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use spl_core::RunFrames;
use spl_eval::truth::{self, Rows};
use spl_eval::{
    Convention, Coordinates, EvalSettings, GroundTruth, GroundTruthChoice, MethodInput,
    MethodResult, QuerySelection,
};
use std::path::PathBuf;

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Metrics>()?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)
}

/// Every metric of one method on the evaluated queries, as `spl-eval
/// evaluate` computes them (SPEC §5: the exact PR curve of single best
/// matches over every distinct confidence, AUC by the trapezoid rule,
/// recall at 100 % precision, recall@N from the score matrix, AUC against
/// tolerance). `to_dict()` gives everything as metrics.json holds it.
#[pyclass(module = "spl", frozen)]
pub(crate) struct Metrics {
    result: MethodResult,
    /// The evaluated query columns.
    queries: Vec<usize>,
    #[pyo3(get)]
    queries_with_true_match: usize,
    /// The ground truth, in words (kind, tolerance, mapping).
    ground_truth: String,
    /// Defaults taken and other remarks, as the CLI's report lists them.
    #[pyo3(get)]
    notes: Vec<String>,
}

#[pymethods]
impl Metrics {
    /// The method's label.
    #[getter]
    fn label(&self) -> &str {
        &self.result.label
    }
    /// Area under the PR curve (0…1).
    #[getter]
    fn auc(&self) -> f64 {
        self.result.auc
    }
    /// Recall at 100 % precision (0…1).
    #[getter]
    fn r_at_100p(&self) -> f64 {
        self.result.recall_at_100_precision
    }
    /// Best-match recall@1 over the queries with a true match.
    #[getter]
    fn recall_at_1(&self) -> f64 {
        self.result.recall_at_1
    }
    /// Precision of each point of the PR curve (the first is (recall 0, precision 1)).
    #[getter]
    fn precision<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_iter(py, self.result.pr.points.iter().map(|p| p.precision))
    }
    /// Recall of each point of the PR curve.
    #[getter]
    fn recall<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_iter(py, self.result.pr.points.iter().map(|p| p.recall))
    }
    /// The confidence threshold of each point (NaN for the start point).
    #[getter]
    fn thresholds<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_iter(
            py,
            self.result
                .pr
                .points
                .iter()
                .map(|p| p.threshold.unwrap_or(f64::NAN)),
        )
    }
    /// recall@N from the score matrix, {N: recall}; None without one.
    #[getter]
    fn recall_at_n(&self) -> Option<std::collections::BTreeMap<usize, f64>> {
        self.result
            .recall_at_k
            .as_ref()
            .map(|v| v.iter().copied().collect())
    }
    /// AUC against tolerance: (tolerances, AUCs) as two arrays.
    #[getter]
    fn auc_vs_tolerance<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let s = &self.result.sweep;
        (
            PyArray1::from_iter(py, s.iter().map(|p| p.tolerance.value())),
            PyArray1::from_iter(py, s.iter().map(|p| p.auc)),
        )
    }
    /// The evaluated query indices (int64).
    #[getter]
    fn queries<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_iter(py, self.queries.iter().map(|&q| q as i64))
    }
    /// The ground truth, in words.
    #[getter]
    fn ground_truth(&self) -> &str {
        &self.ground_truth
    }
    /// Frames to relocalise after each jump (with `jumps`): a dict of
    /// `frames`, `median`, `worst`, `lost`; None without jumps.
    #[getter]
    fn relocalisation<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        match &self.result.relocalisation {
            Some(r) => Ok(Some(json_to_py(
                py,
                &serde_json::to_value(r).map_err(error)?,
            )?)),
            None => Ok(None),
        }
    }
    /// Every metric, as `spl-eval evaluate`'s metrics.json holds a method's.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &serde_json::to_value(&self.result).map_err(error)?)
    }
    fn __repr__(&self) -> String {
        format!(
            "Metrics(label={:?}, auc={:.4}, r_at_100p={:.4}, queries={}, ground_truth={:?})",
            self.result.label,
            self.result.auc,
            self.result.recall_at_100_precision,
            self.queries.len(),
            self.ground_truth
        )
    }
}

fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (v.to_string(),))
}

/// The methods to evaluate: one `Matches`, or a dict of label → Matches, or
/// a list of them (labelled by their method).
fn methods(obj: &Bound<'_, PyAny>) -> PyResult<(Vec<MethodInput>, bool)> {
    let one = |label: String, m: &Matches| {
        MethodInput::shared(&label, m.score_matrix.clone(), Some(m.inner.clone())).map_err(error)
    };
    if let Ok(m) = obj.cast::<Matches>() {
        let m = m.get();
        return Ok((vec![one(m.method.clone(), m)?], true));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut out = Vec::new();
        for (k, v) in d.iter() {
            let m = v
                .cast::<Matches>()
                .map_err(|_| SplError::new_err(format!("matches[{k}]: needs a spl.Matches")))?;
            out.push(one(k.str()?.to_string(), m.get())?);
        }
        return Ok((out, false));
    }
    if let Ok(l) = obj.cast::<PyList>() {
        let mut out = Vec::new();
        for (i, v) in l.iter().enumerate() {
            let m = v
                .cast::<Matches>()
                .map_err(|_| SplError::new_err(format!("matches[{i}]: needs a spl.Matches")))?;
            out.push(one(m.get().method.clone(), m.get())?);
        }
        return Ok((out, false));
    }
    Err(SplError::new_err(
        "matches: needs a spl.Matches, a dict of label → Matches, or a list of Matches",
    ))
}

/// A list of correct references per query (VPR-Bench's form, in memory):
/// one sequence of reference indices per query frame.
fn listed_references(obj: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<usize>>> {
    let mut out = Vec::new();
    for (q, row) in obj.try_iter()?.enumerate() {
        let row = row?;
        let refs: Vec<i64> = match row.extract::<i64>() {
            Ok(r) => vec![r],
            Err(_) => row.extract().map_err(|_| {
                SplError::new_err(format!(
                    "ground_truth[{q}]: needs a sequence of reference indices"
                ))
            })?,
        };
        let refs = refs
            .into_iter()
            .map(|r| {
                usize::try_from(r).map_err(|_| {
                    SplError::new_err(format!(
                        "ground_truth[{q}]: reference {r} is not an index (≥ 0)"
                    ))
                })
            })
            .collect::<PyResult<Vec<usize>>>()?;
        out.push(refs);
    }
    Ok(out)
}

/// The ground truth the keyword arguments ask for, as `spl-eval evaluate`'s
/// flags would: files through the CLI's own reader, lists and arrays in
/// memory through the same checks.
struct Truth<'py> {
    tolerance: Option<usize>,
    ground_truth: Option<Bound<'py, PyAny>>,
    query_offset: i64,
    query_map: Option<PathBuf>,
    reference_positions: Option<Bound<'py, PyAny>>,
    query_positions: Option<Bound<'py, PyAny>>,
    metres: Option<f64>,
    lat_lon: bool,
}

impl Truth<'_> {
    fn build(&self, rows: &Rows, notes: &mut Vec<String>) -> PyResult<GroundTruth> {
        let mut inputs = Vec::new();
        let conflict =
            |a: &str, b: &str| Err(SplError::new_err(format!("{a} cannot be used with {b}")));
        if let Some(rp) = &self.reference_positions {
            let (Some(qp), Some(metres)) = (&self.query_positions, self.metres) else {
                return Err(SplError::new_err(
                    "reference_positions needs query_positions and metres",
                ));
            };
            if self.tolerance.is_some() {
                return conflict("tolerance", "metres");
            }
            if self.ground_truth.is_some() || self.query_map.is_some() {
                return conflict("reference_positions", "ground_truth or query_map");
            }
            let coordinates = if self.lat_lon {
                Coordinates::LatLonDegrees
            } else {
                Coordinates::PlanarMetres
            };
            if let (Ok(r), Ok(q)) = (rp.extract::<PathBuf>(), qp.extract::<PathBuf>()) {
                let choice = GroundTruthChoice::Positions {
                    reference_positions: r,
                    query_positions: q,
                    metres,
                    coordinates,
                };
                return truth::build(&choice, rows, &mut inputs, notes).map_err(error);
            }
            let r = crate::matchers::positions("reference_positions", rp)?;
            let q = crate::matchers::positions("query_positions", qp)?;
            let names = [
                "reference_positions".to_string(),
                "query_positions".to_string(),
            ];
            return truth::by_positions([r, q], names, metres, coordinates, rows).map_err(error);
        }
        if self.query_positions.is_some() || self.metres.is_some() || self.lat_lon {
            return Err(SplError::new_err(
                "query_positions, metres and lat_lon need reference_positions",
            ));
        }
        let choice = match (&self.query_map, &self.ground_truth) {
            (Some(_), Some(_)) => return conflict("query_map", "ground_truth"),
            (Some(_), _) | (_, Some(_)) if self.query_offset != 0 => {
                return conflict("query_offset", "query_map or ground_truth")
            }
            (Some(path), None) => GroundTruthChoice::QueryMap {
                path: path.clone(),
                tolerance: self.tolerance,
            },
            (None, Some(g)) => match g.extract::<PathBuf>() {
                Ok(path) => GroundTruthChoice::File {
                    path,
                    tolerance: self.tolerance,
                },
                Err(_) => {
                    let map = listed_references(g)?;
                    return truth::listed(map, "ground_truth", self.tolerance, rows, notes)
                        .map_err(error);
                }
            },
            (None, None) => GroundTruthChoice::Frames {
                tolerance: self.tolerance,
                query_offset: self.query_offset,
            },
        };
        truth::build(&choice, rows, &mut inputs, notes).map_err(error)
    }
}

/// The evaluated queries: "common" (matched by every method), "all", a list
/// such as "9..=199" or "0..50,60", or a sequence of query frames.
fn selection(obj: &Bound<'_, PyAny>, gt: &GroundTruth) -> PyResult<QuerySelection> {
    let frames: Vec<usize> = match obj.extract::<String>() {
        Ok(s) if s == "common" => return Ok(QuerySelection::Common),
        Ok(s) if s == "all" => return Ok(QuerySelection::All),
        Ok(s) => spl_eval::io::parse_query_list(&s).map_err(error)?,
        Err(_) => obj.extract().map_err(|_| {
            SplError::new_err(
                "queries: needs \"common\", \"all\", a list such as \"9..=199\", or a sequence of query frames",
            )
        })?,
    };
    Ok(QuerySelection::Explicit(
        gt.query_columns(&frames).map_err(error)?,
    ))
}

/// Evaluates `matches` (one `spl.Matches`, or a dict label → Matches or a
/// list of them, evaluated on one common query set) as `spl-eval evaluate`
/// does. Ground truth, as its flags: by frame (`tolerance`, default 10 with
/// a note; `query_offset`), a `query_map` CSV, a `ground_truth` file
/// (VPR-Bench .npy or query,reference CSV) or list of correct references
/// per query, or positions (`reference_positions`, `query_positions`:
/// arrays or files; `metres`; `lat_lon`). Returns a `Metrics` for one
/// Matches, a dict label → Metrics otherwise.
#[pyfunction]
#[pyo3(signature = (matches, tolerance=None, ground_truth=None, *, query_offset=0, query_map=None, n_reference=None, reference_positions=None, query_positions=None, metres=None, lat_lon=false, queries=None, recall_k=None, thresholds="every-distinct-score", recall_denominator="queries-with-true-match", jumps=None, relocalised_after=spl_eval::relocalisation::DEFAULT_RUN))]
fn evaluate<'py>(
    py: Python<'py>,
    matches: &Bound<'py, PyAny>,
    tolerance: Option<usize>,
    ground_truth: Option<Bound<'py, PyAny>>,
    query_offset: i64,
    query_map: Option<PathBuf>,
    n_reference: Option<usize>,
    reference_positions: Option<Bound<'py, PyAny>>,
    query_positions: Option<Bound<'py, PyAny>>,
    metres: Option<f64>,
    lat_lon: bool,
    queries: Option<Bound<'py, PyAny>>,
    recall_k: Option<Vec<usize>>,
    thresholds: &str,
    recall_denominator: &str,
    jumps: Option<Vec<usize>>,
    relocalised_after: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let (methods, single) = methods(matches)?;
    let frames: RunFrames = spl_eval::common_frames(&methods).map_err(error)?;
    let rows = Rows::of(&methods, &frames, n_reference);
    let mut notes = Vec::new();
    let truth = Truth {
        tolerance,
        ground_truth,
        query_offset,
        query_map,
        reference_positions,
        query_positions,
        metres,
        lat_lon,
    };
    let gt = truth.build(&rows, &mut notes)?;
    let selection = match &queries {
        Some(q) => selection(q, &gt)?,
        None => QuerySelection::Common,
    };
    let mut settings = EvalSettings::paper(&gt);
    settings.convention = Convention {
        thresholds: match thresholds {
            "every-distinct-score" => spl_eval::Thresholds::EveryDistinctScore,
            "vpr-tutorial-linspace-100" => spl_eval::Thresholds::VprTutorialLinspace100,
            t => {
                return Err(SplError::new_err(format!(
                    "invalid value '{t}' for thresholds: possible values every-distinct-score, vpr-tutorial-linspace-100"
                )))
            }
        },
        recall: match recall_denominator {
            "queries-with-true-match" => spl_eval::RecallDenominator::QueriesWithTrueMatch,
            "correct-best-matches" => spl_eval::RecallDenominator::CorrectBestMatches,
            r => {
                return Err(SplError::new_err(format!(
                    "invalid value '{r}' for recall_denominator: possible values queries-with-true-match, correct-best-matches"
                )))
            }
        },
    };
    if let Some(k) = recall_k {
        settings.recall_ks = k;
    }
    if let Some(at) = jumps {
        let n_query = methods[0].matches.best.len();
        settings.jumps = Some(
            spl_eval::relocalisation::Jumps::new(at, relocalised_after, n_query).map_err(error)?,
        );
    }
    let evaluation = py
        .detach(|| spl_eval::evaluate(&methods, &gt, &selection, &settings))
        .map_err(error)?;
    let described = format!(
        "{} ({} {}), {}",
        evaluation.ground_truth.kind,
        evaluation.ground_truth.tolerance.value(),
        evaluation.ground_truth.tolerance.unit(),
        evaluation.ground_truth.detail
    );
    let mut out: Vec<(String, Metrics)> = evaluation
        .methods
        .into_iter()
        .map(|result| {
            (
                result.label.clone(),
                Metrics {
                    result,
                    queries: evaluation.queries.indices.clone(),
                    queries_with_true_match: evaluation.queries_with_true_match,
                    ground_truth: described.clone(),
                    notes: notes.clone(),
                },
            )
        })
        .collect();
    if single {
        let (_, m) = out.pop().expect("one method");
        return Ok(Bound::new(py, m)?.into_any());
    }
    let d = PyDict::new(py);
    for (label, m) in out {
        d.set_item(label, Bound::new(py, m)?)?;
    }
    Ok(d.into_any())
}
