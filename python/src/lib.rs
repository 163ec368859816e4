//! `empowered._core`: the pyo3 + numpy extension behind the `empowered` Python package.
//!
//! The bindings are thin: every class wraps one Rust type, keyword arguments are
//! deserialised into the Rust config structs with serde (so a new config field is settable
//! from Python without a change here), and pickling goes through the same serde
//! representation. Bad input becomes `ValueError` with the Rust error's message; anything
//! that can only be a bug of ours becomes `RuntimeError`.
//!
//! Each family has a real base class that holds its Rust value behind a trait object and
//! carries the methods the family shares, so that they are written once:
//! `SearchAlgorithm` (module `algorithms`), `ContextualSearchAlgorithm` (`contextual`) and
//! `Task` (`tasks`); `MixtureEmpoweredSkills` (`mixture`), whose distribution is a mixture,
//! stands alone. The subclasses add their constructor, their `tell` signature and
//! their own accessors. `convert` holds the numpy, config and pickle glue.

mod algorithms;
mod bench;
mod contextual;
mod convert;
mod gaussian;
mod metrics;
mod mixture;
mod opponent;
mod report;
mod skills;
mod tasks;

use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<gaussian::Gaussian>()?;
    m.add_class::<report::UpdateReport>()?;
    for add in [
        algorithms::add_classes,
        contextual::add_classes,
        mixture::add_classes,
        tasks::add_classes,
        skills::add_classes,
        opponent::add,
    ] {
        add(m)?;
    }
    m.add_function(wrap_pyfunction!(metrics::gaussian_entropy, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::knn_entropy, m)?)?;
    m.add_function(wrap_pyfunction!(bench::_time_ask_tell, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
