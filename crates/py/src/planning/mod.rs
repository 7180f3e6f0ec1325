//! Bindings of `adacorl_core::planning`: models, beliefs, value iteration, R-DESPOT and the
//! episode runner. Long calls release the GIL and poll for Ctrl-C. Every index, count,
//! seed and number is read by `args.rs` (adacorl errors naming the argument); ranges that
//! depend on a model are checked by the core (`check_state`, `check_action`, `check_obs`).

mod belief;
mod despot;
mod models;
mod solve;

use belief::{PyExactBelief, PyParticleBelief};
pub(crate) use despot::stats_dict;
pub use despot::PyDespot;
pub(crate) use models::pomdp;
pub use models::PyPomdp;
use models::{rock_sample, tabular_pomdp, tabular_pomdp_sparse, tag, tiger};
use solve::{
    mdp_bounds, py_value_iteration, value_iteration_table, PyMdpBounds, PyMdpSolution,
    PyTabulatedPolicy,
};

use crate::errors::core;
use adacorl_core::CoreError;
use pyo3::prelude::*;

/// Poll Python for a pending signal (Ctrl-C) from a thread without the GIL.
fn interrupted() -> bool {
    Python::with_gil(|py| py.check_signals().is_err())
}

fn err<T>(e: CoreError) -> PyResult<T> {
    core(Err(e))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPomdp>()?;
    m.add_class::<PyParticleBelief>()?;
    m.add_class::<PyExactBelief>()?;
    m.add_class::<PyDespot>()?;
    m.add_class::<PyMdpBounds>()?;
    m.add_class::<PyMdpSolution>()?;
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
