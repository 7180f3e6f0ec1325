//! Ancestral sampling of AMM traces (the generative process of Eq. 4.2): `s_0 ~ b_s`,
//! `x_0 ~ b_x`, then at every step `a_t ~ pi(. | s_t, x_t)`, and while the trace goes on
//! `s_{t+1} ~ T_s(. | s_t, a_t)`, `x_{t+1} ~ T_x(. | x_t, s_t, a_t)`.

use rand::Rng;
use rayon::prelude::*;

use super::rng::{categorical, trace_rng};
use crate::error::{CoreError, Result};
use crate::prob::{self, Kind};

const PURPOSE_SAMPLE: u64 = 1;

/// Probability parameters of an AMM (linear domain, rows sum to 1), row-major.
#[derive(Debug, Clone, Copy)]
pub struct ModelParams<'a> {
    /// `b_x[x]`, shape `(K,)`.
    pub b_x: &'a [f64],
    /// `T_x[x, s, a, x2]`, shape `t_x_shape = (K|1, S|1, A|1, K)`.
    pub t_x: &'a [f64],
    pub t_x_shape: [usize; 4],
    /// `T_s[s, a, s2]`, shape `(S, A, S)`.
    pub t_s: &'a [f64],
    /// `pi[x, s, a]`, shape `pi_shape = (K, S, A)`.
    pub pi: &'a [f64],
    pub pi_shape: [usize; 3],
    /// `b_s[s]`, shape `(S,)`.
    pub b_s: &'a [f64],
}

/// Sampled traces, flat: trace `i` is steps `i * length .. (i + 1) * length`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sampled {
    pub s: Vec<i64>,
    pub a: Vec<i64>,
    pub x: Vec<i64>,
}

fn check_table(name: &str, v: &[f64], shape: &[usize]) -> Result<()> {
    let want: usize = shape.iter().product();
    if v.len() != want || want == 0 {
        return Err(CoreError::model(
            name,
            format!(
                "has {} entries but shape {shape:?} needs {want} (> 0)",
                v.len()
            ),
        ));
    }
    prob::check_rows(Kind::Model, name, v, shape[shape.len() - 1], |r| {
        format!("row {r} (flat)")
    })
}

impl ModelParams<'_> {
    fn check(&self) -> Result<()> {
        let [k, s, a] = self.pi_shape;
        check_table("pi", self.pi, &self.pi_shape)?;
        check_table("b_x", self.b_x, &[k])?;
        check_table("b_s", self.b_s, &[s])?;
        check_table("T_s", self.t_s, &[s, a, s])?;
        let [kx, sx, ax, k2] = self.t_x_shape;
        for (axis, (got, full)) in [(kx, k), (sx, s), (ax, a), (k2, k)].into_iter().enumerate() {
            if got != full && (got != 1 || axis == 3) {
                return Err(CoreError::model(
                    "T_x",
                    format!(
                        "shape {:?} does not fit (K|1, S|1, A|1, K) with K, S, A = {k}, {s}, {a} (axis {axis})",
                        self.t_x_shape
                    ),
                ));
            }
        }
        check_table("T_x", self.t_x, &self.t_x_shape)
    }
}

fn draw(row: &[f64], rng: &mut impl Rng) -> usize {
    categorical(row, 1.0, rng.gen::<f64>())
}

/// The most steps one call samples (`n_traces * length`): 2^26, three `i64` arrays of
/// 512 MiB each; more is refused before allocating.
pub const MAX_SAMPLE_STEPS: usize = 1 << 26;

/// Draw `n_traces` traces of `length` steps; trace `i` uses its own stream of `seed`.
pub fn sample(p: &ModelParams<'_>, n_traces: usize, length: usize, seed: u64) -> Result<Sampled> {
    p.check()?;
    if n_traces == 0 {
        return Err(CoreError::config("n_traces", "must be >= 1, got 0"));
    }
    if length == 0 {
        return Err(CoreError::config("length", "must be >= 1, got 0"));
    }
    let total = n_traces
        .checked_mul(length)
        .filter(|&t| t <= MAX_SAMPLE_STEPS)
        .ok_or_else(|| {
            CoreError::config(
                "n_traces",
                format!(
                    "{n_traces} traces x {length} steps exceed the maximum {MAX_SAMPLE_STEPS} \
                     steps of one call"
                ),
            )
        })?;
    let [k, ns, na] = p.pi_shape;
    let [kx, sx, ax, _] = p.t_x_shape;
    let sk = if kx > 1 { sx * ax * k } else { 0 };
    let ss = if sx > 1 { ax * k } else { 0 };
    let sa = if ax > 1 { k } else { 0 };
    let mut out = Sampled {
        s: vec![0; total],
        a: vec![0; total],
        x: vec![0; total],
    };
    out.s
        .par_chunks_mut(length)
        .zip(out.a.par_chunks_mut(length))
        .zip(out.x.par_chunks_mut(length))
        .enumerate()
        .for_each(|(i, ((s_out, a_out), x_out))| {
            let mut rng = trace_rng(seed, PURPOSE_SAMPLE, i);
            let mut s = draw(p.b_s, &mut rng);
            let mut x = draw(p.b_x, &mut rng);
            for t in 0..length {
                let a = draw(&p.pi[(x * ns + s) * na..(x * ns + s + 1) * na], &mut rng);
                s_out[t] = s as i64;
                a_out[t] = a as i64;
                x_out[t] = x as i64;
                if t + 1 < length {
                    let sr = (s * na + a) * ns;
                    let s_next = draw(&p.t_s[sr..sr + ns], &mut rng);
                    let tr = x * sk + s * ss + a * sa;
                    x = draw(&p.t_x[tr..tr + k], &mut rng);
                    s = s_next;
                }
            }
        });
    Ok(out)
}
