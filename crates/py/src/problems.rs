//! Bindings of the reference problems added beside Tiger, RockSample and Tag: LaserTag.

use crate::args::{self, Kind};
use crate::errors::core;
use crate::planning::PyPomdp;
use adacorl_core::planning::problems::laser_tag::DEFAULT_MAP;
use adacorl_core::planning::problems::LaserTag;
use adacorl_core::CoreError;
use pyo3::prelude::*;
use std::sync::Arc;

/// LaserTag on `map` (rows `y = 0` first, `#` an obstacle; default: the reference's map of
/// root seed 0) with `discount`.
#[pyfunction]
#[pyo3(signature = (map=None, discount=None))]
fn laser_tag(map: Option<Vec<String>>, discount: Option<&Bound<'_, PyAny>>) -> PyResult<PyPomdp> {
    let mut m = match map {
        None => LaserTag::default(),
        Some(rows) => {
            let rows: Vec<&str> = rows.iter().map(|s| s.as_str()).collect();
            core(LaserTag::from_map(&rows))?
        }
    };
    if let Some(d) = args::opt_real("discount", discount, Kind::Model)? {
        if !(d > 0.0 && d <= 1.0) {
            return core(Err(CoreError::model(
                "discount",
                format!("must lie in (0, 1], got {d}"),
            )));
        }
        m.discount = d;
    }
    Ok(PyPomdp { inner: Arc::new(m) })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(laser_tag, m)?)?;
    m.add("LASER_TAG_MAP", DEFAULT_MAP.to_vec())?;
    Ok(())
}
