//! `ik.MLP`: the MLP inverse-kinematics model (the CLI's `ik train` / model files).

use std::path::PathBuf;

use numpy::PyArray2;
use purkinje_core::{Matrix, Pixel};
use purkinje_ik::{IkModel, Mapping, MlpConfig, TrainReport, parse_hidden};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyType};

use crate::convert::{Array2Like, err, matrix, options, to_array2, to_py, value_err};

/// The MLP inverse kinematics y_d -> theta (thesis eq. 3.1: pixel (2) -> joint angles J1-J4
/// in %), with its input/output standardisation. Files are the CLI's model format
/// (`purkinje ik train --out model.json`, `purkinje ik eval --model model.json`).
#[pyclass(name = "MLP", module = "purkinje.ik")]
pub struct PyMlp {
    pub model: IkModel,
    report: Option<TrainReport>,
}

fn hidden_widths(hidden: &Bound<'_, PyAny>) -> PyResult<Vec<usize>> {
    if let Ok(n) = hidden.extract::<usize>() {
        return Ok(vec![n]);
    }
    if let Ok(s) = hidden.extract::<String>() {
        return parse_hidden(&s).map_err(|e| value_err(format!("hidden: {e}")));
    }
    hidden.extract::<Vec<usize>>().map_err(|_| {
        value_err(
            "hidden: expected a width (10), a label (\"20x10\", \"linear\") or a list of widths",
        )
    })
}

#[pymethods]
impl PyMlp {
    /// Trains a model on `Y` (n, 2) pixels and `Theta` (n, 4) joint angles in % (e.g.
    /// `babble(...)["Y"]`, `["Theta"]`), seeded: the same data, options and seed give the same
    /// weights as `purkinje ik train`. `hidden`: a width, a label ("20x10", "linear") or a
    /// list of widths (default 10, the thesis's). Other options: the fields of the CLI's MLP
    /// config (activation "relu"/"tanh", loss "mse"/"mae", learning_rate=1e-3, beta1, beta2,
    /// epsilon, batch_size=100, max_epochs=200, patience=20, validation_fraction=0.1, ...).
    #[classmethod]
    #[pyo3(signature = (y, theta, hidden = None, seed = 0, **options_))]
    fn fit(
        _cls: &Bound<'_, PyType>,
        py: Python<'_>,
        y: Array2Like<'_>,
        theta: Array2Like<'_>,
        hidden: Option<&Bound<'_, PyAny>>,
        seed: u64,
        options_: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let mut config: MlpConfig = options(options_, "MLP.fit")?;
        if let Some(h) = hidden {
            config.hidden = hidden_widths(h)?;
        }
        let (x, t) = (matrix(&y, "Y")?, matrix(&theta, "Theta")?);
        if x.rows != t.rows {
            return Err(value_err(format!(
                "Y has {} rows but Theta has {}: one pixel per joint-angle row",
                x.rows, t.rows
            )));
        }
        let (model, report) =
            py.detach(|| IkModel::train(&config, Mapping::Static, &x, &t, seed)).map_err(err)?;
        Ok(Self { model, report: Some(report) })
    }

    /// The joint angles (n, 4) in % the model gives for pixels `Y` (n, 2).
    fn predict<'py>(
        &self,
        py: Python<'py>,
        y: Array2Like<'py>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let x = matrix(&y, "Y")?;
        if x.cols != 2 {
            return Err(value_err(format!("Y: expected (n, 2) pixels, got {} columns", x.cols)));
        }
        let rows: Vec<Vec<f64>> = (0..x.rows)
            .map(|r| self.model.joints(Pixel::new(x.get(r, 0), x.get(r, 1))).0.to_vec())
            .collect();
        let m = if rows.is_empty() {
            Matrix::zeros(0, 4)
        } else {
            Matrix::from_rows(&rows).ok_or_else(|| err("rows of unequal length"))?
        };
        to_array2(py, &m)
    }

    /// Saves the model as the CLI's JSON model file (atomically).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.model.save(&path).map_err(err)
    }

    /// Loads a model file (from `save` or `purkinje ik train`).
    #[classmethod]
    fn load(_cls: &Bound<'_, PyType>, path: PathBuf) -> PyResult<Self> {
        Ok(Self { model: IkModel::load(&path).map_err(err)?, report: None })
    }

    /// The training report as a dict (epochs, losses, train/validation MSE in %²), or None
    /// for a loaded model.
    #[getter]
    fn report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match &self.report {
            Some(r) => to_py(py, r),
            None => Ok(py.None().into_bound(py)),
        }
    }

    /// The MLP config as a dict.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, self.model.mlp().config())
    }

    fn __repr__(&self) -> String {
        format!("MLP(hidden={:?})", self.model.mlp().config().hidden)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyMlp>()?;
    Ok(())
}
