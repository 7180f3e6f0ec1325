//! The planner class (`Despot`): its options read, its bounds resolved, its decisions.

use super::belief::with_belief;
use super::models;
use super::solve::{PyMdpBounds, PyTabulatedPolicy};
use super::{err, interrupted};
use crate::args::{self, Kind};
use crate::errors::core;
use adacorl_core::planning::bounds::{DefaultPolicySpec, UpperBoundSpec};
use adacorl_core::planning::despot::{Despot, DespotConfig, SearchStats};
use adacorl_core::planning::Pomdp;
use adacorl_core::CoreError;
use numpy::PyReadonlyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Bounds computed for one model are refused by a planner of another.
pub(super) fn same_model(name: &str, of: (&str, u64), model: &dyn Pomdp) -> PyResult<()> {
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
pub(super) fn parse_upper_bound(
    obj: &Bound<'_, PyAny>,
    model: &dyn Pomdp,
) -> PyResult<UpperBoundSpec> {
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
pub(super) fn parse_default_policy(
    obj: &Bound<'_, PyAny>,
    model: &dyn Pomdp,
) -> PyResult<DefaultPolicySpec> {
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
pub(super) fn is_scalar(obj: &Bound<'_, PyAny>) -> bool {
    obj.getattr("ndim")
        .map_or(true, |d| d.extract::<usize>().ok() == Some(0))
        && obj.try_iter().is_err()
}

pub(crate) fn stats_dict<'py>(py: Python<'py>, s: &SearchStats) -> PyResult<Bound<'py, PyDict>> {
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
        let m = models::pomdp("model", model)?;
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

    fn root_action_values(&self) -> Option<Vec<(usize, f64, f64)>> {
        self.inner.root_action_values()
    }
}
