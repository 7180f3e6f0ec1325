//! Bindings of `adacorl_core::planning::export`: `Pomdp.to_pomdp()` / `.to_pomdpx()` (the
//! text, or written atomically to a path by `adacorl._io.atomic_write_text`) and the flat
//! tables the writers hold, for the readers' round-trip checks.

use crate::args::{self, Kind};
use crate::errors::core;
use crate::planning::PyPomdp;
use adacorl_core::planning::export::{self, Format};
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The default size limit of a written model: 256 MB.
pub const DEFAULT_MAX_BYTES: u64 = 256_000_000;

fn limit(max_bytes: Option<&Bound<'_, PyAny>>) -> PyResult<Option<u64>> {
    match max_bytes {
        None => Ok(Some(DEFAULT_MAX_BYTES)),
        Some(obj) if obj.is_none() => Ok(None),
        Some(obj) => Ok(Some(args::index("max_bytes", obj, Kind::Config)?)),
    }
}

fn text_or_file(
    py: Python<'_>,
    model: &PyPomdp,
    format: Format,
    path: Option<&Bound<'_, PyAny>>,
    max_bytes: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyObject> {
    let max_bytes = limit(max_bytes)?;
    let inner = model.inner.clone();
    let bytes = core(py.allow_threads(|| export::export(inner.as_ref(), format, max_bytes)))?;
    // The writers emit ASCII only.
    let text = String::from_utf8(bytes).expect("the writers emit ASCII");
    match path {
        Some(p) if !p.is_none() => {
            let io = py.import("adacorl._io")?;
            Ok(io.getattr("atomic_write_text")?.call1((p, text))?.unbind())
        }
        _ => Ok(text.into_pyobject(py)?.into_any().unbind()),
    }
}

#[pymethods]
impl PyPomdp {
    /// The model in Cassandra's `.pomdp` format: the text, or (with `path`) written
    /// atomically there and the path returned. Refused before anything is written when the
    /// file would pass `max_bytes` (256 MB by default; None: no limit).
    #[pyo3(signature = (path=None, *, max_bytes=None))]
    fn to_pomdp(
        &self,
        py: Python<'_>,
        path: Option<&Bound<'_, PyAny>>,
        max_bytes: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyObject> {
        text_or_file(py, self, Format::Pomdp, path, max_bytes)
    }
    /// The model in APPL's POMDPX format (flat), as [`to_pomdp`].
    #[pyo3(signature = (path=None, *, max_bytes=None))]
    fn to_pomdpx(
        &self,
        py: Python<'_>,
        path: Option<&Bound<'_, PyAny>>,
        max_bytes: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyObject> {
        text_or_file(py, self, Format::Pomdpx, path, max_bytes)
    }
    /// The exported tables: `T` and `O` as CSR triplets `(indptr, indices, data)` of shapes
    /// `(S * A, S)` and `(A * S, O)`, `R` flat `(S * A,)`, `b0`, `discount`, sizes.
    #[pyo3(signature = (*, max_bytes=None))]
    fn export_tables<'py>(
        &self,
        py: Python<'py>,
        max_bytes: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let max_bytes = limit(max_bytes)?;
        let inner = self.inner.clone();
        let t =
            core(py.allow_threads(|| export::tables(inner.as_ref(), Format::Pomdp, max_bytes)))?;
        let d = PyDict::new(py);
        d.set_item("num_states", t.num_states)?;
        d.set_item("num_actions", t.num_actions)?;
        d.set_item("num_obs", t.num_obs)?;
        d.set_item("T", csr(py, &t.trans))?;
        d.set_item("O", csr(py, &t.obs))?;
        d.set_item("R", t.reward.into_pyarray(py))?;
        d.set_item("b0", t.b0.into_pyarray(py))?;
        d.set_item("discount", t.discount)?;
        Ok(d)
    }
}

#[allow(clippy::type_complexity)]
fn csr<'py>(
    py: Python<'py>,
    rows: &[Vec<(u64, f64)>],
) -> (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<f64>>,
) {
    let mut indptr = Vec::with_capacity(rows.len() + 1);
    indptr.push(0i64);
    let (mut idx, mut val) = (Vec::new(), Vec::new());
    for row in rows {
        for &(i, p) in row {
            idx.push(i as i64);
            val.push(p);
        }
        indptr.push(idx.len() as i64);
    }
    (
        indptr.into_pyarray(py),
        idx.into_pyarray(py),
        val.into_pyarray(py),
    )
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("EXPORT_MAX_BYTES", DEFAULT_MAX_BYTES)?;
    Ok(())
}
