//! Bindings of the AMM kernels (`adacorl_core::amm`): numpy in, numpy out, GIL released.
//! Argument names match `python/adacorl/amm/inference.py` and `_core.pyi`.
#![allow(non_snake_case)]

use adacorl_core::amm::{self, LogParams, ModelParams, Traces};
use adacorl_core::CoreError;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArray4, PyArrayMethods, PyReadonlyArray1,
    PyReadonlyArray2, PyReadonlyArray3, PyReadonlyArray4, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::args::{self, Kind};
use crate::errors::PyCoreError;

type Idx<'py> = PyReadonlyArray1<'py, i64>;

fn slice<'a, T: numpy::Element, D: numpy::ndarray::Dimension>(
    name: &str,
    arr: &'a numpy::PyReadonlyArray<'_, T, D>,
) -> PyResult<&'a [T]> {
    arr.as_slice().map_err(|_| {
        PyCoreError(CoreError::data(
            name,
            "must be a C-contiguous array (use numpy.ascontiguousarray)",
        ))
        .into()
    })
}

fn shape<const N: usize>(dims: &[usize]) -> [usize; N] {
    let mut out = [0; N];
    out.copy_from_slice(&dims[..N]);
    out
}

/// Borrowed views of the trace arrays and log-parameters shared by the inference bindings.
struct Inputs<'a> {
    traces: Traces<'a>,
    params: LogParams<'a>,
}

#[allow(clippy::too_many_arguments)]
fn inputs<'a>(
    s: &'a Idx<'_>,
    a: &'a Idx<'_>,
    offsets: &'a Idx<'_>,
    x: &'a Option<Idx<'_>>,
    c: &'a Option<Idx<'_>>,
    p_c: Option<f64>,
    log_b_x: &'a PyReadonlyArray1<'_, f64>,
    log_T_x: &'a PyReadonlyArray4<'_, f64>,
    log_pi: &'a PyReadonlyArray3<'_, f64>,
) -> PyResult<Inputs<'a>> {
    Ok(Inputs {
        traces: Traces {
            s: slice("s", s)?,
            a: slice("a", a)?,
            offsets: slice("offsets", offsets)?,
            x: x.as_ref().map(|v| slice("x", v)).transpose()?,
            c: c.as_ref().map(|v| slice("c", v)).transpose()?,
            p_c: p_c.unwrap_or(f64::NAN),
        },
        params: LogParams {
            log_b_x: slice("log_b_x", log_b_x)?,
            log_t_x: slice("log_T_x", log_T_x)?,
            t_x_shape: shape(log_T_x.shape()),
            log_pi: slice("log_pi", log_pi)?,
            pi_shape: shape(log_pi.shape()),
        },
    })
}

type FbOut<'py> = (
    Bound<'py, PyArray1<f64>>,
    Option<Bound<'py, PyArray2<f64>>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray4<f64>>,
    Bound<'py, PyArray3<f64>>,
);

/// Forward-backward over all traces: `(log_normalizer (I,), gamma (T, K) | None,
/// u_b_x (K,), u_T_x (shape of log_T_x), u_pi (K, S, A))`.
#[pyfunction]
#[pyo3(signature = (s, a, offsets, x, c, p_c, log_b_x, log_T_x, log_pi, return_gamma = true))]
#[allow(clippy::too_many_arguments)]
fn amm_forward_backward<'py>(
    py: Python<'py>,
    s: Idx<'py>,
    a: Idx<'py>,
    offsets: Idx<'py>,
    x: Option<Idx<'py>>,
    c: Option<Idx<'py>>,
    p_c: Option<f64>,
    log_b_x: PyReadonlyArray1<'py, f64>,
    log_T_x: PyReadonlyArray4<'py, f64>,
    log_pi: PyReadonlyArray3<'py, f64>,
    return_gamma: bool,
) -> PyResult<FbOut<'py>> {
    let inp = inputs(&s, &a, &offsets, &x, &c, p_c, &log_b_x, &log_T_x, &log_pi)?;
    let t_shape = inp.params.t_x_shape;
    let pi_shape = inp.params.pi_shape;
    let res = py
        .allow_threads(|| amm::forward_backward(&inp.traces, &inp.params, return_gamma))
        .map_err(PyCoreError)?;
    let k = pi_shape[0];
    let gamma = match res.gamma {
        Some(g) => {
            let n = g.len() / k;
            Some(g.into_pyarray(py).reshape([n, k])?)
        }
        None => None,
    };
    Ok((
        res.log_normalizer.into_pyarray(py),
        gamma,
        res.counts.b_x.into_pyarray(py),
        res.counts.t_x.into_pyarray(py).reshape(t_shape)?,
        res.counts.pi.into_pyarray(py).reshape(pi_shape)?,
    ))
}

/// Check the log-parameters alone (shapes, values), the one check of these tables: for
/// Python code that reads them without calling a kernel (the numpy forward filter).
#[pyfunction]
#[pyo3(signature = (log_b_x, log_T_x, log_pi))]
fn amm_check_params(
    log_b_x: PyReadonlyArray1<'_, f64>,
    log_T_x: PyReadonlyArray4<'_, f64>,
    log_pi: PyReadonlyArray3<'_, f64>,
) -> PyResult<()> {
    let params = LogParams {
        log_b_x: slice("log_b_x", &log_b_x)?,
        log_t_x: slice("log_T_x", &log_T_x)?,
        t_x_shape: shape(log_T_x.shape()),
        log_pi: slice("log_pi", &log_pi)?,
        pi_shape: shape(log_pi.shape()),
    };
    params.check().map_err(PyCoreError)?;
    Ok(())
}

type ViterbiOut<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>);

/// Viterbi MAP paths: `(path (T,), log_prob (I,))`; `-1` marks a trace with no path.
#[pyfunction]
#[pyo3(signature = (s, a, offsets, x, c, p_c, log_b_x, log_T_x, log_pi))]
#[allow(clippy::too_many_arguments)]
fn amm_viterbi<'py>(
    py: Python<'py>,
    s: Idx<'py>,
    a: Idx<'py>,
    offsets: Idx<'py>,
    x: Option<Idx<'py>>,
    c: Option<Idx<'py>>,
    p_c: Option<f64>,
    log_b_x: PyReadonlyArray1<'py, f64>,
    log_T_x: PyReadonlyArray4<'py, f64>,
    log_pi: PyReadonlyArray3<'py, f64>,
) -> PyResult<ViterbiOut<'py>> {
    let inp = inputs(&s, &a, &offsets, &x, &c, p_c, &log_b_x, &log_T_x, &log_pi)?;
    let res = py
        .allow_threads(|| amm::viterbi(&inp.traces, &inp.params))
        .map_err(PyCoreError)?;
    Ok((res.path.into_pyarray(py), res.log_prob.into_pyarray(py)))
}

/// One FFBS posterior sample of every latent path, `(T,)`; same seed, same sample.
#[pyfunction]
#[pyo3(signature = (s, a, offsets, x, c, p_c, log_b_x, log_T_x, log_pi, seed))]
#[allow(clippy::too_many_arguments)]
fn amm_ffbs<'py>(
    py: Python<'py>,
    s: Idx<'py>,
    a: Idx<'py>,
    offsets: Idx<'py>,
    x: Option<Idx<'py>>,
    c: Option<Idx<'py>>,
    p_c: Option<f64>,
    log_b_x: PyReadonlyArray1<'py, f64>,
    log_T_x: PyReadonlyArray4<'py, f64>,
    log_pi: PyReadonlyArray3<'py, f64>,
    seed: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let seed = args::seed("seed", seed)?;
    let inp = inputs(&s, &a, &offsets, &x, &c, p_c, &log_b_x, &log_T_x, &log_pi)?;
    let res = py
        .allow_threads(|| amm::ffbs(&inp.traces, &inp.params, seed))
        .map_err(PyCoreError)?;
    Ok(res.into_pyarray(py))
}

type SampleOut<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
);

/// Sample `n_traces` traces of `length` steps: flat `(s, a, x)`, each `(n_traces * length,)`.
#[pyfunction]
#[pyo3(signature = (b_x, T_x, T_s, pi, b_s, n_traces, length, seed))]
#[allow(clippy::too_many_arguments)]
fn amm_sample<'py>(
    py: Python<'py>,
    b_x: PyReadonlyArray1<'py, f64>,
    T_x: PyReadonlyArray4<'py, f64>,
    T_s: PyReadonlyArray3<'py, f64>,
    pi: PyReadonlyArray3<'py, f64>,
    b_s: PyReadonlyArray1<'py, f64>,
    n_traces: &Bound<'py, PyAny>,
    length: &Bound<'py, PyAny>,
    seed: &Bound<'py, PyAny>,
) -> PyResult<SampleOut<'py>> {
    let n_traces = args::size("n_traces", n_traces, Kind::Config)?;
    let length = args::size("length", length, Kind::Config)?;
    let seed = args::seed("seed", seed)?;
    let p = ModelParams {
        b_x: slice("b_x", &b_x)?,
        t_x: slice("T_x", &T_x)?,
        t_x_shape: shape(T_x.shape()),
        t_s: slice("T_s", &T_s)?,
        pi: slice("pi", &pi)?,
        pi_shape: shape(pi.shape()),
        b_s: slice("b_s", &b_s)?,
    };
    let ts_shape: [usize; 3] = shape(T_s.shape());
    if ts_shape != [p.pi_shape[1], p.pi_shape[2], p.pi_shape[1]] {
        return Err(PyCoreError(CoreError::model(
            "T_s",
            format!(
                "shape {ts_shape:?} does not match (S, A, S) = ({0}, {1}, {0}) from pi",
                p.pi_shape[1], p.pi_shape[2]
            ),
        ))
        .into());
    }
    let res = py
        .allow_threads(|| amm::sample(&p, n_traces, length, seed))
        .map_err(PyCoreError)?;
    Ok((
        res.s.into_pyarray(py),
        res.a.into_pyarray(py),
        res.x.into_pyarray(py),
    ))
}

/// The rows of a CVI batch as [`amm::cvi::Rows`]: `e (B, n)`, `A_eq (B, m_eq, n)`,
/// `A_in (B, m_in, n)`; `lam (B, n)` is the rows' other input (named `lam_name`).
fn cvi_rows<'a>(
    e: &'a PyReadonlyArray2<'_, f64>,
    A_eq: &'a PyReadonlyArray3<'_, f64>,
    A_in: &'a PyReadonlyArray3<'_, f64>,
    lam: &'a PyReadonlyArray2<'_, f64>,
    lam_name: &str,
) -> PyResult<(amm::cvi::Rows<'a>, &'a [f64])> {
    let [b, n] = shape::<2>(e.shape());
    let bad = |name: &str, got: &[usize], want: String| -> PyResult<()> {
        Err(PyCoreError(CoreError::data(
            name,
            format!("has shape {got:?}, expected {want} (e has shape ({b}, {n}))"),
        ))
        .into())
    };
    for (name, arr) in [("A_eq", A_eq), ("A_in", A_in)] {
        let sh = arr.shape();
        if sh[0] != b || sh[2] != n {
            bad(name, sh, format!("({b}, m, {n})"))?;
        }
    }
    if lam.shape() != [b, n] {
        bad(lam_name, lam.shape(), format!("({b}, {n})"))?;
    }
    let rows = amm::cvi::Rows {
        n,
        e: slice("e", e)?,
        a_eq: slice("A_eq", A_eq)?,
        m_eq: A_eq.shape()[1],
        a_in: slice("A_in", A_in)?,
        m_in: A_in.shape()[1],
    };
    Ok((rows, slice(lam_name, lam)?))
}

type CviOut<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<bool>>, usize);

/// CVI's batched row solver (Eq. 4.34) from the feasible start `lam0`:
/// `(lambda (B, n), converged (B,), iterations)`.
#[pyfunction]
#[pyo3(signature = (e, A_eq, A_in, lam0, max_iter, rtol))]
fn amm_cvi_solve_rows<'py>(
    py: Python<'py>,
    e: PyReadonlyArray2<'py, f64>,
    A_eq: PyReadonlyArray3<'py, f64>,
    A_in: PyReadonlyArray3<'py, f64>,
    lam0: PyReadonlyArray2<'py, f64>,
    max_iter: &Bound<'py, PyAny>,
    rtol: &Bound<'py, PyAny>,
) -> PyResult<CviOut<'py>> {
    let max_iter = args::size("max_iter", max_iter, Kind::Config)?;
    let rtol = args::real("rtol", rtol, Kind::Config)?;
    let (rows, lam0s) = cvi_rows(&e, &A_eq, &A_in, &lam0, "lam0")?;
    let shp = [rows.n_rows(), rows.n];
    let res = py
        .allow_threads(|| amm::cvi::solve_rows(&rows, lam0s, max_iter, rtol))
        .map_err(PyCoreError)?;
    Ok((
        res.lam.into_pyarray(py).reshape(shp)?,
        res.converged.into_pyarray(py),
        res.n_iter,
    ))
}

type KktOut<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// The KKT check of CVI row solutions: `(stationarity (B,), min_mu (B,))`.
#[pyfunction]
#[pyo3(signature = (lam, e, A_eq, A_in, active_tol))]
fn amm_cvi_kkt_rows<'py>(
    py: Python<'py>,
    lam: PyReadonlyArray2<'py, f64>,
    e: PyReadonlyArray2<'py, f64>,
    A_eq: PyReadonlyArray3<'py, f64>,
    A_in: PyReadonlyArray3<'py, f64>,
    active_tol: &Bound<'py, PyAny>,
) -> PyResult<KktOut<'py>> {
    let active_tol = args::real("active_tol", active_tol, Kind::Config)?;
    let (rows, lams) = cvi_rows(&e, &A_eq, &A_in, &lam, "lam")?;
    let res = py
        .allow_threads(|| amm::cvi::kkt_residual_rows(&rows, lams, active_tol))
        .map_err(PyCoreError)?;
    Ok((
        res.stationarity.into_pyarray(py),
        res.min_mu.into_pyarray(py),
    ))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(amm_cvi_solve_rows, m)?)?;
    m.add_function(wrap_pyfunction!(amm_cvi_kkt_rows, m)?)?;
    m.add_function(wrap_pyfunction!(amm_check_params, m)?)?;
    m.add_function(wrap_pyfunction!(amm_forward_backward, m)?)?;
    m.add_function(wrap_pyfunction!(amm_viterbi, m)?)?;
    m.add_function(wrap_pyfunction!(amm_ffbs, m)?)?;
    m.add_function(wrap_pyfunction!(amm_sample, m)?)?;
    Ok(())
}
