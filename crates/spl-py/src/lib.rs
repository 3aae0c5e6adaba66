//! The Python package `spl`: spl's sequence matchers, fusion filter,
//! evaluator and query perturbations on numpy arrays.
//!
//! Nothing here computes anything of its own. Every function converts its
//! Python arguments into the parameters the command-line tools build from
//! their flags and calls the same library functions they call
//! (`spl_baselines::run::match_traversals` as `spl-match` does,
//! `spl_eval::truth::build` and `spl_eval::evaluate` as `spl-eval evaluate`
//! does, `spl_core::perturb::Perturbation::apply` as `spl-perturb` does), so
//! that the CLI and the package share one implementation. The work runs with
//! the GIL released. No libtorch: SPL's learned models stay in the CLI.

mod arrays;
mod evaluate;
mod matchers;
mod perturb;
mod streaming;

use pyo3::prelude::*;

pyo3::create_exception!(
    spl,
    SplError,
    pyo3::exceptions::PyValueError,
    "An input or parameter spl cannot use; the message is the one the command-line tools print."
);

/// Any error of the libraries, as a `SplError` carrying its message (with its causes).
pub(crate) fn error(e: impl std::fmt::Display) -> PyErr {
    SplError::new_err(e.to_string())
}

/// `T`'s value named `s`, as the CLI's `--name s` would parse it.
pub(crate) fn choice<T: clap::ValueEnum>(name: &str, s: &str) -> PyResult<T> {
    T::from_str(s, false).map_err(|_| {
        let names: Vec<String> = T::value_variants()
            .iter()
            .filter_map(|v| v.to_possible_value())
            .map(|p| p.get_name().to_string())
            .collect();
        SplError::new_err(format!(
            "invalid value '{s}' for {name}: possible values {}",
            names.join(", ")
        ))
    })
}

/// `T` parsed from `s` by its `FromStr` (whose error names the value).
pub(crate) fn choice_str<T>(_name: &str, s: &str) -> PyResult<T>
where
    T: std::str::FromStr,
    T::Err: std::fmt::Display,
{
    s.parse::<T>().map_err(error)
}

#[pymodule]
fn _spl(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("SplError", m.py().get_type::<SplError>())?;
    m.add_function(wrap_pyfunction!(threads, m)?)?;
    arrays::register(m)?;
    matchers::register(m)?;
    streaming::register(m)?;
    evaluate::register(m)?;
    perturb::register(m)?;
    Ok(())
}

/// The worker threads spl's parallel work uses (all cores unless the
/// environment variable RAYON_NUM_THREADS, read at the first call, says
/// otherwise).
#[pyfunction]
fn threads() -> usize {
    rayon::current_num_threads()
}
