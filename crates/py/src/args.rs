//! Scalar and list arguments read from Python objects, with adacorl errors.
//!
//! PyO3's own extraction answers a negative or huge int with `OverflowError`, a float or a
//! string with a bare `TypeError`, and takes `True` for 1. Every binding that takes an
//! index, a count, a seed or a number from the user reads it here instead: the error is the
//! adacorl class of `kind` (a `ValueError`) and names the argument and the bad value.
//! Accepted: Python ints and numpy integer scalars for integers (never bools, floats,
//! strings or arrays); Python ints and floats and numpy integer or floating scalars for
//! numbers (never bools or strings). Range checks that depend on a model live in the core.

use crate::errors::PyCoreError;
use adacorl_core::CoreError;
use pyo3::prelude::*;
use pyo3::sync::GILOnceCell;
use pyo3::types::{PyBool, PyFloat, PyInt, PyString};

/// Which adacorl class an argument's error is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `InvalidModelError`: a model's size or parameter.
    Model,
    /// `InvalidDataError`: a state, action, observation or particle.
    Data,
    /// `InvalidConfigError`: a solver option, a count, a seed.
    Config,
}

/// The error of argument `name`, as the adacorl class of `kind`.
pub fn error(kind: Kind, name: &str, message: String) -> PyErr {
    let e = match kind {
        Kind::Model => CoreError::model(name, message),
        Kind::Data => CoreError::data(name, message),
        Kind::Config => CoreError::config(name, message),
    };
    PyCoreError(e).into()
}

/// `repr(obj)` (cut to 80 characters) and its type, for messages.
pub fn show(obj: &Bound<'_, PyAny>) -> String {
    let repr = obj
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "<unprintable>".into());
    let repr = if repr.chars().count() > 80 {
        format!("{}...", repr.chars().take(77).collect::<String>())
    } else {
        repr
    };
    let ty = obj
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into());
    format!("{repr} ({ty})")
}

/// `numpy.integer`, `numpy.floating` and `numpy.bool_`, looked up once (None without numpy).
static NUMPY: GILOnceCell<Option<[PyObject; 3]>> = GILOnceCell::new();

fn numpy_types(py: Python<'_>) -> Option<&[PyObject; 3]> {
    NUMPY
        .get_or_init(py, || {
            let np = py.import("numpy").ok()?;
            let get = |n: &str| np.getattr(n).ok().map(|t| t.unbind());
            Some([get("integer")?, get("floating")?, get("bool_")?])
        })
        .as_ref()
}

fn is_numpy(obj: &Bound<'_, PyAny>, which: usize) -> bool {
    numpy_types(obj.py())
        .and_then(|t| obj.is_instance(t[which].bind(obj.py())).ok())
        .unwrap_or(false)
}

fn is_bool(obj: &Bound<'_, PyAny>) -> bool {
    obj.is_instance_of::<PyBool>() || is_numpy(obj, 2)
}

/// `obj` as a Python int: ints and numpy integer scalars, nothing else.
fn as_int<'py>(name: &str, obj: &Bound<'py, PyAny>, kind: Kind) -> PyResult<Bound<'py, PyAny>> {
    if is_bool(obj) {
        return Err(error(
            kind,
            name,
            format!("expected an integer, got the boolean {}", show(obj)),
        ));
    }
    if obj.is_instance_of::<PyInt>() {
        return Ok(obj.clone());
    }
    if is_numpy(obj, 0) {
        return obj.call_method0("__index__");
    }
    Err(error(
        kind,
        name,
        format!("expected an integer, got {}", show(obj)),
    ))
}

/// A non-negative integer that fits 64 bits (an index, a count, a seed).
pub fn index(name: &str, obj: &Bound<'_, PyAny>, kind: Kind) -> PyResult<u64> {
    let int = as_int(name, obj, kind)?;
    if let Ok(v) = int.extract::<u64>() {
        return Ok(v);
    }
    let negative = int.lt(0i64).unwrap_or(false);
    Err(error(
        kind,
        name,
        if negative {
            format!("must be >= 0, got {}", show(obj))
        } else {
            format!("{} is too large (at most {})", show(obj), u64::MAX)
        },
    ))
}

/// A non-negative integer that fits `usize`.
pub fn size(name: &str, obj: &Bound<'_, PyAny>, kind: Kind) -> PyResult<usize> {
    let v = index(name, obj, kind)?;
    usize::try_from(v).map_err(|_| {
        error(
            kind,
            name,
            format!("{v} is too large (at most {})", usize::MAX),
        )
    })
}

/// An action index (`usize`); its range is checked against the model by the core.
pub fn action(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<usize> {
    size(name, obj, Kind::Data)
}

/// A state or observation index (`u64`).
pub fn state(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<u64> {
    index(name, obj, Kind::Data)
}

/// A seed: any integer in `0..2^64`.
pub fn seed(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<u64> {
    index(name, obj, Kind::Config)
}

/// An optional [`size`].
pub fn opt_size(name: &str, obj: Option<&Bound<'_, PyAny>>, kind: Kind) -> PyResult<Option<usize>> {
    obj.filter(|o| !o.is_none())
        .map(|o| size(name, o, kind))
        .transpose()
}

/// An optional [`index`].
pub fn opt_index(name: &str, obj: Option<&Bound<'_, PyAny>>, kind: Kind) -> PyResult<Option<u64>> {
    obj.filter(|o| !o.is_none())
        .map(|o| index(name, o, kind))
        .transpose()
}

/// A real number (NaN and infinities pass: the caller checks the range it needs).
pub fn real(name: &str, obj: &Bound<'_, PyAny>, kind: Kind) -> PyResult<f64> {
    if is_bool(obj) {
        return Err(error(
            kind,
            name,
            format!("expected a number, got the boolean {}", show(obj)),
        ));
    }
    let numeric = obj.is_instance_of::<PyFloat>()
        || obj.is_instance_of::<PyInt>()
        || is_numpy(obj, 0)
        || is_numpy(obj, 1);
    if !numeric {
        return Err(error(
            kind,
            name,
            format!("expected a number, got {}", show(obj)),
        ));
    }
    obj.extract::<f64>().map_err(|_| {
        error(
            kind,
            name,
            format!("{} is not representable as a float", show(obj)),
        )
    })
}

/// An optional [`real`].
pub fn opt_real(name: &str, obj: Option<&Bound<'_, PyAny>>, kind: Kind) -> PyResult<Option<f64>> {
    obj.filter(|o| !o.is_none())
        .map(|o| real(name, o, kind))
        .transpose()
}

/// The items of a list, tuple or 1-D array (never a string or a mapping).
fn items<'py>(name: &str, obj: &Bound<'py, PyAny>, kind: Kind) -> PyResult<Vec<Bound<'py, PyAny>>> {
    let not_seq = obj.is_instance_of::<PyString>()
        || obj.hasattr("keys").unwrap_or(false)
        || obj
            .getattr("ndim")
            .is_ok_and(|d| d.extract::<usize>().ok() != Some(1));
    let it = if not_seq { None } else { obj.try_iter().ok() };
    let Some(it) = it else {
        return Err(error(
            kind,
            name,
            format!("expected a 1-D sequence, got {}", show(obj)),
        ));
    };
    it.collect()
}

/// A 1-D sequence read entry by entry with `read`; an entry's error names it (`name[i]`).
fn list_of<T>(
    name: &str,
    obj: &Bound<'_, PyAny>,
    kind: Kind,
    read: impl Fn(&str, &Bound<'_, PyAny>, Kind) -> PyResult<T>,
) -> PyResult<Vec<T>> {
    items(name, obj, kind)?
        .iter()
        .enumerate()
        .map(|(i, x)| read(&format!("{name}[{i}]"), x, kind))
        .collect()
}

/// A 1-D sequence of [`index`]es.
pub fn index_list(name: &str, obj: &Bound<'_, PyAny>, kind: Kind) -> PyResult<Vec<u64>> {
    list_of(name, obj, kind, index)
}

/// A 1-D sequence of [`real`]s.
pub fn real_list(name: &str, obj: &Bound<'_, PyAny>, kind: Kind) -> PyResult<Vec<f64>> {
    list_of(name, obj, kind, real)
}

/// A 1-D sequence of booleans (Python or numpy); an entry's error names it (`name[i]`).
pub fn flag_list(name: &str, obj: &Bound<'_, PyAny>, kind: Kind) -> PyResult<Vec<bool>> {
    list_of(name, obj, kind, |name, x, kind| {
        if !is_bool(x) {
            return Err(error(
                kind,
                name,
                format!("expected a boolean, got {}", show(x)),
            ));
        }
        x.is_truthy()
    })
}

/// A tuple of exactly `n` items.
pub fn tuple<'py>(
    name: &str,
    obj: &Bound<'py, PyAny>,
    n: usize,
    kind: Kind,
) -> PyResult<Vec<Bound<'py, PyAny>>> {
    let v = items(name, obj, kind)?;
    if v.len() != n {
        return Err(error(
            kind,
            name,
            format!("expected {n} items, got {}", show(obj)),
        ));
    }
    Ok(v)
}
