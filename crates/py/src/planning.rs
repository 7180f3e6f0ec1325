//! Bindings of `adacorl_core::planning`: models, beliefs, value iteration, R-DESPOT and the
//! episode runner. Long calls release the GIL and poll for Ctrl-C. Every index, count,
//! seed and number is read by `args.rs` (adacorl errors naming the argument); ranges that
//! depend on a model are checked by the core (`check_state`, `check_action`, `check_obs`).

use crate::args::{self, Kind};
use crate::errors::core;
use adacorl_core::planning::belief::{check_particle_count, Belief, ExactBelief, ParticleBelief};
use adacorl_core::planning::bounds::{DefaultPolicySpec, UpperBoundSpec};
use adacorl_core::planning::despot::{Despot, DespotConfig, SearchStats};
use adacorl_core::planning::episode::{run_episode, BeliefKind, EpisodeOptions};
use adacorl_core::planning::problems::{RockSample, Tag, Tiger};
use adacorl_core::planning::value_iteration::{self, MdpOptions, MdpSolution};
use adacorl_core::planning::{check_action, check_obs, check_state, Explicit, Pomdp, TabularPomdp};
use adacorl_core::CoreError;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::SeedableRng;
use rand_pcg::Pcg64;
use std::sync::Arc;

/// Poll Python for a pending signal (Ctrl-C) from a thread without the GIL.
fn interrupted() -> bool {
    Python::with_gil(|py| py.check_signals().is_err())
}

fn err<T>(e: CoreError) -> PyResult<T> {
    core(Err(e))
}

/// A POMDP held by Rust.
#[pyclass(name = "Pomdp", module = "adacorl._core", frozen, subclass)]
pub struct PyPomdp {
    pub inner: Arc<dyn Pomdp>,
}

#[pymethods]
impl PyPomdp {
    #[getter]
    fn num_actions(&self) -> usize {
        self.inner.num_actions()
    }
    #[getter]
    fn discount(&self) -> f64 {
        self.inner.discount()
    }
    #[getter]
    fn name(&self) -> String {
        self.inner.name()
    }
    /// Number of states of the explicit part, or None.
    #[getter]
    fn num_states(&self) -> Option<usize> {
        self.inner.explicit().map(|e| e.num_states())
    }
    /// Number of hidden values of the mixed-observability part, or None.
    #[getter]
    fn num_hidden(&self) -> Option<usize> {
        self.inner.mixed().map(|m| m.num_hidden())
    }
    /// `(next, obs, reward, terminal)` of the determinised step.
    fn step(
        &self,
        state: &Bound<'_, PyAny>,
        action: &Bound<'_, PyAny>,
        u: &Bound<'_, PyAny>,
    ) -> PyResult<(u64, u64, f64, bool)> {
        let (state, action) = self.state_action(state, action)?;
        let u = args::real("u", u, Kind::Data)?;
        if !(0.0..1.0).contains(&u) {
            return err(CoreError::data("u", format!("must lie in [0, 1), got {u}")));
        }
        let s = self.inner.step(state, action, u);
        Ok((s.next, s.obs, s.reward, s.terminal))
    }
    /// `(next states, probabilities)` of `T(. | state, action)` (explicit models).
    #[allow(clippy::type_complexity)]
    fn transitions<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray1<u64>>, Bound<'py, PyArray1<f64>>)> {
        let (ex, state, action) = self.explicit_checked(state, action)?;
        let mut row = Vec::new();
        ex.transitions(state, action, &mut row);
        let (n, p): (Vec<u64>, Vec<f64>) = row.into_iter().unzip();
        Ok((n.into_pyarray(py), p.into_pyarray(py)))
    }
    /// Expected immediate reward `R(state, action)` (explicit models).
    fn reward(&self, state: &Bound<'_, PyAny>, action: &Bound<'_, PyAny>) -> PyResult<f64> {
        let (ex, state, action) = self.explicit_checked(state, action)?;
        Ok(ex.reward(state, action))
    }
    /// `Pr(obs | next, action)`; each argument must be in the model's range.
    fn obs_prob(
        &self,
        obs: &Bound<'_, PyAny>,
        next: &Bound<'_, PyAny>,
        action: &Bound<'_, PyAny>,
    ) -> PyResult<f64> {
        let (next, action) = self.state_action_named("next", next, action)?;
        let obs = args::state("obs", obs)?;
        core(check_obs(self.inner.as_ref(), "obs", obs))?;
        Ok(self.inner.obs_prob(obs, next, action))
    }
    fn is_terminal(&self, state: &Bound<'_, PyAny>) -> PyResult<bool> {
        let state = self.checked_state("state", state)?;
        Ok(self.inner.is_terminal(state))
    }
    fn mdp_upper_bound(&self, state: &Bound<'_, PyAny>) -> PyResult<Option<f64>> {
        let state = self.checked_state("state", state)?;
        Ok(self.inner.mdp_upper_bound(state))
    }
    /// `n` particles of the initial belief, `1 <= n <= 2^24`.
    fn initial_particles<'py>(
        &self,
        py: Python<'py>,
        n: &Bound<'py, PyAny>,
        seed: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<u64>>> {
        let n = args::size("n", n, Kind::Config)?;
        core(check_particle_count("n", n))?;
        let mut rng = Pcg64::seed_from_u64(args::seed("seed", seed)?);
        Ok(self.inner.initial_particles(n, &mut rng).into_pyarray(py))
    }
    /// Number of observations, or None when the model does not bound them.
    #[getter]
    fn num_observations(&self) -> Option<u64> {
        self.inner.num_observations()
    }
    fn __repr__(&self) -> String {
        format!("Pomdp({})", self.inner.name())
    }
}

impl PyPomdp {
    /// A state argument, read and checked against the model.
    fn checked_state(&self, name: &str, state: &Bound<'_, PyAny>) -> PyResult<u64> {
        let s = args::state(name, state)?;
        core(check_state(self.inner.as_ref(), name, s))?;
        Ok(s)
    }
    fn state_action_named(
        &self,
        name: &str,
        state: &Bound<'_, PyAny>,
        action: &Bound<'_, PyAny>,
    ) -> PyResult<(u64, usize)> {
        let s = self.checked_state(name, state)?;
        let a = args::action("action", action)?;
        core(check_action(self.inner.as_ref(), "action", a))?;
        Ok((s, a))
    }
    fn state_action(
        &self,
        state: &Bound<'_, PyAny>,
        action: &Bound<'_, PyAny>,
    ) -> PyResult<(u64, usize)> {
        self.state_action_named("state", state, action)
    }
    /// The explicit part, with `state` and `action` read and checked against it.
    fn explicit_checked(
        &self,
        state: &Bound<'_, PyAny>,
        action: &Bound<'_, PyAny>,
    ) -> PyResult<(&dyn Explicit, u64, usize)> {
        let Some(ex) = self.inner.explicit() else {
            return err(CoreError::model(
                "model",
                format!("{} has no explicit part", self.inner.name()),
            ));
        };
        let (s, a) = self.state_action(state, action)?;
        Ok((ex, s, a))
    }
}

fn wrap(m: impl Pomdp + 'static) -> PyPomdp {
    PyPomdp { inner: Arc::new(m) }
}

#[pyfunction]
#[pyo3(signature = (accuracy=None, discount=None))]
fn tiger(
    accuracy: Option<&Bound<'_, PyAny>>,
    discount: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyPomdp> {
    let accuracy = args::opt_real("accuracy", accuracy, Kind::Model)?.unwrap_or(0.85);
    let discount = args::opt_real("discount", discount, Kind::Model)?.unwrap_or(0.95);
    if !(0.0..=1.0).contains(&accuracy) {
        return err(CoreError::model(
            "accuracy",
            format!("must lie in [0, 1], got {accuracy}"),
        ));
    }
    if !(discount > 0.0 && discount <= 1.0) {
        return err(CoreError::model(
            "discount",
            format!("must lie in (0, 1], got {discount}"),
        ));
    }
    Ok(wrap(Tiger { accuracy, discount }))
}

#[pyfunction]
fn rock_sample(n: &Bound<'_, PyAny>, k: &Bound<'_, PyAny>) -> PyResult<PyPomdp> {
    let n = args::size("n", n, Kind::Model)?;
    let k = args::size("k", k, Kind::Model)?;
    Ok(wrap(core(RockSample::new(n, k))?))
}

#[pyfunction]
fn tag() -> PyPomdp {
    wrap(Tag::default())
}

#[pyfunction]
#[pyo3(signature = (t, o, r, b0, discount, terminal=None, num_hidden=None))]
#[allow(clippy::too_many_arguments)]
fn tabular_pomdp(
    t: PyReadonlyArray3<f64>,
    o: PyReadonlyArray3<f64>,
    r: PyReadonlyArray2<f64>,
    b0: PyReadonlyArray1<f64>,
    discount: &Bound<'_, PyAny>,
    terminal: Option<PyReadonlyArray1<bool>>,
    num_hidden: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyPomdp> {
    let discount = args::real("discount", discount, Kind::Model)?;
    let num_hidden = args::opt_size("num_hidden", num_hidden, Kind::Model)?;
    let (ta, oa) = (t.as_array(), o.as_array());
    let (ts, os) = (ta.shape(), oa.shape());
    let dims = (ts[0], ts[1], os[2]);
    if ts[2] != ts[0] || os[0] != ts[1] || os[1] != ts[0] {
        return err(CoreError::model(
            "O",
            format!("shape {os:?} does not fit T of shape {ts:?} (want (A, S, O))"),
        ));
    }
    let term = terminal.as_ref().map(|m| m.as_array().to_vec());
    let m = TabularPomdp::new(
        dims,
        &t.as_array().iter().copied().collect::<Vec<_>>(),
        &o.as_array().iter().copied().collect::<Vec<_>>(),
        &r.as_array().iter().copied().collect::<Vec<_>>(),
        &b0.as_array().to_vec(),
        discount,
        term.as_deref(),
        num_hidden,
    );
    Ok(wrap(core(m)?))
}

/// Rows of a CSR matrix, `(column, value)` each; `name` for errors.
fn csr_rows(
    name: &str,
    rows: usize,
    indptr: &[i64],
    indices: &[i64],
    data: &[f64],
) -> PyResult<Vec<Vec<(u64, f64)>>> {
    if indptr.len() != rows + 1 || indices.len() != data.len() {
        return err(CoreError::model(
            name,
            format!(
                "sparse table with {} row pointers, {} indices and {} values does not have {rows} rows",
                indptr.len(),
                indices.len(),
                data.len()
            ),
        ));
    }
    let mut out = Vec::with_capacity(rows);
    for r in 0..rows {
        let bounds = (usize::try_from(indptr[r]), usize::try_from(indptr[r + 1]));
        let (Ok(a), Ok(b)) = bounds else {
            return err(CoreError::model(
                name,
                format!("row pointers are not monotone at row {r}"),
            ));
        };
        if b < a || b > data.len() {
            return err(CoreError::model(
                name,
                format!("row pointers are not monotone at row {r}"),
            ));
        }
        let mut row = Vec::with_capacity(b - a);
        for k in a..b {
            let Ok(col) = u64::try_from(indices[k]) else {
                return err(CoreError::model(
                    name,
                    format!("row {r} has column {}", indices[k]),
                ));
            };
            row.push((col, data[k]));
        }
        out.push(row);
    }
    Ok(out)
}

/// `T` as CSR of shape `(S * A, S)` (row `s * A + a`), `O` as CSR of shape `(A * S, O)`
/// (row `a * S + s2`).
#[pyfunction]
#[pyo3(signature = (dims, t_csr, o_csr, r, b0, discount, terminal=None, num_hidden=None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn tabular_pomdp_sparse(
    dims: (Bound<'_, PyAny>, Bound<'_, PyAny>, Bound<'_, PyAny>),
    t_csr: (
        PyReadonlyArray1<i64>,
        PyReadonlyArray1<i64>,
        PyReadonlyArray1<f64>,
    ),
    o_csr: (
        PyReadonlyArray1<i64>,
        PyReadonlyArray1<i64>,
        PyReadonlyArray1<f64>,
    ),
    r: PyReadonlyArray2<f64>,
    b0: PyReadonlyArray1<f64>,
    discount: &Bound<'_, PyAny>,
    terminal: Option<PyReadonlyArray1<bool>>,
    num_hidden: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyPomdp> {
    let discount = args::real("discount", discount, Kind::Model)?;
    let num_hidden = args::opt_size("num_hidden", num_hidden, Kind::Model)?;
    let dims = (
        args::size("num_states", &dims.0, Kind::Model)?,
        args::size("num_actions", &dims.1, Kind::Model)?,
        args::size("num_obs", &dims.2, Kind::Model)?,
    );
    let (ns, na, _) = dims;
    let Some(rows_n) = ns.checked_mul(na) else {
        return err(CoreError::model(
            "T",
            format!("{ns} states x {na} actions overflow"),
        ));
    };
    let rows = |name,
                csr: &(
        PyReadonlyArray1<i64>,
        PyReadonlyArray1<i64>,
        PyReadonlyArray1<f64>,
    )| {
        let (p, i, d) = (csr.0.as_array(), csr.1.as_array(), csr.2.as_array());
        csr_rows(name, rows_n, &p.to_vec(), &i.to_vec(), &d.to_vec())
    };
    let (trans, obs) = (rows("T", &t_csr)?, rows("O", &o_csr)?);
    let term = terminal.as_ref().map(|m| m.as_array().to_vec());
    let m = TabularPomdp::from_sparse(
        dims,
        trans,
        obs,
        &r.as_array().iter().copied().collect::<Vec<_>>(),
        &b0.as_array().to_vec(),
        discount,
        term.as_deref(),
        num_hidden,
    );
    Ok(wrap(core(m)?))
}

fn solution_dict<'py>(py: Python<'py>, s: MdpSolution) -> PyResult<Bound<'py, PyDict>> {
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
    iterations: usize,
    #[pyo3(get)]
    residual: f64,
    #[pyo3(get)]
    error_bound: f64,
    #[pyo3(get)]
    one_sided: bool,
    #[pyo3(get)]
    seconds: f64,
    #[pyo3(get)]
    model_name: String,
    /// The model's fingerprint: a planner of another model refuses these bounds.
    fingerprint: u64,
    lower: Option<Py<PyTabulatedPolicy>>,
}

/// An observation-only policy and a lower bound on its value per state: a default policy
/// whose value is a table lookup (`DespotConfig(default_policy=bounds.observation_policy)`).
#[pyclass(name = "TabulatedPolicy", module = "adacorl._core", frozen)]
pub struct PyTabulatedPolicy {
    values: Arc<Vec<f64>>,
    policy: Arc<Vec<u32>>,
    model_name: String,
    fingerprint: u64,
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
fn mdp_bounds(
    py: Python<'_>,
    model: &Bound<'_, PyAny>,
    tolerance: &Bound<'_, PyAny>,
    max_iterations: &Bound<'_, PyAny>,
    progress: Option<PyObject>,
    lower: bool,
) -> PyResult<PyMdpBounds> {
    let (name, fingerprint) = {
        let m = args::pomdp("model", model)?;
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
    let sol = if let Ok(r) = model.downcast::<crate::robot::PyRobotPomdp>() {
        let robot = r.get().robot.clone();
        py.allow_threads(|| {
            let mut report = |rep: adacorl_core::robot::LevelReport| {
                if let Some(cb) = &progress {
                    Python::with_gil(|py| {
                        // A failing callback must not stop the solver: drop its error.
                        let _ = cb.call1(py, (rep.done, rep.levels, rep.sweeps, rep.residual));
                    });
                }
            };
            adacorl_core::robot::solve_mdp(&robot, &opts, &interrupted, &mut report)
        })
    } else {
        let m = args::pomdp("model", model)?;
        py.allow_threads(|| value_iteration::value_iteration(m.as_ref(), &opts, &interrupted))
    };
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
fn value_iteration_table<'py>(
    py: Python<'py>,
    model: &Bound<'py, PyAny>,
    tolerance: &Bound<'py, PyAny>,
    max_iterations: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let m = args::pomdp("model", model)?;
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
fn py_value_iteration<'py>(
    py: Python<'py>,
    model: &Bound<'py, PyAny>,
    tolerance: &Bound<'py, PyAny>,
    max_iterations: &Bound<'py, PyAny>,
    policy: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let m = args::pomdp("model", model)?;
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

/// `belief.update(action, obs)` of either class: the arguments read, the fallback's name.
fn update(
    belief: &mut dyn Belief,
    model: &dyn Pomdp,
    rng: &mut Pcg64,
    action: &Bound<'_, PyAny>,
    obs: &Bound<'_, PyAny>,
) -> PyResult<&'static str> {
    let action = args::action("action", action)?;
    let obs = args::state("obs", obs)?;
    Ok(core(belief.update(model, action, obs, rng))?.as_str())
}

#[pyclass(name = "ParticleBelief", module = "adacorl._core")]
pub struct PyParticleBelief {
    inner: ParticleBelief,
    model: Arc<dyn Pomdp>,
    rng: Pcg64,
}

#[pymethods]
impl PyParticleBelief {
    /// Particles given explicitly (`particles`), or `num_particles` from the initial belief.
    #[new]
    #[pyo3(signature = (model, num_particles=None, particles=None, seed=None))]
    fn new(
        model: &Bound<'_, PyAny>,
        num_particles: Option<&Bound<'_, PyAny>>,
        particles: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let model = args::pomdp("model", model)?;
        let num_particles = args::opt_size("num_particles", num_particles, Kind::Config)?;
        let particles = particles.filter(|p| !p.is_none());
        let seed = args::opt_index("seed", seed, Kind::Config)?.unwrap_or(0);
        let mut rng = Pcg64::seed_from_u64(seed);
        let inner = match (particles, num_particles) {
            (Some(_), Some(n)) => {
                return err(CoreError::config(
                    "num_particles",
                    format!("give num_particles ({n}) or particles, not both"),
                ))
            }
            (Some(p), None) => {
                let p = args::index_list("particles", p, Kind::Data)?;
                core(ParticleBelief::new(model.as_ref(), p))?
            }
            (None, Some(n)) => core(ParticleBelief::initial(model.as_ref(), n, &mut rng))?,
            (None, None) => {
                return err(CoreError::config(
                    "num_particles",
                    "give num_particles or particles",
                ))
            }
        };
        Ok(PyParticleBelief { inner, model, rng })
    }
    /// Bayes update; returns the fallback used: "none", "proposal" or "unweighted".
    fn update(
        &mut self,
        action: &Bound<'_, PyAny>,
        obs: &Bound<'_, PyAny>,
    ) -> PyResult<&'static str> {
        update(
            &mut self.inner,
            self.model.as_ref(),
            &mut self.rng,
            action,
            obs,
        )
    }
    #[getter]
    fn particles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        self.inner.particles().to_vec().into_pyarray(py)
    }
}

#[pyclass(name = "ExactBelief", module = "adacorl._core")]
pub struct PyExactBelief {
    inner: ExactBelief,
    model: Arc<dyn Pomdp>,
    rng: Pcg64,
}

#[pymethods]
impl PyExactBelief {
    /// The model's exact initial belief, or (`observed`, `probs`) given explicitly.
    #[new]
    #[pyo3(signature = (model, observed=None, probs=None, seed=None))]
    fn new(
        model: &Bound<'_, PyAny>,
        observed: Option<&Bound<'_, PyAny>>,
        probs: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let model = args::pomdp("model", model)?;
        let observed = args::opt_index("observed", observed, Kind::Data)?;
        let probs = probs
            .filter(|p| !p.is_none())
            .map(|p| args::real_list("probs", p, Kind::Data))
            .transpose()?;
        let seed = args::opt_index("seed", seed, Kind::Config)?.unwrap_or(0);
        let mut rng = Pcg64::seed_from_u64(seed);
        let inner = match (observed, probs) {
            (Some(o), Some(p)) => core(ExactBelief::new(model.as_ref(), o, p))?,
            (None, None) => core(ExactBelief::initial(model.as_ref(), &mut rng))?,
            _ => {
                return err(CoreError::data(
                    "probs",
                    "give both observed and probs, or neither",
                ))
            }
        };
        Ok(PyExactBelief { inner, model, rng })
    }
    /// Exact Bayes update; an observation the belief cannot explain is an error.
    fn update(
        &mut self,
        action: &Bound<'_, PyAny>,
        obs: &Bound<'_, PyAny>,
    ) -> PyResult<&'static str> {
        update(
            &mut self.inner,
            self.model.as_ref(),
            &mut self.rng,
            action,
            obs,
        )
    }
    #[getter]
    fn observed(&self) -> u64 {
        self.inner.observed()
    }
    #[getter]
    fn probs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.probs().to_vec().into_pyarray(py)
    }
}

/// Borrow whichever belief class `obj` is, and run `f` on it.
fn with_belief<R>(
    obj: &Bound<'_, PyAny>,
    f: impl FnOnce(&(dyn Belief + 'static)) -> R,
) -> PyResult<R> {
    if let Ok(b) = obj.downcast::<PyParticleBelief>() {
        let b = b.borrow();
        return Ok(f(&b.inner));
    }
    if let Ok(b) = obj.downcast::<PyExactBelief>() {
        let b = b.borrow();
        return Ok(f(&b.inner));
    }
    err(CoreError::data(
        "belief",
        format!(
            "expected a ParticleBelief or ExactBelief, got {}",
            obj.get_type()
        ),
    ))
}

/// Bounds computed for one model are refused by a planner of another.
fn same_model(name: &str, of: (&str, u64), model: &dyn Pomdp) -> PyResult<()> {
    if of.1 != model.fingerprint() {
        return err(CoreError::config(
            name,
            format!(
                "was computed for {}, not for the planner's model {}",
                of.0,
                model.name()
            ),
        ));
    }
    Ok(())
}

/// `upper_bound`: `"mdp"`, `"reward_range"`, a number, per-state values or `MdpBounds`.
fn parse_upper_bound(obj: &Bound<'_, PyAny>, model: &dyn Pomdp) -> PyResult<UpperBoundSpec> {
    let name = "upper_bound";
    if obj.downcast::<PyTabulatedPolicy>().is_ok() {
        return err(CoreError::config(
            name,
            "an observation policy is a default policy (its values are a lower bound)",
        ));
    }
    if let Ok(b) = obj.downcast::<PyMdpBounds>() {
        let b = b.get();
        same_model(name, (&b.model_name, b.fingerprint), model)?;
        return Ok(UpperBoundSpec::SharedValues(b.upper.clone()));
    }
    if let Ok(s) = obj.extract::<String>() {
        return match s.as_str() {
            "mdp" => Ok(UpperBoundSpec::Mdp),
            "reward_range" => Ok(UpperBoundSpec::RewardRange),
            other => err(CoreError::config(
                name,
                format!(
                    "expected 'mdp', 'reward_range', a number or per-state values, got '{other}'"
                ),
            )),
        };
    }
    if is_scalar(obj) {
        return Ok(UpperBoundSpec::Constant(args::real(
            name,
            obj,
            Kind::Config,
        )?));
    }
    if let Ok(v) = obj.extract::<PyReadonlyArray1<f64>>() {
        return Ok(UpperBoundSpec::StateValues(v.as_array().to_vec()));
    }
    Ok(UpperBoundSpec::StateValues(args::real_list(
        name,
        obj,
        Kind::Config,
    )?))
}

/// `default_policy`: `"mode_mdp"`, `"scenario_mdp"`, an action, per-state actions,
/// `MdpBounds` (its policy) or a `TabulatedPolicy`.
fn parse_default_policy(obj: &Bound<'_, PyAny>, model: &dyn Pomdp) -> PyResult<DefaultPolicySpec> {
    let name = "default_policy";
    if let Ok(tp) = obj.downcast::<PyTabulatedPolicy>() {
        let tp = tp.get();
        same_model(name, (&tp.model_name, tp.fingerprint), model)?;
        return Ok(DefaultPolicySpec::SharedTabulated {
            policy: tp.policy.clone(),
            values: tp.values.clone(),
        });
    }
    if let Ok(b) = obj.downcast::<PyMdpBounds>() {
        let b = b.get();
        same_model(name, (&b.model_name, b.fingerprint), model)?;
        return Ok(DefaultPolicySpec::SharedPolicy(b.policy.clone()));
    }
    if let Ok(s) = obj.extract::<String>() {
        return match s.as_str() {
            "mode_mdp" => Ok(DefaultPolicySpec::ModeMdp),
            "scenario_mdp" => Ok(DefaultPolicySpec::ScenarioMdp),
            other => err(CoreError::config(
                name,
                format!(
                    "expected 'mode_mdp', 'scenario_mdp', an action index or a per-state \
                     policy, got '{other}'"
                ),
            )),
        };
    }
    if is_scalar(obj) {
        return Ok(DefaultPolicySpec::FixedAction(args::size(
            name,
            obj,
            Kind::Config,
        )?));
    }
    if let Ok(a) = obj.extract::<numpy::PyReadonlyArray1<u32>>() {
        return Ok(DefaultPolicySpec::StatePolicy(a.as_array().to_vec()));
    }
    let pi = args::index_list(name, obj, Kind::Config)?
        .into_iter()
        .enumerate()
        .map(|(i, a)| {
            u32::try_from(a).map_err(|_| {
                args::error(
                    Kind::Config,
                    name,
                    format!("action {a} of state {i} is too large"),
                )
            })
        })
        .collect::<PyResult<Vec<u32>>>()?;
    Ok(DefaultPolicySpec::StatePolicy(pi))
}

/// A number (or a 0-d array), not a sequence.
fn is_scalar(obj: &Bound<'_, PyAny>) -> bool {
    obj.getattr("ndim")
        .map_or(true, |d| d.extract::<usize>().ok() == Some(0))
        && obj.try_iter().is_err()
}

fn stats_dict<'py>(py: Python<'py>, s: &SearchStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("trials", s.trials)?;
    d.set_item("tree_depth", s.tree_depth)?;
    d.set_item("num_nodes", s.num_vnodes)?;
    d.set_item("root_upper", s.root_upper)?;
    d.set_item("root_lower", s.root_lower)?;
    d.set_item("gap", s.gap)?;
    d.set_item("time_s", s.time_s)?;
    d.set_item("margin_s", s.margin_s)?;
    d.set_item("bounds_crossed", s.bounds_crossed)?;
    d.set_item("crossed_nodes", s.crossed_nodes)?;
    d.set_item("reused_tree", s.reused_tree)?;
    Ok(d)
}

#[pyclass(name = "Despot", module = "adacorl._core")]
pub struct PyDespot {
    pub(crate) inner: Despot,
}

#[pymethods]
impl PyDespot {
    #[new]
    #[pyo3(signature = (model, k, depth, lambda_, epsilon_0, xi, time_budget, max_trials, upper_bound, default_policy, seed, time_margin=None, threads=None, reuse_min=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        model: &Bound<'_, PyAny>,
        k: &Bound<'_, PyAny>,
        depth: &Bound<'_, PyAny>,
        lambda_: &Bound<'_, PyAny>,
        epsilon_0: &Bound<'_, PyAny>,
        xi: &Bound<'_, PyAny>,
        time_budget: Option<&Bound<'_, PyAny>>,
        max_trials: Option<&Bound<'_, PyAny>>,
        upper_bound: &Bound<'_, PyAny>,
        default_policy: &Bound<'_, PyAny>,
        seed: &Bound<'_, PyAny>,
        time_margin: Option<&Bound<'_, PyAny>>,
        threads: Option<&Bound<'_, PyAny>>,
        reuse_min: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let cfg = Kind::Config;
        let m = args::pomdp("model", model)?;
        let config = DespotConfig {
            k: args::size("K", k, cfg)?,
            depth: args::size("D", depth, cfg)?,
            lambda: args::real("lambda_", lambda_, cfg)?,
            epsilon_0: args::real("epsilon_0", epsilon_0, cfg)?,
            xi: args::real("xi", xi, cfg)?,
            time_budget: args::opt_real("time_budget", time_budget, cfg)?,
            max_trials: args::opt_index("max_trials", max_trials, cfg)?,
            time_margin: args::opt_real("time_margin", time_margin, cfg)?,
            upper_bound: parse_upper_bound(upper_bound, m.as_ref())?,
            default_policy: parse_default_policy(default_policy, m.as_ref())?,
            seed: args::seed("seed", seed)?,
            threads: args::opt_size("threads", threads, cfg)?.unwrap_or(1),
            reuse_min: args::opt_real("reuse_min", reuse_min, cfg)?,
        };
        let inner = py.allow_threads(|| Despot::new(m, config, &interrupted));
        Ok(PyDespot {
            inner: core(inner)?,
        })
    }

    fn plan(&mut self, py: Python<'_>, belief: &Bound<'_, PyAny>) -> PyResult<usize> {
        // The budget counts from here: reading the belief is part of the decision's time.
        let start = std::time::Instant::now();
        let planner = &mut self.inner;
        let r = with_belief(belief, |b| {
            py.allow_threads(|| planner.plan_since(start, b, &interrupted))
        })?;
        core(r)
    }

    fn plan_after(
        &mut self,
        py: Python<'_>,
        action: &Bound<'_, PyAny>,
        obs: &Bound<'_, PyAny>,
        belief: &Bound<'_, PyAny>,
    ) -> PyResult<usize> {
        let start = std::time::Instant::now();
        let action = args::action("action", action)?;
        let obs = args::state("obs", obs)?;
        let planner = &mut self.inner;
        let r = with_belief(belief, |b| {
            py.allow_threads(|| planner.plan_after(start, action, obs, b, &interrupted))
        })?;
        core(r)
    }

    fn plan_during(
        &mut self,
        py: Python<'_>,
        belief: &Bound<'_, PyAny>,
        action: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let action = args::action("action", action)?;
        let planner = &mut self.inner;
        let r = with_belief(belief, |b| {
            py.allow_threads(|| planner.plan_during(b, action, &interrupted))
        })?;
        core(r)
    }

    fn action_after(
        &mut self,
        py: Python<'_>,
        obs: &Bound<'_, PyAny>,
        belief: &Bound<'_, PyAny>,
    ) -> PyResult<usize> {
        let obs = args::state("obs", obs)?;
        let planner = &mut self.inner;
        let r = with_belief(belief, |b| {
            py.allow_threads(|| planner.action_after(obs, b, &interrupted))
        })?;
        core(r)
    }

    fn last_stats<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.inner
            .last_stats()
            .map(|s| stats_dict(py, s))
            .transpose()
    }

    #[pyo3(signature = (max_steps, num_particles, exact, interleaved, seed))]
    fn run_episode<'py>(
        &mut self,
        py: Python<'py>,
        max_steps: &Bound<'py, PyAny>,
        num_particles: &Bound<'py, PyAny>,
        exact: bool,
        interleaved: bool,
        seed: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let max_steps = args::size("max_steps", max_steps, Kind::Config)?;
        let num_particles = args::size("num_particles", num_particles, Kind::Config)?;
        let seed = args::seed("random_state", seed)?;
        let opts = EpisodeOptions {
            max_steps,
            belief: if exact {
                BeliefKind::Exact
            } else {
                BeliefKind::Particle { num_particles }
            },
            interleaved,
            seed,
        };
        let planner = &mut self.inner;
        let ep = core(py.allow_threads(|| run_episode(planner, &opts, &interrupted)))?;
        let d = PyDict::new(py);
        d.set_item("states", ep.states.into_pyarray(py))?;
        d.set_item(
            "actions",
            ep.actions
                .into_iter()
                .map(|a| a as i64)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        d.set_item("observations", ep.observations.into_pyarray(py))?;
        d.set_item("rewards", ep.rewards.into_pyarray(py))?;
        d.set_item("discounted_return", ep.discounted_return)?;
        d.set_item("terminated", ep.terminated)?;
        let stats = ep
            .search
            .iter()
            .map(|s| stats_dict(py, s))
            .collect::<PyResult<Vec<_>>>()?;
        d.set_item("search", stats)?;
        d.set_item(
            "fallbacks",
            ep.fallbacks.iter().map(|f| f.as_str()).collect::<Vec<_>>(),
        )?;
        Ok(d)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPomdp>()?;
    m.add_class::<PyParticleBelief>()?;
    m.add_class::<PyExactBelief>()?;
    m.add_class::<PyDespot>()?;
    m.add_class::<PyMdpBounds>()?;
    m.add_class::<PyTabulatedPolicy>()?;
    m.add_function(wrap_pyfunction!(mdp_bounds, m)?)?;
    m.add_function(wrap_pyfunction!(tiger, m)?)?;
    m.add_function(wrap_pyfunction!(rock_sample, m)?)?;
    m.add_function(wrap_pyfunction!(tag, m)?)?;
    m.add_function(wrap_pyfunction!(tabular_pomdp, m)?)?;
    m.add_function(wrap_pyfunction!(tabular_pomdp_sparse, m)?)?;
    m.add_function(wrap_pyfunction!(py_value_iteration, m)?)?;
    m.add_function(wrap_pyfunction!(value_iteration_table, m)?)?;
    Ok(())
}
