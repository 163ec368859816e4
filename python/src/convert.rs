//! The glue every class shares: numpy arrays ↔ `Vec`s with shape checks, keyword
//! arguments → serde configs (through pythonize), the pickled serde state, and errors.

use empowered::nalgebra::DMatrix;
use empowered::BoxRegion;
use numpy::ndarray::{Array1, Array2};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLikeDyn};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};
use serde::de::DeserializeOwned;
use serde::Serialize;

/// The largest number of float entries one call may allocate on a caller's request
/// (`sample(n)`, a population): 2²⁸ doubles, 2 GiB.
const MAX_ENTRIES: usize = 1 << 28;

/// Bad input: the caller's to fix.
pub(crate) fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Anything that can only be a bug of ours.
pub(crate) fn runtime_error(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(e.to_string())
}

/// A shape as numpy prints it: `(3,)`, `(12, 2)`.
pub(crate) fn shape_str(shape: &[impl std::fmt::Display]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// Refuses a request for `n` × `d` floats beyond [`MAX_ENTRIES`].
pub(crate) fn check_alloc(n: usize, d: usize, what: &str) -> PyResult<()> {
    if n.checked_mul(d.max(1)).is_none_or(|e| e > MAX_ENTRIES) {
        return Err(value_error(format!(
            "{what}: {n} × {d} entries exceed the limit of {MAX_ENTRIES}"
        )));
    }
    Ok(())
}

// ------------------------------------------------------------------------------------
// numpy ↔ Vec

/// Reads a float array of any memory order and dimension (integers and lists convert).
pub(crate) fn read_array<'py>(
    name: &str,
    obj: &Bound<'py, PyAny>,
) -> PyResult<PyArrayLikeDyn<'py, f64, AllowTypeChange>> {
    obj.extract::<PyArrayLikeDyn<'py, f64, AllowTypeChange>>()
        .map_err(|e| value_error(format!("{name} must be a float array: {e}")))
}

/// Reads a float array of shape `want`, a `None` axis of any length: `(N,)`, `(N, d)`.
fn read_shaped<'py>(
    name: &str,
    obj: &Bound<'py, PyAny>,
    want: &[Option<usize>],
) -> PyResult<PyArrayLikeDyn<'py, f64, AllowTypeChange>> {
    let a = read_array(name, obj)?;
    let view = a.as_array();
    let shape = view.shape();
    let fits = shape.len() == want.len()
        && shape
            .iter()
            .zip(want)
            .all(|(s, w)| w.is_none_or(|w| *s == w));
    if !fits {
        let want: Vec<String> = want
            .iter()
            .zip(["N", "d"])
            .map(|(w, free)| w.map_or_else(|| free.to_string(), |w| w.to_string()))
            .collect();
        return Err(value_error(format!(
            "{name} has shape {}, expected {}",
            shape_str(shape),
            shape_str(&want)
        )));
    }
    drop(view);
    Ok(a)
}

/// An (N, cols) matrix as rows. `cols` is checked when given.
pub(crate) fn read_rows(
    name: &str,
    obj: &Bound<'_, PyAny>,
    cols: Option<usize>,
) -> PyResult<Vec<Vec<f64>>> {
    let a = read_shaped(name, obj, &[None, cols])?;
    Ok(a.as_array()
        .outer_iter()
        .map(|row| row.iter().copied().collect())
        .collect())
}

/// A `d` × `d` matrix as rows, with the expected shape in the error.
pub(crate) fn read_square(name: &str, obj: &Bound<'_, PyAny>, d: usize) -> PyResult<Vec<Vec<f64>>> {
    let a = read_array(name, obj)?;
    let view = a.as_array();
    if view.shape() != [d, d] {
        return Err(value_error(format!(
            "{name} has shape {}, expected ({d}, {d}) for a mean of length {d}",
            shape_str(view.shape())
        )));
    }
    Ok(view
        .outer_iter()
        .map(|row| row.iter().copied().collect())
        .collect())
}

/// A size or count from Python: refuses a negative one with a `ValueError` (an unsigned
/// parameter would answer `OverflowError: can't convert negative int to unsigned`).
pub(crate) fn size(name: &str, v: i64) -> PyResult<usize> {
    usize::try_from(v).map_err(|_| value_error(format!("{name} must be ≥ 0, got {v}")))
}

/// A vector, of length `len` when given.
pub(crate) fn read_vector(
    name: &str,
    obj: &Bound<'_, PyAny>,
    len: Option<usize>,
) -> PyResult<Vec<f64>> {
    let a = read_shaped(name, obj, &[len])?;
    Ok(a.as_array().iter().copied().collect())
}

/// The `failed` flags of a batch of `n` rollouts: None (none failed) or a sequence or
/// array of `n` booleans.
pub(crate) fn read_failed(obj: Option<&Bound<'_, PyAny>>, n: usize) -> PyResult<Vec<bool>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(Vec::new());
    };
    let flags: Vec<bool> = if let Ok(a) = obj.extract::<numpy::PyReadonlyArray1<'_, bool>>() {
        a.as_array().iter().copied().collect()
    } else {
        obj.extract::<Vec<bool>>().map_err(|_| {
            value_error(format!(
                "failed must be None or ({n},) booleans, one per rollout (True where the \
                 rollout failed and its outcome is a stand-in), got {}",
                obj.get_type()
                    .name()
                    .map_or_else(|_| "?".to_string(), |t| t.to_string())
            ))
        })?
    };
    if flags.len() != n {
        return Err(value_error(format!(
            "failed has {} entries but the batch has {n} rollouts",
            flags.len()
        )));
    }
    Ok(flags)
}

/// The outcome box [lower, upper].
pub(crate) fn read_box(lower: &Bound<'_, PyAny>, upper: &Bound<'_, PyAny>) -> PyResult<BoxRegion> {
    let l = read_vector("lower", lower, None)?;
    let u = read_vector("upper", upper, Some(l.len()))?;
    BoxRegion::new(l, u).map_err(value_error)
}

/// Rows of equal length `cols` as an (N, cols) array.
pub(crate) fn rows_to_array<'py>(
    py: Python<'py>,
    rows: &[Vec<f64>],
    cols: usize,
) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((rows.len(), cols), |(i, j)| rows[i][j]).into_pyarray(py)
}

pub(crate) fn matrix_to_array<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn(m.shape(), |ij| m[ij]).into_pyarray(py)
}

pub(crate) fn vec_to_array<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    Array1::from_vec(v.to_vec()).into_pyarray(py)
}

// ------------------------------------------------------------------------------------
// Configs and state

/// Deserialises keyword arguments into a serde config (unknown keys are refused by the
/// config's `deny_unknown_fields`); `what` names the class in the error.
pub(crate) fn config_from<T: DeserializeOwned>(
    py: Python<'_>,
    what: &str,
    kwargs: Option<&Bound<'_, PyDict>>,
) -> PyResult<T> {
    let dict = match kwargs {
        Some(d) => d.copy()?,
        None => PyDict::new(py),
    };
    pythonize::depythonize(dict.as_any())
        .map_err(|e| value_error(format!("invalid {what} argument: {e}")))
}

/// A serde value as plain Python objects (dicts, lists, floats, strings).
pub(crate) fn to_python<'py, T: Serialize + ?Sized>(
    py: Python<'py>,
    value: &T,
) -> PyResult<Bound<'py, PyAny>> {
    pythonize::pythonize(py, value).map_err(runtime_error)
}

/// The pickled state: the serde JSON of the Rust value.
pub(crate) fn to_state<T: Serialize + ?Sized>(value: &T) -> PyResult<Vec<u8>> {
    serde_json::to_vec(value).map_err(|e| runtime_error(format!("cannot serialise the state: {e}")))
}

pub(crate) fn from_state<T: DeserializeOwned>(state: &[u8]) -> PyResult<T> {
    serde_json::from_slice(state).map_err(|e| value_error(format!("invalid pickled state: {e}")))
}

/// The pickle protocol's `__reduce__` answer: a constructor and its arguments.
pub(crate) type Reduced<'py> = (Bound<'py, PyAny>, Bound<'py, PyTuple>);

/// `(type(obj)._from_state, (state,))`.
pub(crate) fn reduce<'py>(obj: &Bound<'py, PyAny>, state: Vec<u8>) -> PyResult<Reduced<'py>> {
    let py = obj.py();
    let ctor = obj.get_type().getattr("_from_state")?;
    let args = PyTuple::new(py, [PyBytes::new(py, &state)])?;
    Ok((ctor, args))
}

// ------------------------------------------------------------------------------------
// Classes

/// `Name(key=value, ...)` with the Python class name of `obj`, so a subclass is named as
/// itself.
pub(crate) fn class_repr(obj: &Bound<'_, PyAny>, fields: &[(&str, usize)]) -> PyResult<String> {
    let fields: Vec<String> = fields.iter().map(|(k, v)| format!("{k}={v}")).collect();
    Ok(format!("{}({})", obj.get_type().name()?, fields.join(", ")))
}

/// The unit subclass `$py` of a family's base class `$base`, whose field `inner` holds the
/// Rust value `$rs` (boxed as the family's trait object), and `$py::init` to construct it.
macro_rules! subclass {
    ($(#[$doc:meta])* $py:ident($rs:ty) extends $base:ident $(, $flag:ident)?) => {
        $(#[$doc])*
        #[pyclass(module = "empowered._core", extends = $base $(, $flag)?)]
        pub struct $py;

        impl $py {
            fn init(inner: $rs) -> pyo3::PyClassInitializer<Self> {
                pyo3::PyClassInitializer::from($base {
                    inner: Box::new(inner),
                })
                .add_subclass($py)
            }
        }
    };
}
pub(crate) use subclass;

/// The Python `tell` of a subclass: its array arguments, in order, handed to its base
/// class's `tell`, which validates them; `; outcomes` marks a required last argument
/// passed on as `Some`.
macro_rules! tell_method {
    ($(#[$doc:meta])* $py:ident($($arg:ident),+)) => {
        #[pymethods]
        impl $py {
            $(#[$doc])*
            fn tell(
                mut slf: PyRefMut<'_, Self>,
                py: Python<'_>,
                $($arg: &Bound<'_, PyAny>,)+
            ) -> PyResult<UpdateReport> {
                slf.as_super().tell(py, $($arg,)+ None, None)
            }
        }
    };
    // With outcomes: also the optional `failed` flags (a diversity target leaves the
    // failed rollouts' outcomes out of its measure).
    ($(#[$doc:meta])* $py:ident($($arg:ident),+; $outcomes:ident)) => {
        #[pymethods]
        impl $py {
            $(#[$doc])*
            #[pyo3(signature = ($($arg,)+ $outcomes, failed=None))]
            fn tell(
                mut slf: PyRefMut<'_, Self>,
                py: Python<'_>,
                $($arg: &Bound<'_, PyAny>,)+
                $outcomes: &Bound<'_, PyAny>,
                failed: Option<&Bound<'_, PyAny>>,
            ) -> PyResult<UpdateReport> {
                slf.as_super().tell(py, $($arg,)+ Some($outcomes), failed)
            }
        }
    };
}
pub(crate) use tell_method;
