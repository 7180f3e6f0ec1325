//! Forward filtering, backward sampling of the latent paths (the last step of the blocked
//! Gibbs sampler, Alg. 4.2 line 6): `x_N ~ alpha_hat[N]`, then
//! `x_t ~ alpha_hat[t, k] T_x(x_{t+1} | k, s_t, a_t) psi(c_t | k, x_{t+1})`.
//! Labels and change-points enter through the same forward pass as forward-backward.

use rand::Rng;
use rayon::prelude::*;

use super::chunks::{partition, split_steps, Chunk};
use super::forward_backward::{forward_one, Slot};
use super::gather::Gathered;
use super::params::{LogParams, Traces};
use super::rng::{categorical, trace_rng};
use crate::error::Result;

const PURPOSE_FFBS: u64 = 2;

#[derive(Default)]
struct Scratch {
    slot: Slot,
    w: Vec<f64>,
}

fn run_chunk(
    gt: &Gathered,
    tr: &Traces<'_>,
    ch: Chunk,
    seed: u64,
    scr: &mut Scratch,
    out: &mut [i64],
) {
    let k = gt.tab.dims.k;
    scr.w.resize(k, 0.0);
    for i in ch.traces.0..ch.traces.1 {
        let lo = tr.offsets[i] as usize;
        let hi = tr.offsets[i + 1] as usize;
        let n = hi - lo;
        let path = &mut out[lo - ch.steps.0..hi - ch.steps.0];
        let lz = forward_one::<0>(gt, tr, &mut scr.slot, lo, hi);
        if lz == f64::NEG_INFINITY {
            path.fill(-1);
            continue;
        }
        let mut rng = trace_rng(seed, PURPOSE_FFBS, i);
        let last = &scr.slot.alpha[(n - 1) * k..n * k];
        let mut x = categorical(last, last.iter().sum(), rng.gen::<f64>());
        path[n - 1] = x as i64;
        for t in (0..n - 1).rev() {
            let g = lo + t;
            let base = scr.slot.at[t].t as usize;
            let psi = tr.psi(g);
            let mut total = 0.0;
            for kk in 0..k {
                let f = match psi {
                    None => 1.0,
                    Some((same, diff)) => {
                        if kk == x {
                            same
                        } else {
                            diff
                        }
                    }
                };
                let v = scr.slot.alpha[t * k + kk] * gt.tab.t[base + kk * gt.tab.sk + x] * f;
                scr.w[kk] = v;
                total += v;
            }
            x = categorical(&scr.w, total, rng.gen::<f64>());
            path[t] = x as i64;
        }
    }
}

/// One posterior sample of every trace's latent path, shape `(T,)` (`-1` throughout a trace
/// with no possible path). Trace `i` uses its own stream derived from `seed`, so the same
/// seed gives the same samples for any thread count.
pub fn ffbs(traces: &Traces<'_>, params: &LogParams<'_>, seed: u64) -> Result<Vec<i64>> {
    let dims = params.check()?;
    traces.check(&dims)?;
    let gt = Gathered::new(params, dims, traces)?;
    let chunks = partition(traces.offsets);
    let mut out = vec![0i64; traces.n_steps()];
    let parts = split_steps(&mut out, &chunks, 1);
    chunks
        .par_iter()
        .zip(parts)
        .for_each_init(Scratch::default, |scr, (ch, p)| {
            run_chunk(&gt, traces, *ch, seed, scr, p)
        });
    Ok(out)
}
