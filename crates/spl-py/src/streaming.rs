//! The fusion filter's streaming form: one `step()` per query frame, as a
//! robot would run it.

use crate::error;
use crate::matchers::{fusion_params, positions};
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1, PyArrayLike2};
use pyo3::prelude::*;
use spl_baselines::FusionFilter as Filter;

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<FusionFilter>()
}

/// The fusion filter over a reference traversal, fed one query frame at a
/// time. Built with the options of `spl.fusion` (the same defaults); each
/// `step(descriptor, position=None)` returns `(place, confidence)`: the
/// posterior's most probable reference place and its mass within
/// ±confidence_radius places. Give `reference_positions` when the steps
/// will bring positions; `no_vision=True` ignores the descriptors.
/// `spl.fusion(reference, query, …)` equals stepping through the query (up
/// to the float32 rounding of the similarities, which the batch takes from
/// one matrix product).
#[pyclass(module = "spl")]
pub(crate) struct FusionFilter {
    inner: Filter,
}

#[pymethods]
impl FusionFilter {
    #[new]
    #[pyo3(signature = (reference, *, reference_positions=None, no_vision=false, vision_outlier=None, vision_factors=None, vision_snr=None, sigma_steps=None, position_outlier=None, speeds=None, speed_prior=None, jump=None, forget=None, confidence_radius=None, hub_frames=None, similarity_dim=None, rescore=None))]
    fn new(
        py: Python<'_>,
        reference: PyArrayLike2<'_, f32, AllowTypeChange>,
        reference_positions: Option<Bound<'_, PyAny>>,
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
    ) -> PyResult<Self> {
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
        let fusion = params.check().map_err(error)?;
        let rp = reference_positions
            .map(|p| positions("reference_positions", &p))
            .transpose()?;
        let r = reference.as_array();
        let inner = py
            .detach(|| fusion.filter(r, rp.as_ref().map(|p| p.view())))
            .map_err(error)?;
        for w in inner.warnings() {
            PyErr::warn(
                py,
                &py.get_type::<pyo3::exceptions::PyUserWarning>(),
                &std::ffi::CString::new(format!("spl.FusionFilter: {w}"))?,
                1,
            )?;
        }
        Ok(FusionFilter { inner })
    }

    /// One query frame: its descriptor (the reference's dimension; ignored
    /// with no_vision) and its (x, y) position, if it has one. Returns
    /// `(place, confidence)`.
    #[pyo3(signature = (descriptor, position=None))]
    fn step(
        &mut self,
        py: Python<'_>,
        descriptor: PyArrayLike1<'_, f32, AllowTypeChange>,
        position: Option<(f64, f64)>,
    ) -> PyResult<(usize, f64)> {
        let d = descriptor.as_array();
        let owned;
        let slice = match d.as_slice() {
            Some(s) => s,
            None => {
                owned = d.to_vec();
                &owned
            }
        };
        let f = &mut self.inner;
        let s = py
            .detach(|| f.step(slice, position.map(|(x, y)| [x, y])))
            .map_err(error)?;
        Ok((s.place, s.confidence))
    }

    /// One query frame given its cosine similarity to every reference place
    /// (None with no_vision) and its position.
    #[pyo3(signature = (similarity, position=None))]
    fn step_similarity(
        &mut self,
        py: Python<'_>,
        similarity: Option<PyArrayLike1<'_, f32, AllowTypeChange>>,
        position: Option<(f64, f64)>,
    ) -> PyResult<(usize, f64)> {
        let s = similarity.as_ref().map(|s| s.as_array().to_vec());
        let f = &mut self.inner;
        let st = py
            .detach(|| f.step_similarity(s.as_deref(), position.map(|(x, y)| [x, y])))
            .map_err(error)?;
        Ok((st.place, st.confidence))
    }

    /// The posterior over the reference places after the last step (sums to 1).
    #[getter]
    fn posterior<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.posterior())
    }

    /// The weight of each model of the bank (sums to 1).
    #[getter]
    fn model_weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.model_weights())
    }

    /// Reference places.
    #[getter]
    fn n_places(&self) -> usize {
        self.inner.n_places()
    }

    /// The reference-calibrated vision signal-to-noise μ_ref in use.
    #[getter]
    fn mu_ref(&self) -> f64 {
        self.inner.mu_ref()
    }

    /// What the filter says about its inputs (e.g. a vision calibration it could not make).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.inner.warnings().to_vec()
    }
}
