//! Inputs (descriptor arrays or image folders) and the `Matches` class.

use crate::error;
use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLike2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use spl_baselines::PixelParams;
use spl_core::{Match, MatchOutput, ScoreMatrix};
use std::path::PathBuf;

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Matches>()?;
    m.add_function(wrap_pyfunction!(pixels, m)?)?;
    Ok(())
}

/// A traversal given from Python: a `[frames × dim]` array (any real dtype,
/// used as float32), or the path of a folder of images for the pixel front-end.
pub(crate) enum Traversal<'py> {
    Array(PyArrayLike2<'py, f32, AllowTypeChange>),
    Folder(PathBuf),
}

impl<'py> Traversal<'py> {
    pub(crate) fn extract(what: &str, obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        if let Ok(p) = obj.extract::<PathBuf>() {
            return Ok(Traversal::Folder(p));
        }
        obj.extract::<PyArrayLike2<'py, f32, AllowTypeChange>>()
            .map(Traversal::Array)
            .map_err(|e| {
                crate::SplError::new_err(format!(
                    "{what}: needs a 2-D array [frames × dim] of numbers or the path of an image folder ({e})"
                ))
            })
    }

    /// The rows: the array as it is (a view when it is float32 already), or
    /// the folder through the pixel front-end.
    pub(crate) fn rows(&self, py: Python<'_>, pixel: &PixelParams) -> PyResult<Rows<'_>> {
        Ok(match self {
            Traversal::Array(a) => Rows::View(a.as_array()),
            Traversal::Folder(dir) => {
                let front = pixel.check().map_err(error)?;
                let dir = dir.clone();
                let t = py.detach(move || front.load_folder(&dir)).map_err(error)?;
                Rows::Owned(t.pixels)
            }
        })
    }

    pub(crate) fn is_folder(&self) -> bool {
        matches!(self, Traversal::Folder(_))
    }
}

/// A traversal's rows, borrowed from numpy or made by the pixel front-end.
pub(crate) enum Rows<'a> {
    View(ndarray::ArrayView2<'a, f32>),
    Owned(ndarray::Array2<f32>),
}

impl Rows<'_> {
    pub(crate) fn view(&self) -> ndarray::ArrayView2<'_, f32> {
        match self {
            Rows::View(v) => v.view(),
            Rows::Owned(a) => a.view(),
        }
    }
}

/// OpenSeqSLAM's pixel front-end on a folder of images (natural order of
/// names): grey, optional resize to (width, height), patch normalisation
/// with `patch`×`patch` patches. Returns `[frames × (height·width)]`
/// float32 rows, as `spl-match` feeds a folder to every method.
#[pyfunction]
#[pyo3(signature = (folder, *, resize=None, patch=8, no_patch_norm=false))]
pub(crate) fn pixels<'py>(
    py: Python<'py>,
    folder: PathBuf,
    resize: Option<(u32, u32)>,
    patch: usize,
    no_patch_norm: bool,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let p = pixel_params(resize, patch, no_patch_norm);
    let t = Traversal::Folder(folder);
    let rows = t.rows(py, &p)?;
    Ok(match rows {
        Rows::Owned(a) => PyArray2::from_owned_array(py, a),
        Rows::View(v) => PyArray2::from_owned_array(py, v.to_owned()),
    })
}

pub(crate) fn pixel_params(
    resize: Option<(u32, u32)>,
    patch: usize,
    no_patch_norm: bool,
) -> PixelParams {
    PixelParams::new()
        .resize(resize)
        .patch(patch)
        .patch_normalise(!no_patch_norm)
}

/// The best match per query of a method, with its score matrix.
///
/// `best[q]`: the reference index of query q's best match, −1 where the
/// method gave none (unscored). `confidence[q]`: its confidence (higher =
/// more confident), NaN where unscored. `scores`: the `[reference × query]`
/// float32 matrix (higher = better, NaN columns unscored), or None.
/// `method` and `params` name the method and its validated parameters as
/// `spl-match`'s run.json does. A Matches is immutable: its arrays are copies.
///
/// Build one from your own method's output with `Matches(best, confidence,
/// scores=None, method="mine")` to evaluate it with `spl.evaluate`.
#[pyclass(module = "spl", frozen)]
pub(crate) struct Matches {
    pub(crate) inner: spl_core::Matches,
    pub(crate) score_matrix: Option<std::sync::Arc<ScoreMatrix>>,
    #[pyo3(get)]
    pub(crate) method: String,
    params_json: String,
    #[pyo3(get)]
    pub(crate) warnings: Vec<String>,
    /// What the confidence means for this method.
    #[pyo3(get)]
    pub(crate) confidence_meaning: String,
    scores_cache: PyOnceLock<Py<PyArray2<f32>>>,
}

impl Matches {
    pub(crate) fn of(m: spl_baselines::run::Matched) -> Self {
        let MatchOutput { scores, matches } = m.output;
        Matches {
            inner: matches,
            score_matrix: Some(std::sync::Arc::new(scores)),
            method: m.method,
            params_json: m.params.to_string(),
            warnings: m.warnings,
            confidence_meaning: m.confidence.to_string(),
            scores_cache: PyOnceLock::new(),
        }
    }
}

#[pymethods]
impl Matches {
    #[new]
    #[pyo3(signature = (best, confidence, scores=None, method="user".to_string()))]
    fn new(
        best: Vec<i64>,
        confidence: Vec<f64>,
        scores: Option<PyArrayLike2<'_, f32, AllowTypeChange>>,
        method: String,
    ) -> PyResult<Self> {
        if best.len() != confidence.len() {
            return Err(crate::SplError::new_err(format!(
                "best has {} queries but confidence has {}",
                best.len(),
                confidence.len()
            )));
        }
        let mut out = Vec::with_capacity(best.len());
        for (q, (&b, &c)) in best.iter().zip(&confidence).enumerate() {
            out.push(match b {
                -1 => None,
                b if b < 0 => {
                    return Err(crate::SplError::new_err(format!(
                        "best[{q}] = {b}: a reference index, or -1 for no match"
                    )))
                }
                b => {
                    if c.is_nan() {
                        return Err(crate::SplError::new_err(format!(
                            "query {q} has a best match (reference {b}) with a NaN confidence; give it best = -1 instead"
                        )));
                    }
                    Some(Match {
                        reference: b as usize,
                        score: c as f32,
                    })
                }
            });
        }
        let score_matrix = match scores {
            Some(s) => {
                let s = s.as_array().to_owned();
                if s.ncols() != best.len() {
                    return Err(crate::SplError::new_err(format!(
                        "scores is [{} × {}] but there are {} queries: it must be [reference × query]",
                        s.nrows(),
                        s.ncols(),
                        best.len()
                    )));
                }
                Some(std::sync::Arc::new(ScoreMatrix::new(s)))
            }
            None => None,
        };
        Ok(Matches {
            inner: spl_core::Matches { best: out },
            score_matrix,
            method,
            params_json: "{}".into(),
            warnings: Vec::new(),
            confidence_meaning: "given".into(),
            scores_cache: PyOnceLock::new(),
        })
    }

    /// Best reference per query (int64), −1 where unscored.
    #[getter]
    fn best<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let v: Vec<i64> = self
            .inner
            .best
            .iter()
            .map(|m| m.map_or(-1, |m| m.reference as i64))
            .collect();
        PyArray1::from_vec(py, v)
    }

    /// Confidence of each best match (float64), NaN where unscored.
    #[getter]
    fn confidence<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let v: Vec<f64> = self
            .inner
            .best
            .iter()
            .map(|m| m.map_or(f64::NAN, |m| m.score as f64))
            .collect();
        PyArray1::from_vec(py, v)
    }

    /// The `[reference × query]` score matrix (float32, read-only), or None.
    #[getter]
    fn scores<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f32>>> {
        let s = self.score_matrix.as_ref()?;
        let a = self.scores_cache.get_or_init(py, || {
            let a = PyArray2::from_owned_array(py, s.scores.clone());
            a.readwrite().make_nonwriteable();
            a.unbind()
        });
        Some(a.bind(py).clone())
    }

    /// The method's validated parameters, as a dict.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("json")?
            .call_method1("loads", (&self.params_json,))
    }

    fn __len__(&self) -> usize {
        self.inner.best.len()
    }

    fn __repr__(&self) -> String {
        let matched = self.inner.best.iter().filter(|m| m.is_some()).count();
        let shape = self
            .score_matrix
            .as_ref()
            .map_or("no scores".to_string(), |s| {
                format!("scores {}×{}", s.n_reference(), s.n_query())
            });
        format!(
            "Matches(method={:?}, queries={}, matched={matched}, {shape})",
            self.method,
            self.inner.best.len()
        )
    }
}
