//! Conversions between numpy / Python values and purkinje's types, and error mapping.

use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike1, PyArrayLike2};
use purkinje_core::{Joints, Matrix, N_JOINTS, Pixel};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::PurkinjeError;

/// A 2-D array of anything numpy converts to float64.
pub type Array2Like<'py> = PyArrayLike2<'py, f64, AllowTypeChange>;
/// A 1-D array of anything numpy converts to float64.
pub type Array1Like<'py> = PyArrayLike1<'py, f64, AllowTypeChange>;

/// A Rust error as `PurkinjeError` with its message (and its sources').
pub fn err<E: std::fmt::Display>(e: E) -> PyErr {
    PurkinjeError::new_err(e.to_string())
}

/// A bad argument as `ValueError`.
pub fn value_err(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// A (T, D) array as a row-major [`Matrix`]; `what` names it in errors.
pub fn matrix(a: &Array2Like<'_>, what: &str) -> PyResult<Matrix> {
    let view = a.as_array();
    let (rows, cols) = view.dim();
    let data: Vec<f64> = view.iter().copied().collect();
    Matrix::from_vec(rows, cols, data)
        .ok_or_else(|| value_err(format!("{what}: cannot read a {rows} x {cols} array")))
}

/// A [`Matrix`] as a new (rows, cols) float64 array.
pub fn to_array2<'py>(py: Python<'py>, m: &Matrix) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let a = Array2::from_shape_vec((m.rows, m.cols), m.data.clone()).map_err(err)?;
    Ok(a.into_pyarray(py))
}

/// Rows of equal length as a (n, k) float64 array.
pub fn rows_to_array2<'py, const K: usize>(
    py: Python<'py>,
    rows: impl ExactSizeIterator<Item = [f64; K]>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let n = rows.len();
    let data: Vec<f64> = rows.flatten().collect();
    let a = Array2::from_shape_vec((n, K), data).map_err(err)?;
    Ok(a.into_pyarray(py))
}

/// Four joint angles from a (4,) array.
pub fn joints(a: &Array1Like<'_>, what: &str) -> PyResult<Joints> {
    let v = a.as_array();
    if v.len() != N_JOINTS {
        return Err(value_err(format!(
            "{what}: expected {N_JOINTS} joint angles (J1-J4 in %), got {}",
            v.len()
        )));
    }
    Ok(Joints([v[0], v[1], v[2], v[3]]))
}

/// Joint angles as a (4,) array.
pub fn joints_array<'py>(py: Python<'py>, j: &Joints) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, &j.0)
}

/// A pixel as a (2,) array.
pub fn pixel_array<'py>(py: Python<'py>, p: &Pixel) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, &[p.x, p.y])
}

/// Pixels as (n, 2) float64.
pub fn pixels_array<'py>(py: Python<'py>, ps: &[Pixel]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    rows_to_array2(py, ps.iter().map(|p| [p.x, p.y]))
}

/// Joint angles as (n, 4) float64.
pub fn joints_rows<'py>(py: Python<'py>, js: &[Joints]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    rows_to_array2(py, js.iter().map(|j| j.0))
}

/// Any serde value as a Python object (through `json.loads`, so floats round-trip exactly).
pub fn to_py<'py, T: Serialize>(py: Python<'py>, v: &T) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v).map_err(err)?;
    py.import("json")?.call_method1("loads", (text,))
}

/// A Python object (dict, list, numbers, strings) as a serde value (through `json.dumps`).
/// `what` names it in errors, which carry serde's message (an unknown or mistyped key).
pub fn from_py<T: DeserializeOwned>(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<T> {
    let text: String = obj.py().import("json")?.call_method1("dumps", (obj,))?.extract()?;
    serde_json::from_str(&text).map_err(|e| value_err(format!("{what}: {e}")))
}

/// Keyword options (possibly none) as a config struct with serde defaults for the rest.
pub fn options<T: DeserializeOwned>(kwargs: Option<&Bound<'_, PyDict>>, what: &str) -> PyResult<T> {
    match kwargs {
        Some(k) => from_py(k.as_any(), what),
        None => serde_json::from_str("{}").map_err(|e| value_err(format!("{what}: {e}"))),
    }
}
