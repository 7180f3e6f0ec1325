//! The POMDP class (`Pomdp`) and its constructors: Tiger, RockSample, Tag, tabular (dense
//! and CSR).

use super::err;
use crate::args::{self, Kind};
use crate::errors::core;
use adacorl_core::planning::belief::check_particle_count;
use adacorl_core::planning::csr::{state_action_rows, Csr};
use adacorl_core::planning::problems::{RockSample, Tag, Tiger};
use adacorl_core::planning::tabular::dense_dims;
use adacorl_core::planning::{check_action, check_obs, check_state, Explicit, Pomdp, TabularPomdp};
use adacorl_core::CoreError;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;
use rand::SeedableRng;
use rand_pcg::Pcg64;
use std::sync::Arc;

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
    pub(super) fn checked_state(&self, name: &str, state: &Bound<'_, PyAny>) -> PyResult<u64> {
        let s = args::state(name, state)?;
        core(check_state(self.inner.as_ref(), name, s))?;
        Ok(s)
    }
    pub(super) fn state_action_named(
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
    pub(super) fn state_action(
        &self,
        state: &Bound<'_, PyAny>,
        action: &Bound<'_, PyAny>,
    ) -> PyResult<(u64, usize)> {
        self.state_action_named("state", state, action)
    }
    /// The explicit part, with `state` and `action` read and checked against it.
    pub(super) fn explicit_checked(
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

pub(super) fn wrap(m: impl Pomdp + 'static) -> PyPomdp {
    PyPomdp { inner: Arc::new(m) }
}

#[pyfunction]
#[pyo3(signature = (accuracy=None, discount=None))]
pub(super) fn tiger(
    accuracy: Option<&Bound<'_, PyAny>>,
    discount: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyPomdp> {
    let accuracy = args::opt_real("accuracy", accuracy, Kind::Model)?;
    let discount = args::opt_real("discount", discount, Kind::Model)?;
    Ok(wrap(core(Tiger::new(accuracy, discount))?))
}

#[pyfunction]
pub(super) fn rock_sample(n: &Bound<'_, PyAny>, k: &Bound<'_, PyAny>) -> PyResult<PyPomdp> {
    let n = args::size("n", n, Kind::Model)?;
    let k = args::size("k", k, Kind::Model)?;
    Ok(wrap(core(RockSample::new(n, k))?))
}

#[pyfunction]
pub(super) fn tag() -> PyPomdp {
    wrap(Tag::default())
}

#[pyfunction]
#[pyo3(signature = (t, o, r, b0, discount, terminal=None, num_hidden=None))]
#[allow(clippy::too_many_arguments)]
pub(super) fn tabular_pomdp(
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
    let dims = core(dense_dims(t.as_array().shape(), o.as_array().shape()))?;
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

/// `T` as CSR of shape `(S * A, S)` (row `s * A + a`), `O` as CSR of shape `(A * S, O)`
/// (row `a * S + s2`).
#[pyfunction]
#[pyo3(signature = (dims, t_csr, o_csr, r, b0, discount, terminal=None, num_hidden=None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
pub(super) fn tabular_pomdp_sparse(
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
    let rows_n = core(state_action_rows("T", ns, na))?;
    let rows = |name,
                csr: &(
        PyReadonlyArray1<i64>,
        PyReadonlyArray1<i64>,
        PyReadonlyArray1<f64>,
    )| {
        let (p, i, d) = (csr.0.as_array(), csr.1.as_array(), csr.2.as_array());
        let (p, i, d) = (p.to_vec(), i.to_vec(), d.to_vec());
        let m = Csr {
            indptr: &p,
            indices: &i,
            data: &d,
        };
        core(m.rows(name, rows_n))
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

/// A model argument: any `Pomdp` (robot POMDPs included).
pub(crate) fn pomdp(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Arc<dyn Pomdp>> {
    match obj.downcast::<PyPomdp>() {
        Ok(m) => Ok(m.get().inner.clone()),
        Err(_) => Err(args::error(
            Kind::Model,
            name,
            format!("expected a Pomdp, got {}", args::show(obj)),
        )),
    }
}
