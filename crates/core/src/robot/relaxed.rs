//! The relaxed start of the robot MDP's value iteration (see `mdp`): a robot-only MDP over
//! `(s_R, s_E)` in which the human takes, every step, the state and action best for the team.
//! `max_h (A(h) + B(h)) <= max_h A(h) + max_h B(h)` lets each reward term and the robot's
//! context and the human's event be maximised on their own: cheaper, still an upper bound.

use super::pomdp::RobotPomdp;
use crate::error::{CoreError, Result};
use crate::planning::value_iteration::MdpOptions;

/// The relaxed robot-only MDP (module docs of `mdp`): `V_rel[e * S_R + r]` and its greedy
/// action, iterated down from the super-solution `v0` (so every iterate bounds `V*`).
pub(crate) fn relaxed(
    m: &RobotPomdp,
    levels: &[Vec<usize>],
    v0: f64,
    opts: &MdpOptions,
    interrupt: &dyn Fn() -> bool,
) -> Result<(Vec<f64>, Vec<u32>)> {
    let t = m.task();
    let (sh, sr, se) = t.sizes();
    let ar = t.robot_actions();
    let (nah, er, gamma) = (t.human_actions(), t.robot().num_events, t.discount());
    let rw = &t.parts().rewards;
    let max_prox: Vec<f64> = (0..sr)
        .map(|r| {
            (0..sh)
                .map(|h| rw.proximity[h * sr + r])
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect();
    let max_human = rw.human.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    // Contexts the human can put the robot in, and events the human can raise.
    let mut contexts: Vec<usize> = (0..sh).map(|h| t.context(h)).collect();
    contexts.sort_unstable();
    contexts.dedup();
    let mut events: Vec<usize> = Vec::new();
    for h in 0..sh {
        for a in 0..nah {
            let (_, hp, hev) = t.human().row(0, h, a);
            for i in 0..hp.len() {
                if hp[i] > 0.0 && !events.contains(&(hev[i] as usize)) {
                    events.push(hev[i] as usize);
                }
            }
        }
    }
    // Distinct robot rows per (r, a_R) over those contexts.
    let rows: Vec<Vec<usize>> = (0..sr * ar)
        .map(|i| {
            let (r, a) = (i / ar, i % ar);
            let mut keep: Vec<usize> = Vec::new();
            for &c in &contexts {
                let row = t.robot().row(c, r, a);
                if !keep.iter().any(|&c2| t.robot().row(c2, r, a) == row) {
                    keep.push(c);
                }
            }
            keep
        })
        .collect();
    let mut v = vec![0.0; se * sr];
    let mut pol = vec![0u32; se * sr];
    let q = |v: &[f64], e: usize, r: usize, a: usize| -> f64 {
        let mut best = f64::NEG_INFINITY;
        for &c in &rows[r * ar + a] {
            let (rn, rp, rev) = t.robot().row(c, r, a);
            for &eh in &events {
                let mut acc = 0.0;
                for j in 0..rp.len() {
                    if rp[j] == 0.0 {
                        continue;
                    }
                    let (en, ep, _) = t.env().row(0, e, eh * er + rev[j] as usize);
                    for kk in 0..ep.len() {
                        if ep[kk] > 0.0 {
                            let e2 = en[kk] as usize;
                            acc += rp[j]
                                * ep[kk]
                                * (t.progress_reward(e, e2) + gamma * v[e2 * sr + rn[j] as usize]);
                        }
                    }
                }
                best = best.max(acc);
            }
        }
        rw.env[e] + max_prox[r] + max_human + rw.robot[r * ar + a] + best
    };
    for level in levels {
        let live: Vec<usize> = level
            .iter()
            .copied()
            .filter(|&e| !t.env_terminal(e))
            .collect();
        if live.is_empty() {
            continue;
        }
        for &e in &live {
            v[e * sr..(e + 1) * sr].iter_mut().for_each(|x| *x = v0);
        }
        for sweep in 0..opts.max_iterations {
            if sweep % 16 == 15 && interrupt() {
                return Err(CoreError::Interrupted);
            }
            let mut residual: f64 = 0.0;
            for &e in &live {
                let order: Box<dyn Iterator<Item = usize>> = if sweep % 2 == 0 {
                    Box::new(0..sr)
                } else {
                    Box::new((0..sr).rev())
                };
                for r in order {
                    let (mut b, mut ba) = (f64::NEG_INFINITY, 0u32);
                    for a in 0..ar {
                        let qa = q(&v, e, r, a);
                        if qa > b {
                            b = qa;
                            ba = a as u32;
                        }
                    }
                    let i = e * sr + r;
                    residual = residual.max((v[i] - b).abs());
                    v[i] = b;
                    pol[i] = ba;
                }
            }
            // The relaxed MDP is cheap: iterate it tighter than the full one.
            if residual < 0.1 * opts.tolerance {
                break;
            }
        }
    }
    Ok((v, pol))
}
