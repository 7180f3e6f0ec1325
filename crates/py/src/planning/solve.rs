//! Value iteration and the MDP bounds (`MdpBounds`, `TabulatedPolicy`).

use super::models;
use super::{err, interrupted};
use crate::args::{self, Kind};
use crate::errors::core;
use adacorl_core::planning::value_iteration::{self, LevelReport, MdpOptions, MdpSolution};
use adacorl_core::CoreError;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

pub(super) fn solution_dict<'py>(py: Python<'py>, s: MdpSolution) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("upper_bound", s.upper_bound().into_pyarray(py))?;
    d.set_item("values", s.values.into_pyarray(py))?;
    d.set_item(
        "policy",
        s.policy
            .into_iter()
            .map(|a| a as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item("iterations", s.iterations)?;
    d.set_item("residual", s.residual)?;
    d.set_item("error_bound", s.error_bound)?;
    d.set_item("one_sided", s.one_sided)?;
    Ok(d)
}

/// The MDP bounds of a model, computed once and shared by every planner given them.
#[pyclass(name = "MdpBounds", module = "adacorl._core", frozen)]
pub struct PyMdpBounds {
    pub(crate) values: Arc<Vec<f64>>,
    pub(crate) upper: Arc<Vec<f64>>,
    pub(crate) policy: Arc<Vec<u32>>,
    #[pyo3(get)]
    pub(super) iterations: usize,
    #[pyo3(get)]
    pub(super) residual: f64,
    #[pyo3(get)]
    pub(super) error_bound: f64,
    #[pyo3(get)]
    pub(super) one_sided: bool,
    #[pyo3(get)]
    pub(super) seconds: f64,
    #[pyo3(get)]
    pub(super) model_name: String,
    /// The model's fingerprint: a planner of another model refuses these bounds.
    pub(super) fingerprint: u64,
    pub(super) lower: Option<Py<PyTabulatedPolicy>>,
}

/// An observation-only policy and a lower bound on its value per state: a default policy
/// whose value is a table lookup (`DespotConfig(default_policy=bounds.observation_policy)`).
#[pyclass(name = "TabulatedPolicy", module = "adacorl._core", frozen)]
pub struct PyTabulatedPolicy {
    pub(super) values: Arc<Vec<f64>>,
    pub(super) policy: Arc<Vec<u32>>,
    pub(super) model_name: String,
    pub(super) fingerprint: u64,
}

#[pymethods]
impl PyTabulatedPolicy {
    /// Lower bounds on the policy's value, shape `(num_states,)` (a copy).
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.values.as_ref().clone().into_pyarray(py)
    }
    /// The policy's action per state, shape `(num_states,)` (a copy).
    #[getter]
    fn policy<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        self.policy
            .iter()
            .map(|&a| a as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }
    fn __repr__(&self) -> String {
        format!("TabulatedPolicy({} states)", self.values.len())
    }
}

#[pymethods]
impl PyMdpBounds {
    #[getter]
    fn num_states(&self) -> usize {
        self.values.len()
    }
    /// The observation-only policy with its tabulated lower bound, or None.
    #[getter]
    fn observation_policy(&self, py: Python<'_>) -> Option<Py<PyTabulatedPolicy>> {
        self.lower.as_ref().map(|l| l.clone_ref(py))
    }
    /// The iterated MDP values, shape `(num_states,)` (a copy).
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.values.as_ref().clone().into_pyarray(py)
    }
    /// The per-state upper bound the planner uses, shape `(num_states,)` (a copy).
    #[getter]
    fn upper_bound<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.upper.as_ref().clone().into_pyarray(py)
    }
    /// The greedy MDP policy, shape `(num_states,)` (a copy).
    #[getter]
    fn policy<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        self.policy
            .iter()
            .map(|&a| a as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }
    /// The value and action of one state.
    fn at(&self, state: &Bound<'_, PyAny>) -> PyResult<(f64, f64, usize)> {
        let s = args::size("state", state, Kind::Data)?;
        match (self.values.get(s), self.upper.get(s), self.policy.get(s)) {
            (Some(&v), Some(&u), Some(&a)) => Ok((v, u, a as usize)),
            _ => err(CoreError::data(
                "state",
                format!("{s} is outside 0..{}", self.values.len()),
            )),
        }
    }
    fn __repr__(&self) -> String {
        format!(
            "MdpBounds({}: {} states, {} sweeps, residual {:.3e}, {:.2} s)",
            self.model_name,
            self.values.len(),
            self.iterations,
            self.residual,
            self.seconds
        )
    }
}

/// Structured models report once per progress level: `progress(done, levels, sweeps,
/// residual)` is called with the GIL held (a Python callback, never inside a sweep).
#[pyfunction]
#[pyo3(signature = (model, tolerance, max_iterations, progress=None, lower=false))]
pub(super) fn mdp_bounds(
    py: Python<'_>,
    model: &Bound<'_, PyAny>,
    tolerance: &Bound<'_, PyAny>,
    max_iterations: &Bound<'_, PyAny>,
    progress: Option<PyObject>,
    lower: bool,
) -> PyResult<PyMdpBounds> {
    let (name, fingerprint) = {
        let m = models::pomdp("model", model)?;
        (m.name(), m.fingerprint())
    };
    let tolerance = args::real("tolerance", tolerance, Kind::Config)?;
    let max_iterations = args::size("max_iterations", max_iterations, Kind::Config)?;
    let opts = MdpOptions {
        tolerance,
        max_iterations,
        observation_policy: lower,
    };
    let start = std::time::Instant::now();
    let m = models::pomdp("model", model)?;
    let sol = py.allow_threads(|| {
        let mut report = |rep: LevelReport| {
            if let Some(cb) = &progress {
                Python::with_gil(|py| {
                    // A failing callback must not stop the solver: drop its error.
                    let _ = cb.call1(py, (rep.done, rep.levels, rep.sweeps, rep.residual));
                });
            }
        };
        value_iteration::value_iteration_reporting(m.as_ref(), &opts, &interrupted, &mut report)
    });
    let sol = core(sol)?;
    let values = Arc::new(sol.values);
    let upper = if sol.one_sided {
        values.clone()
    } else {
        Arc::new(values.iter().map(|v| v + sol.error_bound).collect())
    };
    let lower = sol
        .lower
        .map(|l| {
            Py::new(
                py,
                PyTabulatedPolicy {
                    values: Arc::new(l.values),
                    policy: Arc::new(l.policy),
                    model_name: name.clone(),
                    fingerprint,
                },
            )
        })
        .transpose()?;
    Ok(PyMdpBounds {
        values,
        upper,
        lower,
        policy: Arc::new(sol.policy),
        iterations: sol.iterations,
        residual: sol.residual,
        error_bound: sol.error_bound,
        one_sided: sol.one_sided,
        seconds: start.elapsed().as_secs_f64(),
        model_name: name,
        fingerprint,
    })
}

/// Value iteration over the flattened transition table, even for a model with a structured
/// solver (the oracle and the benchmark's peer).
#[pyfunction]
pub(super) fn value_iteration_table<'py>(
    py: Python<'py>,
    model: &Bound<'py, PyAny>,
    tolerance: &Bound<'py, PyAny>,
    max_iterations: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let m = models::pomdp("model", model)?;
    let tolerance = args::real("tolerance", tolerance, Kind::Config)?;
    let max_iterations = args::size("max_iterations", max_iterations, Kind::Config)?;
    let opts = MdpOptions {
        tolerance,
        max_iterations,
        ..Default::default()
    };
    let sol = py
        .allow_threads(|| value_iteration::value_iteration_table(m.as_ref(), &opts, &interrupted));
    solution_dict(py, core(sol)?)
}

#[pyfunction]
#[pyo3(name = "value_iteration")]
pub(super) fn py_value_iteration<'py>(
    py: Python<'py>,
    model: &Bound<'py, PyAny>,
    tolerance: &Bound<'py, PyAny>,
    max_iterations: &Bound<'py, PyAny>,
    policy: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let m = models::pomdp("model", model)?;
    let tolerance = args::real("tolerance", tolerance, Kind::Config)?;
    let max_iterations = args::size("max_iterations", max_iterations, Kind::Config)?;
    let opts = MdpOptions {
        tolerance,
        max_iterations,
        ..Default::default()
    };
    let sol = py.allow_threads(|| {
        if policy {
            value_iteration::policy_iteration(m.as_ref(), &opts, &interrupted)
        } else {
            value_iteration::value_iteration(m.as_ref(), &opts, &interrupted)
        }
    });
    solution_dict(py, core(sol)?)
}
