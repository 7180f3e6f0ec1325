//! Scaled forward-backward over many traces at once (thesis Eq. 4.8-4.17, 4.22-4.24,
//! with change-points Eq. 4.30-4.33 and clamped labels, Sec. 4.6.1).
//!
//! The forward message of Eq. 4.10 is normalised at every step: `alpha_hat[t] = F[t] / prod c`
//! with `c[t]` its sum, so `ln Z = sum_t ln c[t]` (Eq. 4.14) and nothing under- or overflows
//! on long traces. The backward message of Eq. 4.12 is divided by the same scales, so that
//! `gamma[t] = alpha_hat[t] * beta_hat[t] = F[t] B[t] / Z`. A trace with no possible latent
//! path gets `ln Z = -inf`, an all-zero `gamma` and no counts (never NaN).
//!
//! Where the time goes (profiled with `perf` on the E-step benchmark, 1,000 x 200 steps,
//! K = 5, S = 50, A = 100, and on one 200-step trace at K = 20): the per-step recursions,
//! and, for small calls, fixed costs of whole-table size: exponentiating and copying all of
//! `T_x` and `pi` into kernel layouts, a dense count table per lane, and summing and
//! re-laying-out those tables (page faults and `memset` of several table-sized buffers).
//! So the kernels work on [`Gathered`] tables: only the `(s, a)` blocks the traces visit
//! are exponentiated, counts accumulate per visited block and are scattered once into the
//! full-size outputs, and a call with one lane of work runs on the caller's thread.

use rayon::prelude::*;

use super::chunks::{partition, split_steps, split_traces, Chunk};
use super::gather::Gathered;
use super::params::{LogParams, Traces};
use crate::error::{CoreError, Result};

/// Expected sufficient statistics, summed over all traces.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpectedCounts {
    /// `u_b[j] = sum_i F[0,j] B[0,j] / Z` (Eq. 4.22 with the erratum of DESIGN.md), `(K,)`.
    pub b_x: Vec<f64>,
    /// `u_T[j, s, a, k]` (Eq. 4.16-4.17 with the change-point factor of Sec. 4.6.2), in the
    /// layout of the given `T_x` (collapsed axes pooled), shape `t_x_shape`.
    pub t_x: Vec<f64>,
    /// `u_pi[j, s, a] = sum_t gamma[t, j] 1[s_t = s, a_t = a]` (Eq. 4.23-4.24), `(K, S, A)`.
    pub pi: Vec<f64>,
}

/// Result of [`forward_backward`].
#[derive(Debug, Clone, PartialEq)]
pub struct Smoothed {
    /// `ln Z` per trace (without the `T_s` terms), shape `(I,)`.
    pub log_normalizer: Vec<f64>,
    /// Posterior marginals `gamma[t, j] = q(x_t = j)`, shape `(T, K)` row-major, if asked.
    pub gamma: Option<Vec<f64>>,
    pub counts: ExpectedCounts,
}

/// Counts of one lane (a fixed subset of the chunks) over the visited blocks, in the layouts
/// of [`Gathered::t`] and [`Gathered::e`].
struct Lane {
    u_b: Vec<f64>,
    u_t: Vec<f64>,
    u_pi: Vec<f64>,
}

/// At most this many lanes; each holds a copy of the (gathered) count tables.
const MAX_LANES: usize = 16;

/// Lanes for a call: enough for parallel work, few enough that the count tables (and their
/// final sum) stay cheap next to the per-step work. Depends on sizes only, never on threads.
fn n_lanes(n_chunks: usize, n_steps: usize, k: usize, table_len: usize) -> usize {
    let by_work = (n_steps * k) / table_len.max(1);
    by_work.clamp(1, MAX_LANES).min(n_chunks)
}

/// Per-thread buffers reused across traces (their contents never affect results).
#[derive(Default)]
pub(crate) struct Scratch {
    pub alpha: Vec<f64>,
    pub emis: Vec<f64>,
    /// `1 / c[t]`, the inverse scales of the forward pass.
    pub inv: Vec<f64>,
    beta: Vec<f64>,
    beta_next: Vec<f64>,
    w: Vec<f64>,
}

/// Steps ahead that the kernels prefetch the table blocks of: the blocks of a step are at
/// random places in tables of up to a few MiB, and a step's work is shorter than a miss.
pub(crate) const AHEAD: usize = 4;

/// Ask for `len` values of `v` from `at` on to be brought into the cache (a hint only).
#[inline(always)]
pub(crate) fn prefetch(v: &[f64], at: usize, len: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let p = v.as_ptr().wrapping_add(at) as *const i8;
        let mut off = 0;
        while off < len * 8 {
            // SAFETY: a prefetch never faults and reads nothing architecturally; the address
            // is only a hint (and lies inside `v` for every caller).
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(off)) };
            off += 64;
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (v, at, len);
}

/// The number of latent states, as a compile-time constant when `KC > 0`: the kernels are
/// instantiated for small K so that their K-loops unroll and lose their bounds checks.
#[inline(always)]
pub(crate) fn k_of<const KC: usize>(gt: &Gathered) -> usize {
    if KC > 0 {
        KC
    } else {
        gt.tab.dims.k
    }
}

/// Emissions `pi(a_t | s_t, j)` (shifted, see [`Gathered`]) with labels clamped to zero
/// elsewhere; returns the sum of the emission and transition shifts of the trace.
pub(crate) fn fill_emissions<const KC: usize>(
    gt: &Gathered,
    tr: &Traces<'_>,
    lo: usize,
    hi: usize,
    emis: &mut Vec<f64>,
) -> f64 {
    let k = k_of::<KC>(gt);
    let n = hi - lo;
    emis.clear();
    emis.resize(n * k, 0.0);
    let mut shift = 0.0;
    for t in 0..n {
        let g = lo + t;
        if t + AHEAD < n {
            prefetch(&gt.tab.e, gt.e_base(g + AHEAD), k);
        }
        shift += gt.tab.shift_e[gt.step_e[g] as usize];
        if t + 1 < n {
            shift += gt.tab.shift_t[gt.step_ts[g] as usize];
        }
        let src = &gt.tab.e[gt.e_base(g)..][..k];
        let dst = &mut emis[t * k..(t + 1) * k];
        let x = tr.label(g);
        if x >= 0 {
            dst[x as usize] = src[x as usize];
        } else {
            dst.copy_from_slice(src);
        }
    }
    shift
}

/// `cur = prev T` for the block at `base` (rows `sk` apart), in two interleaved sums so that
/// the dependent additions of one step are half as many.
#[inline(always)]
fn vec_mat<const KC: usize>(gt: &Gathered, base: usize, k: usize, prev: &[f64], cur: &mut [f64]) {
    let row = |kk: usize| &gt.tab.t[base + kk * gt.tab.sk..][..k];
    let mut kk = 0;
    while kk + 1 < k {
        let (a0, a1) = (prev[kk], prev[kk + 1]);
        let (r0, r1) = (row(kk), row(kk + 1));
        for j in 0..k {
            cur[j] += a0 * r0[j] + a1 * r1[j];
        }
        kk += 2;
    }
    if kk < k {
        let a0 = prev[kk];
        for (c, &r) in cur.iter_mut().zip(row(kk)) {
            *c += a0 * r;
        }
    }
}

/// Below this scale the forward pass normalises a step before using it (see
/// [`forward_scaled`]), so that a tiny step never pushes the next one into subnormals.
const EAGER_BELOW: f64 = 1e-50;

/// Scaled forward pass (Eq. 4.10/4.13, 4.32). On return `alpha` holds the normalised rows
/// `alpha_hat[t]`, `inv_c[t] = 1 / c[t]`, and `emis[t]` is divided by `c[t]` (the factor the
/// backward pass needs). Returns `ln Z` less the table shifts, or `-inf` when the trace is
/// impossible (the buffers are then partly written and mean nothing).
///
/// Step `t` propagates the unnormalised `u[t-1] = c[t-1] alpha_hat[t-1]` and multiplies by
/// `e[t] / c[t-1]` afterwards: the division by `c[t-1]` then runs beside the product with
/// `T_x` instead of before it, which halves the dependent chain of one step. A step whose
/// scale is below [`EAGER_BELOW`] is normalised first instead, as in the textbook order.
// Index loops mirror the equations' subscripts (rows of T_x by k, entries by j).
#[allow(clippy::needless_range_loop)]
pub(crate) fn forward_scaled<const KC: usize>(
    gt: &Gathered,
    tr: &Traces<'_>,
    lo: usize,
    emis: &mut [f64],
    alpha: &mut Vec<f64>,
    inv_c: &mut Vec<f64>,
) -> f64 {
    let k = k_of::<KC>(gt);
    let n = emis.len() / k;
    alpha.clear();
    alpha.resize(n * k, 0.0);
    inv_c.clear();
    inv_c.resize(n, 0.0);
    let mut logz = gt.tab.shift_b;
    let mut c = 0.0;
    for j in 0..k {
        alpha[j] = gt.tab.b[j] * emis[j];
        c += alpha[j];
    }
    if c.is_nan() || c <= 0.0 {
        return f64::NEG_INFINITY;
    }
    let mut inv = 1.0 / c;
    inv_c[0] = inv;
    // The product of the scales is kept while in range: one `ln` per few hundred steps.
    let mut prod = c;
    let blk = gt.tab.dims.kx * k;
    for t in 1..n {
        let g = lo + t - 1;
        let base = gt.t_base(g);
        if t + AHEAD < n {
            prefetch(&gt.tab.t, gt.t_base(g + AHEAD), blk);
        }
        let (done, rest) = alpha.split_at_mut(t * k);
        let prev = &mut done[(t - 1) * k..];
        let cur = &mut rest[..k];
        let eager = c < EAGER_BELOW;
        if eager {
            prev.iter_mut().for_each(|v| *v *= inv);
        }
        match tr.psi(g) {
            None => vec_mat::<KC>(gt, base, k, prev, cur),
            Some((same, diff)) => {
                for (kk, &ak) in prev.iter().enumerate() {
                    if ak == 0.0 {
                        continue;
                    }
                    let row = &gt.tab.t[base + kk * gt.tab.sk..base + kk * gt.tab.sk + k];
                    let ad = ak * diff;
                    for j in (0..kk).chain(kk + 1..k) {
                        cur[j] += ad * row[j];
                    }
                    cur[kk] += ak * same * row[kk];
                }
            }
        }
        let f = if eager { 1.0 } else { inv };
        let (done_e, rest_e) = emis.split_at_mut(t * k);
        let em = &rest_e[..k];
        let (mut c0, mut c1) = (0.0, 0.0);
        let mut j = 0;
        while j + 1 < k {
            cur[j] *= em[j] * f;
            cur[j + 1] *= em[j + 1] * f;
            c0 += cur[j];
            c1 += cur[j + 1];
            j += 2;
        }
        if j < k {
            cur[j] *= em[j] * f;
            c0 += cur[j];
        }
        // Finish step t-1 beside step t: normalise it and scale its emissions.
        if !eager {
            prev.iter_mut().for_each(|v| *v *= inv);
        }
        done_e[(t - 1) * k..].iter_mut().for_each(|v| *v *= inv);
        c = c0 + c1;
        if c.is_nan() || c <= 0.0 {
            return f64::NEG_INFINITY;
        }
        inv = 1.0 / c;
        inv_c[t] = inv;
        let next = prod * c;
        if next > 1e-280 && next < 1e280 {
            prod = next;
        } else {
            logz += prod.ln() + c.ln();
            prod = 1.0;
        }
    }
    alpha[(n - 1) * k..].iter_mut().for_each(|v| *v *= inv);
    emis[(n - 1) * k..].iter_mut().for_each(|v| *v *= inv);
    logz + prod.ln()
}

// Index loops mirror the equations' subscripts (rows of T_x by k, entries by j).
#[allow(clippy::needless_range_loop)]
fn run_chunk<const KC: usize>(
    gt: &Gathered,
    tr: &Traces<'_>,
    ch: Chunk,
    scr: &mut Scratch,
    lane: &mut Lane,
    log_z: &mut [f64],
    mut gamma: Option<&mut [f64]>,
) {
    let k = k_of::<KC>(gt);
    for (li, i) in (ch.traces.0..ch.traces.1).enumerate() {
        let lo = tr.offsets[i] as usize;
        let hi = tr.offsets[i + 1] as usize;
        let n = hi - lo;
        let shift = fill_emissions::<KC>(gt, tr, lo, hi, &mut scr.emis);
        let lz = forward_scaled::<KC>(gt, tr, lo, &mut scr.emis, &mut scr.alpha, &mut scr.inv);
        if lz == f64::NEG_INFINITY {
            log_z[li] = f64::NEG_INFINITY;
            continue;
        }
        log_z[li] = lz + shift;
        // Backward pass (Eq. 4.12/4.33) fused with the transition counts (Eq. 4.17) and the
        // in-place conversion of alpha_hat into gamma.
        scr.beta.clear();
        scr.beta.resize(k, 0.0);
        scr.beta_next.clear();
        scr.beta_next.resize(k, 1.0);
        scr.w.resize(k, 0.0);
        // gamma at the last step is alpha_hat (its beta_hat is 1).
        let r = gt.e_base(hi - 1);
        for (u, &gm) in lane.u_pi[r..r + k]
            .iter_mut()
            .zip(&scr.alpha[(n - 1) * k..n * k])
        {
            *u += gm;
        }
        let blk = gt.tab.dims.kx * k;
        for t in (0..n - 1).rev() {
            let g = lo + t;
            let base = gt.t_base(g);
            if t >= AHEAD {
                let ahead = gt.t_base(g - AHEAD);
                prefetch(&gt.tab.t, ahead, blk);
                prefetch(&lane.u_t, ahead, blk);
                prefetch(&lane.u_pi, gt.e_base(g - AHEAD), k);
            }
            for j in 0..k {
                scr.w[j] = scr.emis[(t + 1) * k + j] * scr.beta_next[j];
            }
            let at = &mut scr.alpha[t * k..(t + 1) * k];
            let w = &scr.w[..k];
            // xi[t, kk, j] = alpha_hat[t, kk] T(j | kk) psi(kk, j) e[t+1, j] beta_hat[t+1, j] / c[t+1]
            match tr.psi(g) {
                None => {
                    for kk in 0..k {
                        let r0 = base + kk * gt.tab.sk;
                        let row = &gt.tab.t[r0..r0 + k];
                        let acc = &mut lane.u_t[r0..r0 + k];
                        let ak = at[kk];
                        let (mut d0, mut d1) = (0.0, 0.0);
                        let mut j = 0;
                        while j + 1 < k {
                            let v0 = row[j] * w[j];
                            let v1 = row[j + 1] * w[j + 1];
                            d0 += v0;
                            d1 += v1;
                            acc[j] += ak * v0;
                            acc[j + 1] += ak * v1;
                            j += 2;
                        }
                        if j < k {
                            let v = row[j] * w[j];
                            d0 += v;
                            acc[j] += ak * v;
                        }
                        scr.beta[kk] = d0 + d1;
                    }
                }
                Some((same, diff)) => {
                    for kk in 0..k {
                        let r0 = base + kk * gt.tab.sk;
                        let row = &gt.tab.t[r0..r0 + k];
                        let acc = &mut lane.u_t[r0..r0 + k];
                        let ak = at[kk];
                        let mut dot = 0.0;
                        for j in 0..k {
                            let f = if j == kk { same } else { diff };
                            let v = row[j] * w[j] * f;
                            dot += v;
                            acc[j] += ak * v;
                        }
                        scr.beta[kk] = dot;
                    }
                }
            }
            let r = gt.e_base(g);
            let acc = &mut lane.u_pi[r..r + k];
            for ((av, &b), u) in at.iter_mut().zip(&scr.beta).zip(acc) {
                *av *= b;
                *u += *av;
            }
            std::mem::swap(&mut scr.beta, &mut scr.beta_next);
        }
        // alpha now holds gamma.
        for j in 0..k {
            lane.u_b[j] += scr.alpha[j];
        }
        if let Some(gm) = gamma.as_deref_mut() {
            let rel = lo - ch.steps.0;
            gm[rel * k..(rel + n) * k].copy_from_slice(&scr.alpha[..n * k]);
        }
    }
}

/// One chunk's work: the chunk, its slice of `log_z` and its slice of `gamma` if asked.
type Item<'a> = (Chunk, &'a mut [f64], Option<&'a mut [f64]>);

type ChunkFn =
    fn(&Gathered, &Traces<'_>, Chunk, &mut Scratch, &mut Lane, &mut [f64], Option<&mut [f64]>);

/// Forward-backward over every trace in one call (rayon over chunks of traces).
///
/// `params` may be subnormalised tilde parameters and may contain `-inf`. Labels clamp their
/// steps; known change-points multiply the transition `t -> t+1` by `psi(c_t | x_t, x_{t+1})`
/// (Eq. 4.30). Results are bitwise identical for any thread count.
pub fn forward_backward(
    traces: &Traces<'_>,
    params: &LogParams<'_>,
    return_gamma: bool,
) -> Result<Smoothed> {
    let dims = params.check()?;
    traces.check(&dims)?;
    let gt = Gathered::new(params, dims, traces)?;
    let k = dims.k;
    let chunks = partition(traces.offsets);
    let mut log_z = vec![0.0; traces.n_traces()];
    let mut gamma = if return_gamma {
        Some(vec![0.0; traces.n_steps() * k])
    } else {
        None
    };
    let lz_parts = split_traces(&mut log_z, &chunks);
    let g_parts: Vec<Option<&mut [f64]>> = match gamma.as_deref_mut() {
        Some(g) => split_steps(g, &chunks, k).into_iter().map(Some).collect(),
        None => (0..chunks.len()).map(|_| None).collect(),
    };
    // Chunk c goes to lane c % L; a lane runs its chunks in order, lanes run in parallel.
    let table_len = gt.tab.t.len() + gt.tab.e.len();
    let n_lanes = n_lanes(chunks.len(), traces.n_steps(), k, table_len);
    let mut work: Vec<Vec<Item<'_>>> = (0..n_lanes).map(|_| Vec::new()).collect();
    for (c, ((ch, lz), gm)) in chunks.iter().zip(lz_parts).zip(g_parts).enumerate() {
        work[c % n_lanes].push((*ch, lz, gm));
    }
    let run: ChunkFn = match k {
        2 => run_chunk::<2>,
        3 => run_chunk::<3>,
        4 => run_chunk::<4>,
        5 => run_chunk::<5>,
        6 => run_chunk::<6>,
        8 => run_chunk::<8>,
        _ => run_chunk::<0>,
    };
    let run_lane = |items: Vec<Item<'_>>| {
        let mut lane = Lane {
            u_b: vec![0.0; k],
            u_t: vec![0.0; gt.tab.t.len()],
            u_pi: vec![0.0; gt.tab.e.len()],
        };
        let mut scr = Scratch::default();
        for (ch, lz, gm) in items {
            run(&gt, traces, ch, &mut scr, &mut lane, lz, gm);
        }
        lane
    };
    // One lane of work runs here: handing it to the pool costs more than it saves.
    let lanes: Vec<Lane> = if n_lanes == 1 {
        work.into_iter().map(run_lane).collect()
    } else {
        work.into_par_iter().map(run_lane).collect()
    };
    Ok(Smoothed {
        log_normalizer: log_z,
        gamma,
        counts: reduce(&gt, lanes)?,
    })
}

/// Sum the lanes in lane order and scatter the counts into the callers' layouts.
fn reduce(gt: &Gathered, lanes: Vec<Lane>) -> Result<ExpectedCounts> {
    let mut it = lanes.into_iter();
    let mut acc = it
        .next()
        .ok_or_else(|| CoreError::Internal("forward-backward ran no lane".into()))?;
    for lane in it {
        for (o, v) in acc.u_b.iter_mut().zip(&lane.u_b) {
            *o += v;
        }
        for (o, v) in acc.u_t.iter_mut().zip(&lane.u_t) {
            *o += v;
        }
        for (o, v) in acc.u_pi.iter_mut().zip(&lane.u_pi) {
            *o += v;
        }
    }
    Ok(ExpectedCounts {
        b_x: acc.u_b,
        t_x: gt.scatter_t(&acc.u_t),
        pi: gt.scatter_e(&acc.u_pi),
    })
}
