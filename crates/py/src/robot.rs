//! Bindings of `adacorl_core::robot`: the robot POMDP compiled from a task and an AMM.
//! Argument names match `python/adacorl/robot/compile.py` and `_core.pyi`.

use crate::args::{self, Kind};
use crate::errors::core;
use crate::planning::PyPomdp;
use crate::task::PyFactoredTask;
use adacorl_core::planning::Pomdp;
use adacorl_core::robot::{HumanAmm, ObservedMap, Responses, RobotPomdp};
use adacorl_core::CoreError;
use numpy::{PyReadonlyArray1, PyReadonlyArray3, PyReadonlyArray4, PyUntypedArrayMethods};
use pyo3::prelude::*;
use std::sync::Arc;

fn err<T>(e: CoreError) -> PyResult<T> {
    core(Err(e))
}

/// The robot's POMDP (a `Pomdp`, usable by every planner and belief).
#[pyclass(name = "RobotPomdp", module = "adacorl._core", extends = PyPomdp, frozen, subclass)]
pub struct PyRobotPomdp {
    pub robot: Arc<RobotPomdp>,
}

/// An AMM with full-shape tables: `b_x (K,)`, `T_x (K, S, A, K)`, `pi (K, S, A)`.
pub fn human_amm(
    b_x: &PyReadonlyArray1<'_, f64>,
    t_x: &PyReadonlyArray4<'_, f64>,
    pi: &PyReadonlyArray3<'_, f64>,
) -> PyResult<HumanAmm> {
    let ps = pi.shape();
    let (k, s, a) = (ps[0], ps[1], ps[2]);
    if t_x.shape() != [k, s, a, k] {
        return err(CoreError::model(
            "T_x",
            format!(
                "shape {:?} does not fit pi's (K, S, A) = {:?}: want (K, S, A, K)",
                t_x.shape(),
                ps
            ),
        ));
    }
    if b_x.shape() != [k] {
        return err(CoreError::model(
            "b_x",
            format!("shape {:?}, want ({k},)", b_x.shape()),
        ));
    }
    core(HumanAmm::new(
        (k, s, a),
        b_x.as_array().to_vec(),
        t_x.as_array().iter().copied().collect(),
        pi.as_array().iter().copied().collect(),
    ))
}

/// `g` as a `(S_E | 1, S_H, A_R | 1)` table checked against the task and `num_observed`.
pub fn observed_map(
    g: &PyReadonlyArray3<'_, u32>,
    task: &adacorl_core::task::FactoredTask,
    num_observed: usize,
) -> PyResult<ObservedMap> {
    let (sh, _, se) = task.sizes();
    let sh_ = g.shape();
    core(ObservedMap::new(
        g.as_array().iter().copied().collect(),
        [sh_[0], sh_[1], sh_[2]],
        (se, sh, task.robot_actions()),
        num_observed,
    ))
}

#[pymethods]
impl PyRobotPomdp {
    /// Compile the robot POMDP of `task` with the AMM `(b_x, T_x, pi)` (full shapes) and
    /// the optional `g` table.
    #[new]
    #[pyo3(signature = (task, b_x, t_x, pi, g=None, responses=None))]
    fn new(
        task: &PyFactoredTask,
        b_x: PyReadonlyArray1<'_, f64>,
        t_x: PyReadonlyArray4<'_, f64>,
        pi: PyReadonlyArray3<'_, f64>,
        g: Option<PyReadonlyArray3<'_, u32>>,
        responses: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyClassInitializer<Self>> {
        let responses = responses
            .filter(|r| !r.is_none())
            .map(|r| {
                let t = args::tuple("responses", r, 4, Kind::Model)?;
                Ok::<_, PyErr>((
                    args::flag_list("responses.asks", &t[0], Kind::Model)?,
                    args::real("responses.p_r", &t[1], Kind::Model)?,
                    args::real("responses.p_t", &t[2], Kind::Model)?,
                    args::real("responses.p_a", &t[3], Kind::Model)?,
                ))
            })
            .transpose()?;
        let human = human_amm(&b_x, &t_x, &pi)?;
        let g = g
            .map(|g| observed_map(&g, &task.inner, human.num_states()))
            .transpose()?;
        let mut model = core(RobotPomdp::new(task.inner.clone(), Arc::new(human), g))?;
        if let Some((asks, p_r, p_t, p_a)) = responses {
            model = core(model.with_responses(Responses {
                asks,
                p_r,
                p_t,
                p_a,
            }))?;
        }
        let robot = Arc::new(model);
        let inner: Arc<dyn Pomdp> = robot.clone();
        Ok(PyClassInitializer::from(PyPomdp { inner }).add_subclass(PyRobotPomdp { robot }))
    }

    #[getter]
    fn factored_task(&self) -> PyFactoredTask {
        PyFactoredTask {
            inner: self.robot.task().clone(),
        }
    }
    #[getter]
    fn num_latent(&self) -> usize {
        self.robot.num_latent()
    }
    /// Whether observations carry the human's communication (`observed * (K + 1) + said`).
    #[getter]
    fn hears(&self) -> bool {
        self.robot.responses().is_some()
    }
    /// The observation of task state `observed` after the human said `said` (None: nothing).
    #[pyo3(signature = (observed, said=None))]
    fn observation(
        &self,
        observed: &Bound<'_, PyAny>,
        said: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<u64> {
        let observed = args::state("observed", observed)?;
        let said = args::opt_size("said", said, Kind::Data)?;
        let n = self.robot.task().num_states() as u64;
        if observed >= n {
            return err(CoreError::data(
                "observed",
                format!("task state {observed} is outside 0..{n}"),
            ));
        }
        if let Some(x) = said {
            if x >= self.robot.num_latent() {
                return err(CoreError::data(
                    "said",
                    format!("intent {x} is outside 0..{}", self.robot.num_latent()),
                ));
            }
        }
        Ok(self.robot.observe(observed, said.map_or(0, |x| x + 1)))
    }
    /// `s_A = g(s, a_R)` for the human state `h`, progress `e` and robot action `a_R`.
    fn observed_human(
        &self,
        human_state: &Bound<'_, PyAny>,
        env_state: &Bound<'_, PyAny>,
        robot_action: &Bound<'_, PyAny>,
    ) -> PyResult<usize> {
        let human_state = args::size("human_state", human_state, Kind::Data)?;
        let env_state = args::size("env_state", env_state, Kind::Data)?;
        let robot_action = args::size("robot_action", robot_action, Kind::Data)?;
        let (sh, _, se) = self.robot.task().sizes();
        for (name, v, n) in [
            ("human_state", human_state, sh),
            ("env_state", env_state, se),
            (
                "robot_action",
                robot_action,
                self.robot.task().robot_actions(),
            ),
        ] {
            if v >= n {
                return err(CoreError::data(name, format!("{v} is outside 0..{n}")));
            }
        }
        Ok(self
            .robot
            .observed_human(human_state, env_state, robot_action))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRobotPomdp>()?;
    Ok(())
}
