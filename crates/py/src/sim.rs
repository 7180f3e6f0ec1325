//! Bindings of `adacorl_core::sim`: simulated humans, human traces, and the closed loop
//! (teammates, policies, `Loop`: in `loop_.rs`). Argument names match `python/adacorl/sim/`
//! and `_core.pyi`.

use crate::args::{self, Kind};
use crate::errors::core;
use crate::robot::{human_amm, observed_map};
use crate::task::PyFactoredTask;
use adacorl_core::robot::{HumanAmm, ObservedMap};
use adacorl_core::sim::{self, AmmHuman, Effect, IntentHuman, IntentSpec, SimHuman, Talk};
use adacorl_core::CoreError;
use numpy::{
    IntoPyArray, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3, PyReadonlyArray4,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use std::sync::Arc;

fn err<T>(e: CoreError) -> PyResult<T> {
    core(Err(e))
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
    pub(crate) fn make(&self) -> Box<dyn SimHuman> {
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

pub(crate) fn human_map(
    task: &adacorl_core::task::FactoredTask,
    states: Option<usize>,
    g: Option<PyReadonlyArray3<'_, u32>>,
) -> PyResult<ObservedMap> {
    match g {
        Some(g) => observed_map(&g, task, states.unwrap_or(usize::MAX)),
        None => {
            let (sh, _, _) = task.sizes();
            if let Some(n) = states.filter(|&n| n != sh) {
                return err(CoreError::model(
                    "human",
                    format!(
                        "the simulated human observes {n} states, the task's human factor has \
                         {sh}; give g"
                    ),
                ));
            }
            Ok(ObservedMap::identity(sh))
        }
    }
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
    let g = human_map(&task.inner, Some(h.num_states()), g)?;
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

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySimHuman>()?;
    m.add_function(wrap_pyfunction!(amm_human, m)?)?;
    m.add_function(wrap_pyfunction!(intent_human, m)?)?;
    m.add_function(wrap_pyfunction!(human_traces, m)?)?;
    Ok(())
}
