//! The belief classes (`ParticleBelief`, `ExactBelief`).

use super::err;
use super::models;
use crate::args::{self, Kind};
use crate::errors::core;
use adacorl_core::planning::belief::{Belief, ExactBelief, ParticleBelief};
use adacorl_core::planning::Pomdp;
use adacorl_core::CoreError;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use rand::SeedableRng;
use rand_pcg::Pcg64;
use std::sync::Arc;

/// `belief.update(action, obs)` of either class: the arguments read, the fallback's name.
pub(super) fn update(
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
    pub(super) inner: ParticleBelief,
    pub(super) model: Arc<dyn Pomdp>,
    pub(super) rng: Pcg64,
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
        let model = models::pomdp("model", model)?;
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
    pub(super) inner: ExactBelief,
    pub(super) model: Arc<dyn Pomdp>,
    pub(super) rng: Pcg64,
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
        let model = models::pomdp("model", model)?;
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
pub(super) fn with_belief<R>(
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
