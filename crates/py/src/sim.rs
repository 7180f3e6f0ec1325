//! Bindings of `adacorl_core::sim`: simulated humans, closed-loop episodes, human traces.
//! Argument names match `python/adacorl/sim/` and `_core.pyi`.

use crate::args::{self, Kind};
use crate::errors::core;
use crate::planning::PyDespot;
use crate::robot::{human_amm, observed_map, PyRobotPomdp};
use crate::task::PyFactoredTask;
use adacorl_core::robot::{HumanAmm, ObservedMap};
use adacorl_core::sim::{
    self, AmmHuman, Effect, IntentHuman, IntentSpec, SimHuman, Talk, World, WorldOptions,
};
use adacorl_core::CoreError;
use numpy::{
    IntoPyArray, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3, PyReadonlyArray4,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

fn err<T>(e: CoreError) -> PyResult<T> {
    core(Err(e))
}

fn interrupted() -> bool {
    Python::with_gil(|py| py.check_signals().is_err())
}

#[derive(Clone)]
enum Proto {
    Amm(Arc<HumanAmm>, Option<Talk>),
    Intent(IntentHuman),
}

/// A simulated human: each episode starts a fresh copy.
#[pyclass(name = "SimHuman", module = "adacorl._core", frozen)]
pub struct PySimHuman {
    proto: Proto,
}

impl PySimHuman {
    fn make(&self) -> Box<dyn SimHuman> {
        match &self.proto {
            Proto::Amm(a, talk) => {
                let h = AmmHuman::new(a.clone());
                match talk {
                    // Checked when the prototype was made.
                    Some(t) => {
                        Box::new(h.with_talk(*t).unwrap_or_else(|_| AmmHuman::new(a.clone())))
                    }
                    None => Box::new(h),
                }
            }
            Proto::Intent(h) => Box::new(h.clone()),
        }
    }
}

#[pymethods]
impl PySimHuman {
    /// `(K, S_A, A_H)`.
    #[getter]
    fn sizes(&self) -> (usize, usize, usize) {
        let h = self.make();
        (h.num_latent(), h.num_states(), h.num_actions())
    }
    #[getter]
    fn kind(&self) -> &'static str {
        match self.proto {
            Proto::Amm(..) => "amm",
            Proto::Intent(_) => "intent",
        }
    }
}

fn talk_of(talk: Option<(f64, f64, f64)>) -> Option<Talk> {
    talk.map(|(p_r, p_t, p_a)| Talk { p_r, p_t, p_a })
}

#[pyfunction]
#[pyo3(signature = (b_x, t_x, pi, talk=None))]
fn amm_human(
    b_x: PyReadonlyArray1<'_, f64>,
    t_x: PyReadonlyArray4<'_, f64>,
    pi: PyReadonlyArray3<'_, f64>,
    talk: Option<(f64, f64, f64)>,
) -> PyResult<PySimHuman> {
    let amm = Arc::new(human_amm(&b_x, &t_x, &pi)?);
    let talk = talk_of(talk);
    if let Some(t) = talk {
        core(AmmHuman::new(amm.clone()).with_talk(t))?;
    }
    Ok(PySimHuman {
        proto: Proto::Amm(amm, talk),
    })
}

/// One context's effect: `(kind, target, when, avoid, p)` with kind "none", "redirect" or
/// "avoid".
type EffectIn = (String, usize, Vec<bool>, Vec<bool>, f64);

fn effect_of(e: EffectIn) -> PyResult<Effect> {
    let (kind, target, when, avoid, p) = e;
    match kind.as_str() {
        "none" => Ok(Effect::None),
        "redirect" => Ok(Effect::Redirect { target, when, p }),
        "avoid" => Ok(Effect::Avoid { avoid, p }),
        other => err(CoreError::model(
            "effects",
            format!("unknown kind {other:?} (none, redirect, avoid)"),
        )),
    }
}

#[pyfunction]
#[pyo3(signature = (pi, b_x, landmark, duration, next, counts, effects=None, talk=None))]
#[allow(clippy::too_many_arguments)]
fn intent_human(
    pi: PyReadonlyArray3<'_, f64>,
    b_x: PyReadonlyArray1<'_, f64>,
    landmark: PyReadonlyArray1<'_, u32>,
    duration: PyReadonlyArray2<'_, u32>,
    next: PyReadonlyArray2<'_, f64>,
    counts: PyReadonlyArray1<'_, bool>,
    effects: Option<Vec<EffectIn>>,
    talk: Option<(f64, f64, f64)>,
) -> PyResult<PySimHuman> {
    let ps = pi.shape();
    if duration.shape()[1] != 2 {
        return err(CoreError::model(
            "duration",
            format!("shape {:?}, want (K, 2)", duration.shape()),
        ));
    }
    let d = duration.as_array();
    let spec = IntentSpec {
        sizes: (ps[0], ps[1], ps[2]),
        pi: pi.as_array().iter().copied().collect(),
        b_x: b_x.as_array().to_vec(),
        landmark: landmark.as_array().to_vec(),
        duration: (0..d.shape()[0]).map(|i| (d[[i, 0]], d[[i, 1]])).collect(),
        next: next.as_array().iter().copied().collect(),
        counts: counts.as_array().to_vec(),
        contexts: effects.as_ref().map_or(1, |e| e.len()),
        effects: match effects {
            Some(e) => e.into_iter().map(effect_of).collect::<PyResult<Vec<_>>>()?,
            None => vec![Effect::None],
        },
        talk: talk_of(talk),
    };
    Ok(PySimHuman {
        proto: Proto::Intent(core(IntentHuman::new(spec))?),
    })
}

fn human_map(
    task: &adacorl_core::task::FactoredTask,
    human: &dyn SimHuman,
    g: Option<PyReadonlyArray3<'_, u32>>,
) -> PyResult<ObservedMap> {
    match g {
        Some(g) => observed_map(&g, task, human.num_states()),
        None => {
            let (sh, _, _) = task.sizes();
            if human.num_states() != sh {
                return err(CoreError::model(
                    "human",
                    format!(
                        "the simulated human observes {} states, the task's human factor has {sh}; \
                         give g",
                        human.num_states()
                    ),
                ));
            }
            Ok(ObservedMap::identity(sh))
        }
    }
}

#[pyfunction]
#[pyo3(signature = (model, planner, human, max_steps, interleaved, safety_stop, seed, g=None))]
#[allow(clippy::too_many_arguments)]
fn run_world<'py>(
    py: Python<'py>,
    model: &Bound<'py, PyRobotPomdp>,
    planner: &Bound<'py, PyDespot>,
    human: &PySimHuman,
    max_steps: &Bound<'py, PyAny>,
    interleaved: bool,
    safety_stop: bool,
    seed: &Bound<'py, PyAny>,
    g: Option<PyReadonlyArray3<'py, u32>>,
) -> PyResult<Bound<'py, PyDict>> {
    let max_steps = args::size("max_steps", max_steps, Kind::Config)?;
    let seed = args::seed("random_state", seed)?;
    let robot = model.get().robot.clone();
    let h = human.make();
    let g = human_map(robot.task(), h.as_ref(), g)?;
    let opts = WorldOptions {
        max_steps,
        interleaved,
        safety_stop,
        seed,
    };
    let mut planner = planner.borrow_mut();
    let p = &mut planner.inner;
    let rec = core(py.allow_threads(|| sim::run_episode(&robot, p, h, &g, &opts, &interrupted)))?;
    let d = PyDict::new(py);
    d.set_item("human", rec.human.into_pyarray(py))?;
    d.set_item("robot", rec.robot.into_pyarray(py))?;
    d.set_item("env", rec.env.into_pyarray(py))?;
    d.set_item("latent", rec.latent.into_pyarray(py))?;
    d.set_item("belief", rec.belief.into_pyarray(py))?;
    d.set_item("human_action", rec.human_action.into_pyarray(py))?;
    d.set_item("robot_action", rec.robot_action.into_pyarray(py))?;
    d.set_item("robot_executed", rec.robot_executed.into_pyarray(py))?;
    d.set_item("reward", rec.reward.into_pyarray(py))?;
    d.set_item("safety_stop", rec.safety_stop.into_pyarray(py))?;
    d.set_item("said", rec.said.into_pyarray(py))?;
    d.set_item("belief_reset", rec.belief_reset.into_pyarray(py))?;
    d.set_item("trials", rec.trials.into_pyarray(py))?;
    d.set_item("gap", rec.gap.into_pyarray(py))?;
    d.set_item("decision_s", rec.decision_s.into_pyarray(py))?;
    d.set_item("reused_tree", rec.reused_tree.into_pyarray(py))?;
    d.set_item("total_reward", rec.total_reward)?;
    d.set_item("discounted_return", rec.discounted_return)?;
    d.set_item("done", rec.done)?;
    Ok(d)
}

#[pyfunction]
#[pyo3(signature = (task, human, n_traces, length, seed, finish_after=None, g=None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn human_traces<'py>(
    py: Python<'py>,
    task: &PyFactoredTask,
    human: &PySimHuman,
    n_traces: &Bound<'py, PyAny>,
    length: &Bound<'py, PyAny>,
    seed: &Bound<'py, PyAny>,
    finish_after: Option<&Bound<'py, PyAny>>,
    g: Option<PyReadonlyArray3<'py, u32>>,
) -> PyResult<(
    Bound<'py, numpy::PyArray1<i64>>,
    Bound<'py, numpy::PyArray1<i64>>,
    Bound<'py, numpy::PyArray1<i64>>,
    Bound<'py, numpy::PyArray1<i64>>,
)> {
    let n_traces = args::size("n_traces", n_traces, Kind::Config)?;
    let length = args::size("length", length, Kind::Config)?;
    let seed = args::seed("seed", seed)?;
    let finish_after = args::opt_size("finish_after", finish_after, Kind::Config)?;
    let mut h = human.make();
    let g = human_map(&task.inner, h.as_ref(), g)?;
    let t = task.inner.clone();
    let tr = core(py.allow_threads(|| {
        sim::human_traces(&t, h.as_mut(), &g, n_traces, length, finish_after, seed)
    }))?;
    let (s, a, x, off) = (tr.s, tr.a, tr.x, tr.offsets);
    Ok((
        s.into_pyarray(py),
        a.into_pyarray(py),
        x.into_pyarray(py),
        off.into_pyarray(py),
    ))
}

/// The world, one step at a time (`adacorl.sim.World`).
#[pyclass(name = "World", module = "adacorl._core")]
pub struct PyWorld {
    inner: World,
}

#[pymethods]
impl PyWorld {
    #[new]
    #[pyo3(signature = (task, human, seed, safety_stop=true, asks=None, g=None))]
    fn new(
        task: &PyFactoredTask,
        human: &PySimHuman,
        seed: &Bound<'_, PyAny>,
        safety_stop: bool,
        asks: Option<Vec<bool>>,
        g: Option<PyReadonlyArray3<'_, u32>>,
    ) -> PyResult<Self> {
        let seed = args::seed("seed", seed)?;
        let h = human.make();
        let g = human_map(&task.inner, h.as_ref(), g)?;
        let w = World::new(
            task.inner.clone(),
            h,
            g,
            safety_stop,
            asks.unwrap_or_default(),
            seed,
        );
        Ok(PyWorld { inner: core(w)? })
    }
    /// `(s_H, s_R, s_E)`.
    #[getter]
    fn state(&self) -> (usize, usize, usize) {
        self.inner.state()
    }
    /// The task state's joint index.
    #[getter]
    fn observed(&self) -> u64 {
        self.inner.observed()
    }
    #[getter]
    fn latent(&self) -> usize {
        self.inner.latent()
    }
    #[getter]
    fn done(&self) -> bool {
        self.inner.done()
    }
    #[getter]
    fn stop_engaged(&self) -> bool {
        self.inner.stop_engaged()
    }
    /// Execute `action`: `(executed, stopped, human_action, said or None, reward, terminal)`.
    #[allow(clippy::type_complexity)]
    fn step(
        &mut self,
        action: &Bound<'_, PyAny>,
    ) -> PyResult<(usize, bool, usize, Option<usize>, f64, bool)> {
        let action = args::action("action", action)?;
        let o = core(self.inner.step(action))?;
        Ok((
            o.executed,
            o.stopped,
            o.human_action,
            o.said,
            o.reward,
            o.terminal,
        ))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyWorld>()?;
    m.add_class::<PySimHuman>()?;
    m.add_function(wrap_pyfunction!(amm_human, m)?)?;
    m.add_function(wrap_pyfunction!(intent_human, m)?)?;
    m.add_function(wrap_pyfunction!(run_world, m)?)?;
    m.add_function(wrap_pyfunction!(human_traces, m)?)?;
    Ok(())
}
