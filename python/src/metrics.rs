//! Entropy estimates of point sets.

use crate::convert::{read_rows, size, value_error};
use pyo3::prelude::*;

fn read_points(points: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f64>>> {
    let p = read_rows("points", points, None)?;
    if p.first().is_some_and(|r| r.is_empty()) {
        return Err(value_error(
            "points has shape (N, 0); give at least one column",
        ));
    }
    if let Some((i, j)) = p
        .iter()
        .enumerate()
        .find_map(|(i, r)| r.iter().position(|v| !v.is_finite()).map(|j| (i, j)))
    {
        return Err(value_error(format!("points[{i}, {j}] is not finite")));
    }
    Ok(p)
}

/// Entropy (nats) of the Gaussian fitted to the points, an (N, d) array with N ≥ 2.
#[pyfunction]
pub(crate) fn gaussian_entropy(py: Python<'_>, points: &Bound<'_, PyAny>) -> PyResult<f64> {
    let p = read_points(points)?;
    if p.len() < 2 {
        return Err(value_error("gaussian_entropy needs at least 2 points"));
    }
    Ok(py.detach(|| empowered::metrics::gaussian_fit_entropy(&p)))
}

/// Kozachenko–Leonenko k-nearest-neighbour entropy estimate (nats); needs N > k ≥ 1.
#[pyfunction]
#[pyo3(signature = (points, k=3))]
pub(crate) fn knn_entropy(py: Python<'_>, points: &Bound<'_, PyAny>, k: i64) -> PyResult<f64> {
    let k = size("k", k)?;
    let p = read_points(points)?;
    if k == 0 || p.len() <= k {
        return Err(value_error(format!(
            "knn_entropy needs 1 ≤ k < N, got k = {k} and N = {}",
            p.len()
        )));
    }
    Ok(py.detach(|| empowered::metrics::knn_entropy(&p, k)))
}
