//! Bindings of `adacorl_core::overcooked`: the kitchen game, batch steps and features for
//! behaviour cloning and the transition check, and the robot partner's POMDP. States cross
//! as flat int arrays (`GameState::to_flat`); argument names match `_core.pyi`.

use crate::args::{self, Kind};
use crate::errors::core;
use crate::planning::PyPomdp;
use crate::robot::human_amm;
use adacorl_core::overcooked::chef::{greedy_action, Paths};
use adacorl_core::overcooked::features::{features, num_features};
use adacorl_core::overcooked::{step, GameState, Layout, PartnerPomdp, Rules};
use adacorl_core::CoreError;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3,
    PyReadonlyArray4,
};
use pyo3::prelude::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::sync::Arc;

fn err<T>(e: CoreError) -> PyResult<T> {
    core(Err(e))
}

fn rules(auto_cook: bool) -> Rules {
    Rules {
        auto_cook,
        ..Rules::default()
    }
}

/// One kitchen under one set of rules.
#[pyclass(name = "OvercookedGame", module = "adacorl._core", frozen)]
pub struct PyOvercookedGame {
    layout: Layout,
    rules: Rules,
    paths: Paths,
}

impl PyOvercookedGame {
    fn state(&self, v: &[i64], name: &str) -> PyResult<GameState> {
        core(GameState::from_flat(&self.layout, &self.rules, v, name))
    }
    fn actions(name: &str, a0: i64, a1: i64) -> PyResult<[u8; 2]> {
        if !(0..6).contains(&a0) || !(0..6).contains(&a1) {
            return err(CoreError::data(
                name,
                format!("actions must lie in 0..6, got ({a0}, {a1})"),
            ));
        }
        Ok([a0 as u8, a1 as u8])
    }
}

#[pymethods]
impl PyOvercookedGame {
    #[new]
    #[pyo3(signature = (layout, auto_cook=false, grid=None))]
    fn new(layout: &str, auto_cook: bool, grid: Option<Vec<String>>) -> PyResult<Self> {
        let layout = parse_layout(layout, grid)?;
        let paths = Paths::new(&layout);
        Ok(PyOvercookedGame {
            layout,
            rules: rules(auto_cook),
            paths,
        })
    }
    #[getter]
    fn name(&self) -> String {
        self.layout.name.clone()
    }
    #[getter]
    fn auto_cook(&self) -> bool {
        self.rules.auto_cook
    }
    #[getter]
    fn cells(&self) -> Vec<(u8, u8)> {
        self.layout.cells.clone()
    }
    #[getter]
    fn pots(&self) -> Vec<(u8, u8)> {
        self.layout.pots.clone()
    }
    #[getter]
    fn counters(&self) -> Vec<(u8, u8)> {
        self.layout.counters.clone()
    }
    #[getter]
    fn shape(&self) -> (usize, usize) {
        (self.layout.width, self.layout.height)
    }
    #[getter]
    fn state_len(&self) -> usize {
        GameState::flat_len(&self.layout)
    }
    #[getter]
    fn num_features(&self) -> usize {
        num_features(&self.layout)
    }
    fn start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        GameState::start(&self.layout)
            .to_flat(&self.layout)
            .into_pyarray(py)
    }
    /// `(next state, points scored, events)`; events: potted, dish, soup picked, served (per chef).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        state: PyReadonlyArray1<'py, i64>,
        a0: i64,
        a1: i64,
    ) -> PyResult<(Bound<'py, PyArray1<i64>>, f64, [[bool; 2]; 4])> {
        let s = self.state(state.as_slice()?, "state")?;
        let (s2, ev) = step(
            &self.layout,
            &self.rules,
            &s,
            Self::actions("actions", a0, a1)?,
        );
        let events = [ev.potted, ev.dish_pickup, ev.soup_pickup, ev.delivered];
        Ok((s2.to_flat(&self.layout).into_pyarray(py), ev.reward, events))
    }
    /// Row-wise steps: `states (N, L)`, `actions (N, 2)` -> `(next (N, L), reward (N,))`.
    #[allow(clippy::type_complexity)]
    fn step_batch<'py>(
        &self,
        py: Python<'py>,
        states: PyReadonlyArray2<'py, i64>,
        actions: PyReadonlyArray2<'py, i64>,
    ) -> PyResult<(Bound<'py, PyArray2<i64>>, Bound<'py, PyArray1<f64>>)> {
        let (st, ac) = (states.as_array(), actions.as_array());
        let l = self.state_len();
        if st.ncols() != l || ac.ncols() != 2 || ac.nrows() != st.nrows() {
            return err(CoreError::data(
                "states",
                format!(
                    "expected (N, {l}) states and (N, 2) actions, got {:?} and {:?}",
                    st.shape(),
                    ac.shape()
                ),
            ));
        }
        let mut next = Vec::with_capacity(st.len());
        let mut rew = Vec::with_capacity(st.nrows());
        for (i, row) in st.rows().into_iter().enumerate() {
            let v: Vec<i64> = row.iter().copied().collect();
            let s = self.state(&v, &format!("states[{i}]"))?;
            let a = Self::actions(&format!("actions[{i}]"), ac[[i, 0]], ac[[i, 1]])?;
            let (s2, ev) = step(&self.layout, &self.rules, &s, a);
            next.extend(s2.to_flat(&self.layout));
            rew.push(ev.reward);
        }
        let n = st.nrows();
        let arr = numpy::ndarray::Array2::from_shape_vec((n, l), next)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
        Ok((arr.into_pyarray(py), rew.into_pyarray(py)))
    }
    /// Chef `player`'s features of each row of `states (N, L)`: float32 `(N, num_features)`.
    fn features_batch<'py>(
        &self,
        py: Python<'py>,
        states: PyReadonlyArray2<'py, i64>,
        player: usize,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        if player > 1 {
            return err(CoreError::config(
                "player",
                format!("expected 0 or 1, got {player}"),
            ));
        }
        let st = states.as_array();
        let (n, f) = (st.nrows(), self.num_features());
        let mut out = vec![0f32; n * f];
        for (i, row) in st.rows().into_iter().enumerate() {
            let v: Vec<i64> = row.iter().copied().collect();
            let s = self.state(&v, &format!("states[{i}]"))?;
            features(
                &self.layout,
                &self.paths,
                &self.rules,
                &s,
                player,
                &mut out[i * f..(i + 1) * f],
            );
        }
        let arr = numpy::ndarray::Array2::from_shape_vec((n, f), out)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
        Ok(arr.into_pyarray(py))
    }
    /// The greedy chef's action for `player` at `state`.
    fn greedy_action(&self, state: PyReadonlyArray1<'_, i64>, player: usize) -> PyResult<u8> {
        if player > 1 {
            return err(CoreError::config(
                "player",
                format!("expected 0 or 1, got {player}"),
            ));
        }
        let s = self.state(state.as_slice()?, "state")?;
        Ok(greedy_action(
            &self.layout,
            &self.paths,
            &self.rules,
            &s,
            player,
        ))
    }
    /// `n_steps` steps from the start with uniformly random joint actions (restarting every
    /// `horizon`), for the speed benchmark: returns the points scored.
    fn random_steps(
        &self,
        py: Python<'_>,
        n_steps: usize,
        horizon: usize,
        seed: u64,
    ) -> PyResult<f64> {
        if horizon == 0 {
            return err(CoreError::config(
                "horizon",
                "must be at least 1".to_string(),
            ));
        }
        let (l, r) = (&self.layout, &self.rules);
        Ok(py.allow_threads(|| {
            let mut rng = Pcg64::seed_from_u64(seed);
            let mut s = GameState::start(l);
            let mut total = 0.0;
            for t in 0..n_steps {
                if t % horizon == 0 {
                    s = GameState::start(l);
                }
                let (s2, ev) = step(l, r, &s, [rng.gen_range(0..6), rng.gen_range(0..6)]);
                total += ev.reward;
                s = s2;
            }
            total
        }))
    }
}

/// The robot partner's POMDP (a `Pomdp`, for R-DESPOT and the exact belief).
#[pyclass(name = "OvercookedPartner", module = "adacorl._core", extends = PyPomdp, frozen)]
pub struct PyOvercookedPartner {
    partner: Arc<PartnerPomdp>,
}

impl PyOvercookedPartner {
    fn kitchen(&self, state: &PyReadonlyArray1<'_, i64>) -> PyResult<GameState> {
        let p = &self.partner;
        core(GameState::from_flat(
            &p.layout,
            &p.rules,
            state.as_slice()?,
            "state",
        ))
    }
}

/// A named layout, or `grid` parsed under that name.
fn parse_layout(layout: &str, grid: Option<Vec<String>>) -> PyResult<Layout> {
    match grid {
        Some(g) => core(Layout::from_grid(
            layout,
            &g.iter().map(|s| s.as_str()).collect::<Vec<_>>(),
        )),
        None => core(Layout::named(layout)),
    }
}

#[pymethods]
impl PyOvercookedPartner {
    #[new]
    #[pyo3(signature = (layout, b_x, T_x, pi, position, discount, shaping, auto_cook=false, grid=None))]
    #[allow(clippy::too_many_arguments, non_snake_case)]
    fn new(
        layout: &str,
        b_x: PyReadonlyArray1<'_, f64>,
        T_x: PyReadonlyArray4<'_, f64>,
        pi: PyReadonlyArray3<'_, f64>,
        position: &Bound<'_, PyAny>,
        discount: &Bound<'_, PyAny>,
        shaping: &Bound<'_, PyAny>,
        auto_cook: bool,
        grid: Option<Vec<String>>,
    ) -> PyResult<PyClassInitializer<Self>> {
        let layout = parse_layout(layout, grid)?;
        let human = human_amm(&b_x, &T_x, &pi)?;
        let position = args::size("position", position, Kind::Config)?;
        let discount = args::real("discount", discount, Kind::Config)?;
        let shaping = args::real("shaping", shaping, Kind::Config)?;
        let p = Arc::new(core(PartnerPomdp::new(
            layout,
            rules(auto_cook),
            human,
            position,
            discount,
            shaping,
        ))?);
        let inner: Arc<dyn adacorl_core::planning::Pomdp> = p.clone();
        Ok(PyClassInitializer::from(PyPomdp { inner })
            .add_subclass(PyOvercookedPartner { partner: p }))
    }
    /// The observed part (the planner's observation) of a kitchen state.
    fn observe(&self, state: PyReadonlyArray1<'_, i64>) -> PyResult<u64> {
        let (p, s) = (&self.partner, self.kitchen(&state)?);
        Ok(p.observe(&s))
    }
    /// The subtask belief after the human took `human_action` in `state` (the AMM filter).
    fn filter<'py>(
        &self,
        py: Python<'py>,
        probs: Vec<f64>,
        state: PyReadonlyArray1<'py, i64>,
        human_action: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (p, s) = (&self.partner, self.kitchen(&state)?);
        Ok(core(p.filter(&probs, &s, human_action))?.into_pyarray(py))
    }
    #[getter]
    fn position(&self) -> usize {
        self.partner.robot
    }
    #[getter]
    fn num_latent(&self) -> usize {
        self.partner.num_latent()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyOvercookedGame>()?;
    m.add_class::<PyOvercookedPartner>()?;
    Ok(())
}
