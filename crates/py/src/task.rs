//! Bindings of `adacorl_core::task`: a factored task from its factor tables.
//! Argument names match `python/adacorl/task/model.py` and `_core.pyi`.

use crate::args::{self, Kind};
use crate::errors::core;
use adacorl_core::task::{FactorDims, FactorTable, FactoredTask, Names, Rewards, TaskParts};
use adacorl_core::CoreError;
use numpy::{
    IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray4,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use std::sync::Arc;

fn err<T>(e: CoreError) -> PyResult<T> {
    core(Err(e))
}

/// A factored task held by Rust.
#[pyclass(name = "FactoredTask", module = "adacorl._core", frozen)]
pub struct PyFactoredTask {
    pub inner: Arc<FactoredTask>,
}

/// One factor: `(next, prob, event)` of shape `(contexts, states, actions, width)`,
/// its event count and its names.
type FactorIn<'py> = (
    PyReadonlyArray4<'py, u32>,
    PyReadonlyArray4<'py, f64>,
    PyReadonlyArray4<'py, u32>,
    usize,
    Vec<String>,
    Vec<String>,
);

fn factor(name: &str, f: FactorIn<'_>) -> PyResult<FactorTable> {
    let (next, prob, event, num_events, states, actions) = f;
    let shape = next.shape().to_vec();
    for (what, other) in [("prob", prob.shape()), ("event", event.shape())] {
        if other != shape.as_slice() {
            return err(CoreError::model(
                name,
                format!("{what} has shape {other:?}, next has {shape:?}"),
            ));
        }
    }
    let dims = FactorDims {
        contexts: shape[0],
        states: shape[1],
        actions: shape[2],
        width: shape[3],
    };
    let names = Names {
        factor: name.to_string(),
        states,
        actions,
        contexts: Vec::new(),
    };
    core(FactorTable::new(
        names,
        dims,
        num_events,
        next.as_array().iter().copied().collect(),
        prob.as_array().iter().copied().collect(),
        event.as_array().iter().copied().collect(),
    ))
}

fn flat1(a: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    a.as_array().to_vec()
}
fn flat2<T: numpy::Element + Copy>(a: &PyReadonlyArray2<'_, T>) -> Vec<T> {
    a.as_array().iter().copied().collect()
}

#[pyfunction]
#[pyo3(signature = (name, human, robot, environment, robot_context, terminal, reward_env, reward_proximity, reward_human, reward_robot, reward_progress, safety, initial_human, initial_robot, initial_environment, discount, horizon=None, robot_wait=None))]
#[allow(clippy::too_many_arguments)]
fn factored_task(
    py: Python<'_>,
    name: String,
    human: FactorIn<'_>,
    robot: FactorIn<'_>,
    environment: FactorIn<'_>,
    robot_context: PyReadonlyArray1<'_, u32>,
    terminal: PyReadonlyArray1<'_, bool>,
    reward_env: PyReadonlyArray1<'_, f64>,
    reward_proximity: PyReadonlyArray2<'_, f64>,
    reward_human: PyReadonlyArray2<'_, f64>,
    reward_robot: PyReadonlyArray2<'_, f64>,
    reward_progress: PyReadonlyArray2<'_, f64>,
    safety: PyReadonlyArray2<'_, bool>,
    initial_human: PyReadonlyArray1<'_, f64>,
    initial_robot: PyReadonlyArray1<'_, f64>,
    initial_environment: PyReadonlyArray1<'_, f64>,
    discount: f64,
    horizon: Option<&Bound<'_, PyAny>>,
    robot_wait: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyFactoredTask> {
    let horizon = args::opt_size("horizon", horizon, Kind::Model)?;
    let robot_wait = args::opt_size("robot_wait", robot_wait, Kind::Model)?;
    let human = factor("human", human)?;
    let robot = factor("robot", robot)?;
    let env = factor("environment", environment)?;
    let parts = TaskParts {
        name,
        human,
        robot,
        env,
        robot_context: robot_context.as_array().to_vec(),
        terminal: terminal.as_array().to_vec(),
        rewards: Rewards {
            env: flat1(&reward_env),
            proximity: flat2(&reward_proximity),
            human: flat2(&reward_human),
            robot: flat2(&reward_robot),
            progress: flat2(&reward_progress),
        },
        safety: flat2(&safety),
        initial: [
            flat1(&initial_human),
            flat1(&initial_robot),
            flat1(&initial_environment),
        ],
        discount,
        horizon,
        robot_wait,
    };
    let task = py.allow_threads(|| FactoredTask::new(parts));
    Ok(PyFactoredTask {
        inner: Arc::new(core(task)?),
    })
}

fn check_index(name: &str, v: &Bound<'_, PyAny>, n: usize) -> PyResult<usize> {
    let v = args::size(name, v, Kind::Data)?;
    if v >= n {
        return err(CoreError::data(name, format!("{v} is outside 0..{n}")));
    }
    Ok(v)
}

type Any<'a, 'py> = &'a Bound<'py, PyAny>;

impl PyFactoredTask {
    /// `(s_H, s_R, s_E)` read and checked against the task's sizes.
    fn check(&self, h: Any, r: Any, e: Any) -> PyResult<(usize, usize, usize)> {
        let (sh, sr, se) = self.inner.sizes();
        Ok((
            check_index("human_state", h, sh)?,
            check_index("robot_state", r, sr)?,
            check_index("env_state", e, se)?,
        ))
    }
    fn check_actions(&self, ah: Any, ar: Any) -> PyResult<(usize, usize)> {
        Ok((
            check_index("human_action", ah, self.inner.human_actions())?,
            check_index("robot_action", ar, self.inner.robot_actions())?,
        ))
    }
}

#[pymethods]
impl PyFactoredTask {
    #[getter]
    fn name(&self) -> String {
        self.inner.name().to_string()
    }
    /// `(S_H, S_R, S_E)`.
    #[getter]
    fn sizes(&self) -> (usize, usize, usize) {
        self.inner.sizes()
    }
    #[getter]
    fn num_states(&self) -> usize {
        self.inner.num_states()
    }
    #[getter]
    fn num_actions(&self) -> (usize, usize) {
        (self.inner.human_actions(), self.inner.robot_actions())
    }
    #[getter]
    fn discount(&self) -> f64 {
        self.inner.discount()
    }
    #[getter]
    fn horizon(&self) -> Option<usize> {
        self.inner.horizon()
    }
    #[getter]
    fn robot_wait(&self) -> Option<usize> {
        self.inner.robot_wait()
    }
    #[getter]
    fn reward_range(&self) -> (f64, f64) {
        self.inner.reward_range()
    }
    fn join(&self, human_state: Any, robot_state: Any, env_state: Any) -> PyResult<u64> {
        let (h, r, e) = self.check(human_state, robot_state, env_state)?;
        Ok(self.inner.join(h, r, e))
    }
    fn split(&self, state: Any) -> PyResult<(usize, usize, usize)> {
        let state = args::state("state", state)?;
        if !self.inner.contains(state) {
            return err(CoreError::data(
                "state",
                format!("{state} is outside 0..{}", self.inner.num_states()),
            ));
        }
        Ok(self.inner.split(state))
    }
    fn is_terminal(&self, state: Any) -> PyResult<bool> {
        let (_, _, e) = self.split(state)?;
        Ok(self.inner.env_terminal(e))
    }
    fn near(&self, human_state: Any, robot_state: Any) -> PyResult<bool> {
        let (sh, sr, _) = self.inner.sizes();
        let h = check_index("human_state", human_state, sh)?;
        let r = check_index("robot_state", robot_state, sr)?;
        Ok(self.inner.near(h, r))
    }
    /// Every joint successor of `(s, a_H, a_R)`: arrays `(human, robot, env, prob,
    /// progress_reward)` (not merged).
    #[allow(clippy::type_complexity)]
    fn successors<'py>(
        &self,
        py: Python<'py>,
        human_state: Any<'_, 'py>,
        robot_state: Any<'_, 'py>,
        env_state: Any<'_, 'py>,
        human_action: Any<'_, 'py>,
        robot_action: Any<'_, 'py>,
    ) -> PyResult<(
        Bound<'py, PyArray1<u32>>,
        Bound<'py, PyArray1<u32>>,
        Bound<'py, PyArray1<u32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let (human_state, robot_state, env_state) =
            self.check(human_state, robot_state, env_state)?;
        let (human_action, robot_action) = self.check_actions(human_action, robot_action)?;
        let (mut h, mut r, mut e, mut p, mut rp) = (vec![], vec![], vec![], vec![], vec![]);
        self.inner.for_each_successor(
            human_state,
            robot_state,
            env_state,
            human_action,
            robot_action,
            |h2, r2, e2, pr, rw| {
                h.push(h2);
                r.push(r2);
                e.push(e2);
                p.push(pr);
                rp.push(rw);
            },
        );
        Ok((
            h.into_pyarray(py),
            r.into_pyarray(py),
            e.into_pyarray(py),
            p.into_pyarray(py),
            rp.into_pyarray(py),
        ))
    }
    /// The expected reward `R(s, a_H, a_R)`.
    fn reward(
        &self,
        human_state: Any,
        robot_state: Any,
        env_state: Any,
        human_action: Any,
        robot_action: Any,
    ) -> PyResult<f64> {
        let (human_state, robot_state, env_state) =
            self.check(human_state, robot_state, env_state)?;
        let (human_action, robot_action) = self.check_actions(human_action, robot_action)?;
        Ok(self.inner.expected_reward(
            human_state,
            robot_state,
            env_state,
            human_action,
            robot_action,
        ))
    }
    /// Sample a joint step with the uniform `u`: `(human, robot, env, reward, terminal)`.
    #[allow(clippy::too_many_arguments)]
    fn step(
        &self,
        human_state: Any,
        robot_state: Any,
        env_state: Any,
        human_action: Any,
        robot_action: Any,
        u: Any,
    ) -> PyResult<(u32, u32, u32, f64, bool)> {
        let (human_state, robot_state, env_state) =
            self.check(human_state, robot_state, env_state)?;
        let (human_action, robot_action) = self.check_actions(human_action, robot_action)?;
        let u = args::real("u", u, Kind::Data)?;
        if !(0.0..1.0).contains(&u) {
            return err(CoreError::data("u", format!("must lie in [0, 1), got {u}")));
        }
        let st = self.inner.step(
            human_state,
            robot_state,
            env_state,
            human_action,
            robot_action,
            u,
        );
        Ok((st.human, st.robot, st.env, st.reward, st.terminal))
    }
    /// Which progress states the initial progress can reach, `(S_E,)` booleans.
    fn reachable_progress(&self) -> Vec<bool> {
        self.inner.reachable_progress()
    }
    /// The progress levels, sinks first (lists of environment states).
    fn progress_levels(&self) -> Vec<Vec<usize>> {
        self.inner.progress_levels()
    }
    fn __repr__(&self) -> String {
        let (sh, sr, se) = self.inner.sizes();
        format!(
            "FactoredTask({:?}: {sh} human x {sr} robot x {se} progress = {} states)",
            self.inner.name(),
            self.inner.num_states()
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyFactoredTask>()?;
    m.add_function(wrap_pyfunction!(factored_task, m)?)?;
    Ok(())
}
