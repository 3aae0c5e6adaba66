//! The query perturbations of `spl-perturb`, on arrays.

use crate::{choice_str, error};
use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLike2};
use pyo3::prelude::*;
use spl_core::perturb::{Perturbation, Unit};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Perturbed>()?;
    m.add_function(wrap_pyfunction!(perturb, m)?)
}

/// A query traversal after `spl.perturb`: row i of `descriptors`,
/// `positions` (perturbed) and `true_positions` (unperturbed, the ground
/// truth) is original frame `frames[i]`; `jumps` lists the rows where a piece
/// other than the first starts; `scale` is what one unit of noise and offset
/// came to in the positions' units.
#[pyclass(module = "spl", frozen, get_all)]
pub(crate) struct Perturbed {
    descriptors: Py<PyArray2<f32>>,
    positions: Py<PyArray2<f64>>,
    true_positions: Py<PyArray2<f64>>,
    frames: Py<PyArray1<i64>>,
    jumps: Vec<usize>,
    scale: f64,
}

/// Resamples a query traversal and perturbs its positions, as `spl-perturb`
/// does: speed first (descriptors and positions selected by one frame list),
/// then drift, noise and offset on the positions, last the cut into
/// `pieces` played out of order. Each component draws from its own
/// generator derived from `seed`. `unit`: "native" (the positions' units)
/// or "steps" (mean inter-frame steps) for `noise` and `offset`.
#[pyfunction]
#[pyo3(signature = (descriptors, positions, *, noise=0.0, drift=0.0, offset=(0.0, 0.0), speed=1.0, speed_variation=0.0, speed_period=100.0, pieces=1, unit="native", seed=0))]
fn perturb(
    py: Python<'_>,
    descriptors: PyArrayLike2<'_, f32, AllowTypeChange>,
    positions: PyArrayLike2<'_, f64, AllowTypeChange>,
    noise: f64,
    drift: f64,
    offset: (f64, f64),
    speed: f64,
    speed_variation: f64,
    speed_period: f64,
    pieces: usize,
    unit: &str,
    seed: u64,
) -> PyResult<Perturbed> {
    let unit: Unit = choice_str("unit", unit)?;
    let p = Perturbation {
        noise,
        drift,
        offset: [offset.0, offset.1],
        speed,
        speed_variation,
        speed_period,
        pieces,
        unit,
        seed,
    };
    let (d, pos) = (descriptors.as_array(), positions.as_array());
    let out = py.detach(|| p.apply(d, pos)).map_err(error)?;
    Ok(Perturbed {
        descriptors: PyArray2::from_owned_array(py, out.descriptors).unbind(),
        positions: PyArray2::from_owned_array(py, out.positions).unbind(),
        true_positions: PyArray2::from_owned_array(py, out.true_positions).unbind(),
        frames: PyArray1::from_vec(py, out.frames.iter().map(|&f| f as i64).collect()).unbind(),
        jumps: out.jumps,
        scale: out.scale,
    })
}
