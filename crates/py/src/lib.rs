//! adacorl._core: thin PyO3 bindings over adacorl-core. Converts types, releases the GIL
//! around long calls and maps errors (see `errors.rs`); no logic lives here.

use pyo3::prelude::*;

mod amm;
mod args;
mod closed_loop;
mod errors;
mod export;
mod overcooked;
mod planning;
mod problems;
mod robot;
mod sim;
mod task;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    amm::register(m)?;
    planning::register(m)?;
    export::register(m)?;
    problems::register(m)?;
    task::register(m)?;
    robot::register(m)?;
    sim::register(m)?;
    closed_loop::register(m)?;
    overcooked::register(m)?;
    Ok(())
}
