//! `Gaussian`, the search distribution every algorithm takes and returns.

use crate::convert::{
    check_alloc, from_state, matrix_to_array, read_square, read_vector, reduce, rows_to_array,
    size, to_state, value_error, vec_to_array, Reduced,
};
use empowered::{Gaussian as RsGaussian, GaussianRepr};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

/// A multivariate normal distribution N(mean, cov) with full covariance.
#[pyclass(module = "empowered._core", name = "Gaussian", frozen)]
#[derive(Clone)]
pub struct Gaussian {
    pub(crate) inner: RsGaussian,
}

#[pymethods]
impl Gaussian {
    #[new]
    fn new(mean: &Bound<'_, PyAny>, cov: &Bound<'_, PyAny>) -> PyResult<Self> {
        let mean = read_vector("mean", mean, None)?;
        let d = mean.len();
        let cov = read_square("cov", cov, d)?;
        let inner = RsGaussian::from_rows(mean, &cov).map_err(value_error)?;
        Ok(Gaussian { inner })
    }

    /// N(mean, variance·I).
    #[staticmethod]
    fn isotropic(mean: &Bound<'_, PyAny>, variance: f64) -> PyResult<Self> {
        let mean = read_vector("mean", mean, None)?;
        let inner = RsGaussian::isotropic(mean, variance).map_err(value_error)?;
        Ok(Gaussian { inner })
    }

    /// N(mean, diag(variances)).
    #[staticmethod]
    fn diagonal(mean: &Bound<'_, PyAny>, variances: &Bound<'_, PyAny>) -> PyResult<Self> {
        let mean = read_vector("mean", mean, None)?;
        let var = read_vector("variances", variances, Some(mean.len()))?;
        let inner = RsGaussian::diagonal(mean, var).map_err(value_error)?;
        Ok(Gaussian { inner })
    }

    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_array(py, self.inner.mean().as_slice())
    }

    #[getter]
    fn cov<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_array(py, self.inner.cov())
    }

    /// The lower Cholesky factor L of `cov` (cov = L Lᵀ), as the library holds it.
    #[getter]
    fn cholesky<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_array(py, self.inner.cholesky_factor())
    }

    /// Differential entropy in nats.
    fn entropy(&self) -> f64 {
        self.inner.entropy()
    }

    /// KL(self ‖ other).
    fn kl(&self, other: &Gaussian) -> PyResult<f64> {
        if other.inner.dim() != self.inner.dim() {
            return Err(value_error(format!(
                "KL between Gaussians of dimension {} and {}",
                self.inner.dim(),
                other.inner.dim()
            )));
        }
        Ok(self.inner.kl(&other.inner))
    }

    /// ln N(x; mean, cov).
    fn log_density(&self, x: &Bound<'_, PyAny>) -> PyResult<f64> {
        let x = read_vector("x", x, Some(self.inner.dim()))?;
        self.inner.log_density(&x).map_err(value_error)
    }

    /// `n` samples as an (n, d) array; sample i comes from the stream (seed, i), as
    /// `ask` draws them at iteration 0.
    #[pyo3(signature = (n, seed=0))]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        n: i64,
        seed: u64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = size("n", n)?;
        check_alloc(n, self.inner.dim(), "sample")?;
        let rows = empowered::sample_population(&self.inner, n, seed, 0);
        Ok(rows_to_array(py, &rows, self.inner.dim()))
    }

    fn __repr__(&self) -> String {
        format!(
            "Gaussian(dim={}, entropy={:.6})",
            self.inner.dim(),
            self.inner.entropy()
        )
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Gaussian>()
            .is_ok_and(|o| o.get().inner == self.inner)
    }

    #[staticmethod]
    fn _from_state(state: &[u8]) -> PyResult<Self> {
        let repr: GaussianRepr = from_state(state)?;
        let inner = RsGaussian::from_rows(repr.mean, &repr.cov).map_err(value_error)?;
        Ok(Gaussian { inner })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        let state = to_state(&GaussianRepr::from(slf.get().inner.clone()))?;
        reduce(slf.as_any(), state)
    }
}
