//! Bindings of `adacorl_core::sim::closed_loop`: teammates, policies, the hand-crafted
//! rules and `Loop` (`python/adacorl/sim/loop.py` wraps them; names as in `_core.pyi`).

use crate::args::{self, Kind};
use crate::errors::core;
use crate::planning::{stats_dict, PyDespot};
use crate::robot::PyRobotPomdp;
use crate::sim::{human_map, PySimHuman};
use crate::task::PyFactoredTask;
use adacorl_core::planning::pomdp::Pomdp;
use adacorl_core::robot::RobotPomdp;
use adacorl_core::sim::{
    BeliefKind, CommRules, DespotPolicy, DespotState, External, ExternalPolicy, Loop, ModelWorld,
    Policy, ReplayedTrace, RuleCommand, RulesMemory, ScriptedPolicy, Simulated, TaskWorld,
    Teammate,
};
use adacorl_core::CoreError;
use numpy::{IntoPyArray, PyReadonlyArray3};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

fn err<T>(e: CoreError) -> PyResult<T> {
    core(Err(e))
}

fn interrupted() -> bool {
    Python::with_gil(|py| py.check_signals().is_err())
}

enum TeammateProto {
    Simulated(Py<PySimHuman>),
    Replayed(ReplayedTrace),
    External,
}

/// A teammate of the loop; each loop starts a fresh copy.
#[pyclass(name = "Teammate", module = "adacorl._core", frozen)]
pub struct PyTeammate {
    proto: TeammateProto,
}

impl PyTeammate {
    fn make(&self, py: Python<'_>) -> Box<dyn Teammate> {
        match &self.proto {
            TeammateProto::Simulated(h) => Box::new(Simulated(h.bind(py).get().make())),
            TeammateProto::Replayed(t) => Box::new(t.clone()),
            TeammateProto::External => Box::new(External::default()),
        }
    }
    fn states(&self, py: Python<'_>) -> Option<usize> {
        match &self.proto {
            TeammateProto::Simulated(h) => Some(h.bind(py).get().make().num_states()),
            _ => None,
        }
    }
}

#[pymethods]
impl PyTeammate {
    /// "simulated", "replayed" or "external".
    #[getter]
    fn kind(&self) -> &'static str {
        match self.proto {
            TeammateProto::Simulated(_) => "simulated",
            TeammateProto::Replayed(_) => "replayed",
            TeammateProto::External => "external",
        }
    }
}

#[pyfunction]
fn simulated_teammate(human: Py<PySimHuman>) -> PyTeammate {
    PyTeammate {
        proto: TeammateProto::Simulated(human),
    }
}

#[pyfunction]
fn external_teammate() -> PyTeammate {
    PyTeammate {
        proto: TeammateProto::External,
    }
}

/// `said`/`latent`: -1 for nothing / unknown.
#[pyfunction]
#[pyo3(signature = (actions, said=None, latent=None))]
fn replayed_trace(
    actions: Vec<usize>,
    said: Option<Vec<i64>>,
    latent: Option<Vec<i64>>,
) -> PyResult<PyTeammate> {
    let opt = |v: Option<Vec<i64>>| -> Vec<Option<usize>> {
        v.unwrap_or_default()
            .into_iter()
            .map(|x| usize::try_from(x).ok())
            .collect()
    };
    let t = core(ReplayedTrace::new(actions, opt(said), opt(latent)))?;
    Ok(PyTeammate {
        proto: TeammateProto::Replayed(t),
    })
}

/// The hand-crafted communication rules (`adacorl_core::sim::rules`).
#[pyclass(name = "CommRules", module = "adacorl._core", frozen)]
pub struct PyCommRules {
    inner: Arc<CommRules>,
}

#[pymethods]
impl PyCommRules {
    /// `commands`: `(action, where (S_H,), blocked cups)`; `informs`: `(action, cup)`.
    #[new]
    #[pyo3(signature = (threshold, gap, env_stride, near_cup, unfilled, commands, informs, asks, blocks, next_of))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        threshold: f64,
        gap: usize,
        env_stride: usize,
        near_cup: Vec<i32>,
        unfilled: Vec<Vec<u32>>,
        commands: Vec<(usize, Vec<bool>, Vec<u32>)>,
        informs: Vec<(usize, u32)>,
        asks: Vec<usize>,
        blocks: Vec<Vec<u32>>,
        next_of: Vec<Vec<u32>>,
    ) -> Self {
        let commands = commands
            .into_iter()
            .map(|(action, where_, blocks)| RuleCommand {
                action,
                where_,
                blocks,
            })
            .collect();
        PyCommRules {
            inner: Arc::new(CommRules {
                threshold,
                gap,
                env_stride,
                near_cup,
                unfilled,
                commands,
                informs,
                asks,
                blocks,
                next_of,
            }),
        }
    }

    /// The message action at task state `(h, r, e)` with belief `probs`, or None.
    #[pyo3(signature = (state, probs, t, last_message=None, informed=Vec::new(), stopped=false))]
    fn choose(
        &self,
        state: (usize, usize, usize),
        probs: Vec<f64>,
        t: usize,
        last_message: Option<usize>,
        informed: Vec<usize>,
        stopped: bool,
    ) -> PyResult<Option<usize>> {
        let k = self.inner.blocks.len();
        if probs.len() != k {
            return err(CoreError::data(
                "probs",
                format!("expected {k} entries, got {}", probs.len()),
            ));
        }
        let (_, r, e) = state;
        if r >= self.inner.near_cup.len() || e / self.inner.env_stride >= self.inner.unfilled.len()
        {
            return err(CoreError::data(
                "state",
                format!("{state:?} is outside the rules' tables"),
            ));
        }
        if let Some(c) = self
            .inner
            .commands
            .iter()
            .find(|c| state.0 >= c.where_.len())
        {
            return err(CoreError::data(
                "state",
                format!(
                    "human state {} is outside command {}'s table",
                    state.0, c.action
                ),
            ));
        }
        let mem = RulesMemory {
            last_message,
            informed: informed.into_iter().collect(),
        };
        Ok(self.inner.choose(state, &probs, t, &mem, stopped))
    }
}

enum PolicyProto {
    Despot {
        planner: Py<PyDespot>,
        /// The planner's model when it is a robot POMDP.
        planned: Option<Arc<RobotPomdp>>,
        interleaved: bool,
        listen: bool,
        rules: Option<Arc<CommRules>>,
    },
    Scripted(ScriptedPolicy),
    External,
}

/// A robot policy of the loop (its state is the loop's).
#[pyclass(name = "Policy", module = "adacorl._core", frozen)]
pub struct PyPolicy {
    proto: PolicyProto,
}

#[pymethods]
impl PyPolicy {
    #[getter]
    fn kind(&self) -> &'static str {
        match &self.proto {
            PolicyProto::Despot { rules: Some(_), .. } => "rules",
            PolicyProto::Despot { .. } => "despot",
            PolicyProto::Scripted(_) => "scripted",
            PolicyProto::External => "external",
        }
    }
}

/// `model`: the model `planner` plans on (checked).
#[pyfunction]
#[pyo3(signature = (planner, model, interleaved=true, listen=false, rules=None))]
fn despot_policy(
    py: Python<'_>,
    planner: Py<PyDespot>,
    model: &Bound<'_, PyAny>,
    interleaved: bool,
    listen: bool,
    rules: Option<&PyCommRules>,
) -> PyResult<PyPolicy> {
    let m = crate::planning::pomdp("model", model)?;
    let own = planner.bind(py).borrow().inner.model().clone();
    if !std::ptr::eq(Arc::as_ptr(&m) as *const u8, Arc::as_ptr(&own) as *const u8) {
        return err(CoreError::data(
            "planner",
            "plans on another model than the one given with it",
        ));
    }
    let planned = model
        .downcast::<PyRobotPomdp>()
        .ok()
        .map(|r| r.get().robot.clone());
    Ok(PyPolicy {
        proto: PolicyProto::Despot {
            planner,
            planned,
            interleaved,
            listen: listen || rules.is_some(),
            rules: rules.map(|r| r.inner.clone()),
        },
    })
}

#[pyfunction]
#[pyo3(signature = (actions, then=None))]
fn scripted_policy(actions: Vec<usize>, then: Option<usize>) -> PyPolicy {
    PyPolicy {
        proto: PolicyProto::Scripted(ScriptedPolicy { actions, then }),
    }
}

/// A robot whose action is given to each `Loop.step` (`robot_action`).
#[pyfunction]
fn external_policy() -> PyPolicy {
    PyPolicy {
        proto: PolicyProto::External,
    }
}

enum Bound_ {
    Despot {
        planner: Py<PyDespot>,
        state: Box<DespotState>,
    },
    Scripted(ScriptedPolicy),
    External(ExternalPolicy),
}

/// The closed loop, one step at a time (`adacorl.sim.Loop`).
#[pyclass(name = "Loop", module = "adacorl._core")]
pub struct PyLoop {
    inner: Loop,
    policy: Bound_,
    num_latent: usize,
}

impl PyLoop {
    /// Run `f` with the policy lent out (the planner borrowed from its Python object), the
    /// GIL released.
    fn with_policy<R: Send>(
        &mut self,
        py: Python<'_>,
        f: impl FnOnce(&mut Loop, &mut dyn Policy) -> adacorl_core::Result<R> + Send,
    ) -> PyResult<R> {
        let lp = &mut self.inner;
        match &mut self.policy {
            Bound_::Despot { planner, state } => {
                let mut p = planner.bind(py).try_borrow_mut().map_err(|_| {
                    crate::args::error(
                        Kind::Config,
                        "planner",
                        "is in use elsewhere (one loop or call at a time)".into(),
                    )
                })?;
                let planner = &mut p.inner;
                core(py.allow_threads(move || {
                    let mut pol = DespotPolicy { planner, state };
                    f(lp, &mut pol)
                }))
            }
            Bound_::Scripted(s) => core(py.allow_threads(move || f(lp, s))),
            Bound_::External(s) => core(py.allow_threads(move || f(lp, s))),
        }
    }
}

#[pymethods]
impl PyLoop {
    /// A task world (`model` a RobotPomdp, `teammate` given) or, with `teammate=None`, the
    /// planner's model simulating itself (`belief`: "exact" or "particle").
    #[new]
    #[pyo3(signature = (model, policy, teammate, max_steps, seed, safety_stop=true, g=None, belief="exact", num_particles=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        model: &Bound<'_, PyAny>,
        policy: &PyPolicy,
        teammate: Option<&PyTeammate>,
        max_steps: &Bound<'_, PyAny>,
        seed: &Bound<'_, PyAny>,
        safety_stop: bool,
        g: Option<PyReadonlyArray3<'_, u32>>,
        belief: &str,
        num_particles: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let max_steps = args::size("max_steps", max_steps, Kind::Config)?;
        let seed = args::seed("random_state", seed)?;
        let planned: Option<Arc<dyn Pomdp>> = match &policy.proto {
            PolicyProto::Despot { planner, .. } => {
                Some(planner.bind(py).borrow().inner.model().clone())
            }
            PolicyProto::Scripted(_) | PolicyProto::External => None,
        };
        let (world, robot): (Box<dyn adacorl_core::sim::World>, Option<Arc<RobotPomdp>>) =
            match teammate {
                Some(tm) => {
                    if let Ok(t) = model.downcast::<PyFactoredTask>() {
                        let task = t.borrow().inner.clone();
                        let g = human_map(&task, tm.states(py), g)?;
                        let w = TaskWorld::of_task(task, tm.make(py), g, safety_stop, seed);
                        (Box::new(core(w)?), None)
                    } else {
                        let robot = match model.downcast::<PyRobotPomdp>() {
                            Ok(m) => m.get().robot.clone(),
                            Err(_) => {
                                return err(CoreError::model(
                                    "model",
                                    format!(
                                        "a teammate acts in a task: expected a RobotPomdp or \
                                         a task, got {}",
                                        args::show(model)
                                    ),
                                ))
                            }
                        };
                        let g = human_map(robot.task(), tm.states(py), g)?;
                        let w = TaskWorld::new(robot.clone(), tm.make(py), g, safety_stop, seed);
                        (Box::new(core(w)?), Some(robot))
                    }
                }
                None => {
                    let m = crate::planning::pomdp("model", model)?;
                    let kind = match belief {
                        "exact" => BeliefKind::Exact,
                        "particle" => BeliefKind::Particle {
                            num_particles: args::opt_size(
                                "num_particles",
                                num_particles,
                                Kind::Config,
                            )?
                            .unwrap_or(500),
                        },
                        other => {
                            return err(CoreError::config(
                                "belief",
                                format!("expected 'exact' or 'particle', got {other:?}"),
                            ))
                        }
                    };
                    (Box::new(ModelWorld::new(m, kind, seed)), None)
                }
            };
        // The planner plans on the loop's model, or (task worlds) on a projection of it.
        let world_model = world.model();
        let same = match (&planned, &world_model) {
            (None, _) => true,
            (Some(p), Some(w)) => {
                std::ptr::eq(Arc::as_ptr(p) as *const u8, Arc::as_ptr(w) as *const u8)
            }
            (Some(_), None) => {
                return err(CoreError::model(
                    "model",
                    "an R-DESPOT robot needs the loop's robot POMDP, not a bare task",
                ))
            }
        };
        let planned_robot = match (&policy.proto, &robot, same) {
            (
                PolicyProto::Despot {
                    planned: Some(p), ..
                },
                Some(_),
                false,
            ) => Some(p.clone()),
            (PolicyProto::Despot { .. }, _, false) => {
                return err(CoreError::data(
                    "planner",
                    "plans on another model than the loop's",
                ))
            }
            _ => None,
        };
        let num_latent = robot.as_ref().map_or(0, |r| r.num_latent());
        let inner = core(Loop::new(world, max_steps))?;
        let policy = match &policy.proto {
            PolicyProto::Despot {
                planner,
                interleaved,
                listen,
                rules,
                ..
            } => {
                let mut state = DespotState::new(*interleaved, *listen, rules.clone());
                if let Some(r) = &robot {
                    if let Some(rules) = rules {
                        let t = r.task();
                        core(rules.validate(t.sizes(), r.num_latent(), t.robot_actions()))?;
                    }
                    core(state.begin(r, planned_robot.as_ref(), inner.world().state_index()))?;
                } else if rules.is_some() {
                    return err(CoreError::config(
                        "rules",
                        "need a task world with a teammate",
                    ));
                }
                Bound_::Despot {
                    planner: planner.clone_ref(py),
                    state: Box::new(state),
                }
            }
            PolicyProto::Scripted(s) => Bound_::Scripted(s.clone()),
            PolicyProto::External => Bound_::External(ExternalPolicy::default()),
        };
        Ok(PyLoop {
            inner,
            policy,
            num_latent,
        })
    }

    /// `(s_H, s_R, s_E)` of a task world; the state index of a model world.
    #[getter]
    fn state(&self, py: Python<'_>) -> PyResult<PyObject> {
        let w = self.inner.world();
        Ok(match w.task_state() {
            Some(s) => s.into_pyobject(py)?.into_any().unbind(),
            None => w.state_index().into_pyobject(py)?.into_any().unbind(),
        })
    }
    /// The joint index of the state.
    #[getter]
    fn state_index(&self) -> u64 {
        self.inner.world().state_index()
    }
    /// The teammate's observable state `s_A = g(s, a_R)` for the pending robot action (the
    /// no-op before `plan`); None in a model world.
    #[getter]
    fn human_view(&self) -> PyResult<Option<usize>> {
        let w = self.inner.world();
        let a = self.inner.pending_action().unwrap_or(w.wait());
        core(w.human_view(a))
    }
    /// The teammate's latent state now, when known.
    #[getter]
    fn latent(&self) -> Option<usize> {
        self.inner.world().latent()
    }
    #[getter]
    fn t(&self) -> usize {
        self.inner.t()
    }
    #[getter]
    fn done(&self) -> bool {
        self.inner.done()
    }
    #[getter]
    fn max_steps(&self) -> usize {
        self.inner.max_steps()
    }
    #[getter]
    fn stop_engaged(&self) -> bool {
        self.inner.world().stop_engaged()
    }
    #[getter]
    fn pending_action(&self) -> Option<usize> {
        self.inner.pending_action()
    }
    /// The loop's exact belief over `x_H` (None for particles).
    #[getter]
    fn belief<'py>(&self, py: Python<'py>) -> Option<Bound<'py, numpy::PyArray1<f64>>> {
        self.inner
            .belief_probs()
            .map(|p| p.to_vec().into_pyarray(py))
    }

    /// Choose the coming step's robot action (GIL released).
    fn plan(&mut self, py: Python<'_>) -> PyResult<usize> {
        self.with_policy(py, |lp, pol| lp.plan(pol, &interrupted))
    }

    /// Execute the coming step: `(executed, stopped, human_action, said, reward, terminal,
    /// chosen)`.
    #[pyo3(signature = (human_action=None, said=None, robot_action=None))]
    #[allow(clippy::type_complexity)]
    fn step(
        &mut self,
        py: Python<'_>,
        human_action: Option<&Bound<'_, PyAny>>,
        said: Option<&Bound<'_, PyAny>>,
        robot_action: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<(usize, bool, Option<usize>, Option<usize>, f64, bool, usize)> {
        let ra = args::opt_size("robot_action", robot_action, Kind::Data)?;
        match (&mut self.policy, ra) {
            (Bound_::External(p), Some(a)) => {
                let n = self.inner.world().num_actions();
                if a >= n {
                    return err(CoreError::data(
                        "robot_action",
                        format!("{a} is outside 0..{n}"),
                    ));
                }
                if self.inner.pending_action().is_none() {
                    p.give(a)
                }
            }
            (Bound_::External(_), None) if self.inner.pending_action().is_none() => {
                return err(CoreError::data(
                    "robot_action",
                    "an external robot's step needs robot_action",
                ));
            }
            (_, Some(_)) => {
                return err(CoreError::data(
                    "robot_action",
                    "the robot's policy chooses its actions; only an external robot takes \
                     robot_action",
                ))
            }
            _ => {}
        }
        let a = args::opt_size("human_action", human_action, Kind::Data)?;
        let said = args::opt_size("said", said, Kind::Data)?;
        if a.is_none() && said.is_some() {
            return err(CoreError::data(
                "said",
                "comes with human_action (what the person answered after acting)",
            ));
        }
        let human = a.map(|a| (a, said));
        let o = self.with_policy(py, move |lp, pol| lp.step(pol, human, &interrupted))?;
        Ok((
            o.executed,
            o.stopped,
            o.human_action,
            o.said,
            o.reward,
            o.terminal,
            o.chosen,
        ))
    }

    /// Put this fresh loop at the state after `steps`, each `(chosen robot action,
    /// human_action or None, said or None)` as committed (no planning); returns the state.
    fn restore(
        &mut self,
        py: Python<'_>,
        steps: Vec<(usize, Option<usize>, Option<usize>)>,
    ) -> PyResult<u64> {
        if self.inner.t() != 0 || self.inner.pending_action().is_some() {
            return err(CoreError::data("steps", "restore needs a fresh loop"));
        }
        self.with_policy(py, move |lp, pol| {
            for (chosen, ah, said) in steps {
                lp.replay_step(pol, chosen, ah.map(|a| (a, said)), &interrupted)?;
            }
            Ok(lp.world().state_index())
        })
    }

    /// Step to the end in Rust (a teammate and policy that need no input).
    fn finish(&mut self, py: Python<'_>) -> PyResult<()> {
        self.with_policy(py, |lp, pol| {
            while !lp.done() {
                lp.step(pol, None, &interrupted)?;
            }
            Ok(())
        })
    }

    /// The episode record so far, as arrays.
    fn record<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let rec = self.inner.snapshot();
        let d = PyDict::new(py);
        d.set_item("state", rec.state.into_pyarray(py))?;
        d.set_item("human", rec.human.into_pyarray(py))?;
        d.set_item("robot", rec.robot.into_pyarray(py))?;
        d.set_item("env", rec.env.into_pyarray(py))?;
        d.set_item("latent", rec.latent.into_pyarray(py))?;
        d.set_item("belief", rec.belief.into_pyarray(py))?;
        d.set_item("num_latent", self.num_latent)?;
        d.set_item("human_action", rec.human_action.into_pyarray(py))?;
        d.set_item("robot_action", rec.robot_action.into_pyarray(py))?;
        d.set_item("robot_executed", rec.robot_executed.into_pyarray(py))?;
        d.set_item("obs", rec.obs.into_pyarray(py))?;
        d.set_item("reward", rec.reward.into_pyarray(py))?;
        d.set_item("safety_stop", rec.safety_stop.into_pyarray(py))?;
        d.set_item("said", rec.said.into_pyarray(py))?;
        d.set_item("belief_reset", rec.belief_reset.into_pyarray(py))?;
        let fb: Vec<&str> = rec.fallback.iter().map(|f| f.as_str()).collect();
        d.set_item("fallback", fb)?;
        let s = &rec.search;
        d.set_item(
            "trials",
            s.iter()
                .map(|x| x.trials)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        d.set_item(
            "gap",
            s.iter().map(|x| x.gap).collect::<Vec<_>>().into_pyarray(py),
        )?;
        d.set_item(
            "decision_s",
            s.iter()
                .map(|x| x.time_s)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        d.set_item(
            "reused_tree",
            s.iter()
                .map(|x| x.reused_tree)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        let search = s
            .iter()
            .map(|x| stats_dict(py, x))
            .collect::<PyResult<Vec<_>>>()?;
        d.set_item("search", search)?;
        d.set_item("total_reward", rec.total_reward)?;
        d.set_item("discounted_return", rec.discounted_return)?;
        d.set_item("done", rec.done)?;
        Ok(d)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyLoop>()?;
    m.add_class::<PyTeammate>()?;
    m.add_class::<PyPolicy>()?;
    m.add_class::<PyCommRules>()?;
    m.add_function(wrap_pyfunction!(simulated_teammate, m)?)?;
    m.add_function(wrap_pyfunction!(external_teammate, m)?)?;
    m.add_function(wrap_pyfunction!(replayed_trace, m)?)?;
    m.add_function(wrap_pyfunction!(despot_policy, m)?)?;
    m.add_function(wrap_pyfunction!(scripted_policy, m)?)?;
    m.add_function(wrap_pyfunction!(external_policy, m)?)?;
    Ok(())
}
