//! The MDP of the robot's POMDP (thesis Sec. 5.5.1: every state observable), solved with
//! the structure of the task instead of a transition table.
//!
//! * **Progress levels.** Task progress only moves forward, so the environment factor's
//!   states fall into levels (its strongly connected components, usually one state each):
//!   values of later levels are final before an earlier level is swept. Levels the initial
//!   progress cannot reach are not swept (they keep the relaxed upper bound).
//! * **A relaxed start that is already an upper bound** (`relaxed.rs`). A robot-only MDP
//!   over `(s_R, s_E)` in which the human is, every step, where and as it suits the team
//!   bounds the optimal value from above; lifted to the full states it is a super-solution,
//!   `T V_rel <= V_rel` (Bellman operator `T`), by induction over its own monotone
//!   iteration from `max(0, r_max) / (1 - gamma)`. Gauss-Seidel updates from a
//!   super-solution decrease monotonically and stay above `V*`, so *every* iterate is a
//!   valid upper bound, however early the sweeps stop.
//! * **The human's chain, applied once per successor** (`chain.rs`). With the robot's
//!   choice fixed the human moves on its own, so a backup of the robot state `(r, e)` for all
//!   `(s_H, x)` and `a_R` reads `Y = P^eps V(., r', e')` of its successors (Eq. 5.4-5.6):
//!   `Q(h, x, a_R) = R + sum_{r', e'} p(r', e' | c(h), r, e, a_R, eps) [r_P q^eps + gamma Y]`
//!   (Eq. 5.7 for `R`). `Y` of a robot state is recomputed right after its values change,
//!   and a robot state is iterated on its own a few times, so the human's slow dynamics
//!   while the robot waits converge locally rather than one step per sweep.
//! * **Deterministic parallel sweeps.** Within a level, blocks of robot states run on the
//!   rayon pool; a block reads its own fresh values and the previous sweep's elsewhere, and
//!   blocks have a fixed size: the result does not depend on the thread count.
//!
//! After the sweeps each level gets one Jacobi pass, which gives the greedy policy and the
//! residual `r = max |V - T V|`. Then `V* <= V` holds exactly and `V >= V* - eps` with
//! `eps(level) = r / (1 - gamma) + max eps(next levels)`; the reported error bound is the
//! largest `eps` of the swept levels (unreachable progress keeps the relaxed upper bound,
//! which may lie far above `V*`).

use super::chain::Chain;
use super::pomdp::RobotPomdp;
use super::relaxed::relaxed;
use crate::error::{CoreError, Result};
use crate::planning::mdp::{
    check_options, LevelReport, MdpOptions, MdpSolution, ObservationPolicy,
};
use crate::planning::pomdp::Explicit;
use rayon::prelude::*;

/// Robot states per parallel block (fixed: results do not depend on the thread count).
const BLOCK: usize = 16;
/// Local iterations of one robot state's `(s_H, x)` block per sweep, at most.
const INNER: usize = 2;

/// What a sweep reads of the level's own `Y`: this block's fresh rows (`own`, starting at
/// flat index `own_lo`) and the previous sweep's (`prev`) elsewhere.
#[derive(Clone, Copy)]
struct Reads<'b> {
    own: &'b [f64],
    own_lo: usize,
    prev: &'b [f64],
}

/// Where a successor's values live.
#[derive(Debug, Clone, Copy)]
enum Target {
    Terminal,
    /// The same level, at this local environment index.
    Same(usize),
    /// A finished level: index among the level's successor environment states.
    Next(usize),
}

/// One environment outcome of `(e, eps, e_R)`.
#[derive(Debug, Clone, Copy)]
struct EnvOut {
    target: Target,
    p: f64,
    progress: f64,
}

/// A level's fixed data.
#[derive(Clone)]
struct Level<'a> {
    m: &'a RobotPomdp,
    k: usize,
    sh: usize,
    sr: usize,
    nar: usize,
    neh: usize,
    ner: usize,
    gamma: f64,
    live: Vec<usize>,
    chains: &'a [Chain],
    /// Chain index per `(e, a_R)` (flat `e * A_R + a_R`) and its position among the level's.
    chain_of: &'a [usize],
    level_pos: Vec<usize>,
    n_chain: usize,
    /// `env[(le * E_H + eps) * E_R + e_R]`: the environment outcomes.
    env: Vec<Vec<EnvOut>>,
    /// `Y` of finished successor levels, `[(chain pos * E_H + eps) * n_next + j][r * S_H*K..]`.
    ynext: Vec<Vec<f64>>,
    n_next: usize,
    /// `r_HR` transposed, `[r * S_H + h]`.
    prox_t: &'a [f64],
    /// Per robot context: the `(h, x)` ranges `[lo, hi)` of its human states.
    runs: &'a [Vec<(usize, usize)>],
    /// Per local environment state: the chains its same-level predecessors apply to it.
    need: Vec<Vec<usize>>,
}

impl Level<'_> {
    #[inline]
    fn hx(&self) -> usize {
        self.sh * self.k
    }
    /// Slots of same-level `Y` per row: one per (level chain, human event).
    #[inline]
    fn slots(&self) -> usize {
        self.n_chain * self.neh
    }
    /// `Y` slice of successor `(target, r')` for chain position `cp`, event `eps`.
    #[inline]
    fn y<'b>(
        &'b self,
        target: Target,
        r2: usize,
        cp: usize,
        eps: usize,
        reads: Reads<'b>,
    ) -> Option<&'b [f64]> {
        let Reads { own, own_lo, prev } = reads;
        let hx = self.hx();
        match target {
            Target::Terminal => None,
            Target::Next(j) => {
                let v = &self.ynext[(cp * self.neh + eps) * self.n_next + j];
                Some(&v[r2 * hx..(r2 + 1) * hx])
            }
            Target::Same(le) => {
                let row = le * self.sr + r2;
                let at = (row * self.slots() + cp * self.neh + eps) * hx;
                if at >= own_lo && at < own_lo + own.len() {
                    Some(&own[at - own_lo..at - own_lo + hx])
                } else {
                    Some(&prev[at..at + hx])
                }
            }
        }
    }

    /// `T V` of row `(le, r)` for every `(h, x)`: values into `best`, actions into `arg`.
    /// Per action the `(h, x)` vector is built with whole-range updates: the human states of
    /// one robot context form contiguous runs, and a successor's `Y` applies to all of them.
    ///
    /// `fixed` (one action per `s_H`) evaluates that policy instead of maximising; `qsum`
    /// (`S_H x A_R`) receives `sum_x Q(h, x, a)`.
    #[allow(clippy::too_many_arguments)]
    fn backup(
        &self,
        le: usize,
        r: usize,
        reads: Reads,
        fixed: Option<&[u32]>,
        best: &mut [f64],
        arg: &mut [u32],
        q: &mut [f64],
        mut qsum: Option<&mut [f64]>,
    ) {
        let t = self.m.task();
        let (k, nar, hx) = (self.k, self.nar, self.hx());
        let e = self.live[le];
        let rw = &t.parts().rewards;
        let robot = t.robot();
        let prox = &self.prox_t[r * self.sh..(r + 1) * self.sh];
        for a in 0..nar {
            if fixed.is_some_and(|f| !f.contains(&(a as u32))) {
                continue;
            }
            let cid = self.chain_of[e * nar + a];
            let cp = self.level_pos[cid];
            let chain = &self.chains[cid];
            let base = rw.env[e] + rw.robot[r * nar + a];
            for (h, qh) in q[..hx].chunks_exact_mut(k).enumerate() {
                let b = base + prox[h];
                for (qx, rh) in qh.iter_mut().zip(&chain.rh[h * k..(h + 1) * k]) {
                    *qx = b + rh;
                }
            }
            for (c, runs) in self.runs.iter().enumerate() {
                let (rn, rp, rev) = robot.row(c, r, a);
                for j in 0..rp.len() {
                    if rp[j] == 0.0 {
                        continue;
                    }
                    for eps in 0..self.neh {
                        let outs = &self.env[(le * self.neh + eps) * self.ner + rev[j] as usize];
                        for o in outs {
                            let w = rp[j] * o.p;
                            let y = self.y(o.target, rn[j] as usize, cp, eps, reads);
                            let (gw, pw) = (self.gamma * w, w * o.progress);
                            let qe = &chain.q[eps];
                            for &(lo, hi) in runs {
                                if pw != 0.0 {
                                    for (qv, qq) in q[lo..hi].iter_mut().zip(&qe[lo..hi]) {
                                        *qv += pw * qq;
                                    }
                                }
                                if let Some(y) = y {
                                    for (qv, yv) in q[lo..hi].iter_mut().zip(&y[lo..hi]) {
                                        *qv += gw * yv;
                                    }
                                }
                            }
                        }
                    }
                }
            }
            if let Some(qs) = qsum.as_deref_mut() {
                for h in 0..self.sh {
                    qs[h * nar + a] = q[h * k..(h + 1) * k].iter().sum();
                }
            }
            if let Some(f) = fixed {
                for (h, &fa) in f.iter().enumerate() {
                    if fa as usize == a {
                        best[h * k..(h + 1) * k].copy_from_slice(&q[h * k..(h + 1) * k]);
                        arg[h * k..(h + 1) * k].fill(a as u32);
                    }
                }
            } else if a == 0 {
                best[..hx].copy_from_slice(&q[..hx]);
                arg[..hx].fill(0);
            } else {
                for ((bv, av), &qv) in best.iter_mut().zip(arg.iter_mut()).zip(&q[..hx]) {
                    if qv > *bv {
                        *bv = qv;
                        *av = a as u32;
                    }
                }
            }
        }
    }

    /// Sweep the level from `cur` until the change falls below the tolerance, then a Jacobi
    /// pass (residual `max |V - T V|`, greedy or `fixed` actions into `arg`, `qsum` filled).
    /// `fixed` (one action per row and `s_H`) evaluates that policy. Returns `(sweeps,
    /// residual)`.
    fn solve(
        &self,
        cur: &mut [f64],
        arg: &mut [u32],
        fixed: Option<&[u32]>,
        opts: &MdpOptions,
        interrupt: &dyn Fn() -> bool,
        qsum: Option<&mut [f64]>,
    ) -> Result<(usize, f64)> {
        let (hx, sr) = (self.hx(), self.sr);
        let slots = self.slots();
        let rows = self.live.len() * sr;
        let mut ycur = vec![0.0; rows * slots * hx];
        ycur.par_chunks_mut(slots * hx)
            .zip(cur.par_chunks(hx))
            .enumerate()
            .for_each(|(row, (y, v))| self.refresh_y(row / sr, v, y));
        let mut yprev = ycur.clone();
        let mut sweeps = 0;
        while sweeps < opts.max_iterations {
            if sweeps % 4 == 3 && interrupt() {
                return Err(CoreError::Interrupted);
            }
            yprev.copy_from_slice(&ycur);
            let dir = sweeps % 2 == 0;
            let residual = self.sweep(cur, arg, &mut ycur, &yprev, fixed, dir, INNER, opts, None);
            sweeps += 1;
            if residual < opts.tolerance {
                break;
            }
        }
        // The Jacobi pass reads the fresh Y of every row.
        yprev.copy_from_slice(&ycur);
        let r_j = self.sweep(cur, arg, &mut ycur, &yprev, fixed, true, 0, opts, qsum);
        Ok((sweeps, r_j))
    }

    /// One sweep; `local` iterates each robot state on its own up to that many times (0:
    /// the Jacobi pass, which evaluates T V from the previous values). Returns max |change|
    /// (the Jacobi pass: max |V - T V|).
    #[allow(clippy::too_many_arguments)]
    fn sweep(
        &self,
        cur: &mut [f64],
        arg: &mut [u32],
        ycur: &mut [f64],
        yprev: &[f64],
        fixed: Option<&[u32]>,
        forward: bool,
        local: usize,
        opts: &MdpOptions,
        qsum: Option<&mut [f64]>,
    ) -> f64 {
        let (hx, sh, nar) = (self.hx(), self.sh, self.nar);
        let slots = self.slots();
        let jacobi = local == 0;
        let want_q = qsum.is_some();
        let blocks = cur.len().div_ceil(BLOCK * hx);
        let mut dummy = vec![0.0; blocks];
        let (qbuf, qchunk): (&mut [f64], usize) = match qsum {
            Some(q) => (q, BLOCK * sh * nar),
            None => (&mut dummy, 1),
        };
        cur.par_chunks_mut(BLOCK * hx)
            .zip(arg.par_chunks_mut(BLOCK * hx))
            .zip(ycur.par_chunks_mut(BLOCK * slots * hx))
            .zip(qbuf.par_chunks_mut(qchunk))
            .enumerate()
            .map(|(bi, (((vals, acts), ys), qpart))| {
                let (mut best, mut q) = (vec![0.0; hx], vec![0.0; hx]);
                let mut res: f64 = 0.0;
                let n_rows = vals.len() / hx;
                let own_lo = bi * BLOCK * slots * hx;
                for i in 0..n_rows {
                    let row = if forward { i } else { n_rows - 1 - i };
                    let gr = bi * BLOCK + row;
                    let (le, r) = (gr / self.sr, gr % self.sr);
                    let fx = fixed.map(|f| &f[gr * sh..(gr + 1) * sh]);
                    let start: Vec<f64> = vals[row * hx..(row + 1) * hx].to_vec();
                    for it in 0..local.max(1) {
                        let own: &[f64] = if jacobi { &[] } else { ys };
                        let qs = if want_q {
                            Some(&mut qpart[row * sh * nar..(row + 1) * sh * nar])
                        } else {
                            None
                        };
                        self.backup(
                            le,
                            r,
                            Reads {
                                own,
                                own_lo,
                                prev: yprev,
                            },
                            fx,
                            &mut best,
                            &mut acts[row * hx..(row + 1) * hx],
                            &mut q,
                            qs,
                        );
                        let v = &mut vals[row * hx..(row + 1) * hx];
                        let mut change: f64 = 0.0;
                        for j in 0..hx {
                            // Both are >= the fixed point: the smaller keeps the iteration
                            // monotone under rounding.
                            let nv = v[j].min(best[j]);
                            change = change.max((v[j] - nv).abs());
                            if jacobi {
                                res = res.max((v[j] - best[j]).abs());
                            }
                            v[j] = nv;
                        }
                        if jacobi {
                            break;
                        }
                        let yrow = &mut ys[row * slots * hx..(row + 1) * slots * hx];
                        self.refresh_y(le, v, yrow);
                        if change < 0.25 * opts.tolerance || it + 1 >= local {
                            break;
                        }
                    }
                    if !jacobi {
                        let v = &vals[row * hx..(row + 1) * hx];
                        for j in 0..hx {
                            res = res.max((start[j] - v[j]).abs());
                        }
                    }
                }
                res
            })
            .reduce(|| 0.0, f64::max)
    }

    /// Recompute the same-level `Y` of one row from its values `v` (`S_H * K`).
    fn refresh_y(&self, le: usize, v: &[f64], yrow: &mut [f64]) {
        // The chains of this row's predecessors: each observes its own context (its s_A)
        // and applies its chain to this row's values.
        let hx = self.hx();
        for &cid in &self.need[le] {
            let cp = self.level_pos[cid];
            for eps in 0..self.neh {
                let at = (cp * self.neh + eps) * hx;
                self.chains[cid].apply(eps, v, &mut yrow[at..at + hx]);
            }
        }
    }
}

/// For each local environment state of a level, the chains of the level's states that can
/// step into it (their backups read its `Y` under their own chain).
fn need_chains(
    live: &[usize],
    env: &[Vec<EnvOut>],
    chain_of: &[usize],
    nar: usize,
    neh: usize,
    ner: usize,
) -> Vec<Vec<usize>> {
    let mut need: Vec<Vec<usize>> = vec![Vec::new(); live.len()];
    for (le, &e) in live.iter().enumerate() {
        let mine: Vec<usize> = (0..nar).map(|a| chain_of[e * nar + a]).collect();
        for outs in &env[le * neh * ner..(le + 1) * neh * ner] {
            for o in outs {
                if let Target::Same(le2) = o.target {
                    for &c in &mine {
                        if !need[le2].contains(&c) {
                            need[le2].push(c);
                        }
                    }
                }
            }
        }
    }
    need
}

/// The human's chains: one per distinct column `s_A = g(e, ., a_R)`, and the chain of every
/// `(e, a_R)`.
fn chains(m: &RobotPomdp) -> (Vec<Chain>, Vec<usize>) {
    let t = m.task();
    let (sh, _, se) = t.sizes();
    let nar = t.robot_actions();
    let mut keys: Vec<Vec<usize>> = Vec::new();
    let mut of = Vec::with_capacity(se * nar);
    for e in 0..se {
        for a in 0..nar {
            let key: Vec<usize> = (0..sh).map(|h| m.observed_human(h, e, a)).collect();
            let id = match keys.iter().position(|k| *k == key) {
                Some(i) => i,
                None => {
                    keys.push(key);
                    keys.len() - 1
                }
            };
            of.push(id);
        }
    }
    let chains = keys.iter().map(|k| Chain::new(m, k)).collect();
    (chains, of)
}

/// Solve the robot POMDP's MDP (module docs); `report` is called once per level.
pub fn solve(
    m: &RobotPomdp,
    opts: &MdpOptions,
    interrupt: &dyn Fn() -> bool,
    report: &mut dyn FnMut(LevelReport),
) -> Result<MdpSolution> {
    check_options(opts)?;
    let t = m.task();
    let gamma = t.discount();
    let r_max = t.reward_range().1;
    let v0 = if r_max <= 0.0 {
        0.0
    } else if gamma < 1.0 {
        r_max / (1.0 - gamma)
    } else {
        return Err(CoreError::model(
            "discount",
            "the MDP bounds of a task with positive rewards need discount < 1",
        ));
    };
    let (sh, sr, se) = t.sizes();
    let (k, nar) = (m.num_latent(), t.robot_actions());
    let (neh, ner) = (t.human().num_events, t.robot().num_events);
    let hx = sh * k;
    let levels = t.progress_levels();
    let (vrel, prel) = relaxed(m, &levels, v0, opts, interrupt)?;
    let (chains, chain_of) = chains(m);
    let rw = &t.parts().rewards;
    let prox_t: Vec<f64> = (0..sr * sh)
        .map(|i| rw.proximity[(i % sh) * sr + i / sh])
        .collect();
    let n_ctx = t.robot().dims.contexts;
    let mut runs: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n_ctx];
    for h in 0..sh {
        let c = t.context(h);
        match runs[c].last_mut() {
            Some(run) if run.1 == h * k => run.1 = (h + 1) * k,
            _ => runs[c].push((h * k, (h + 1) * k)),
        }
    }
    let stride = sr * hx;
    let mut values = vec![0.0; m.num_states()];
    let mut policy = vec![0u32; m.num_states()];
    for e in (0..se).filter(|&e| !t.env_terminal(e)) {
        for r in 0..sr {
            let lo = (e * sr + r) * hx;
            values[lo..lo + hx].fill(vrel[e * sr + r]);
            policy[lo..lo + hx].fill(prel[e * sr + r]);
        }
    }
    let reach = t.reachable_progress();
    // The observation-only policy's value: 0 at terminal progress, the trivial bound
    // min(0, r_min) / (1 - gamma) where progress is unreachable (never sampled).
    let mut lower = opts.observation_policy.then(|| {
        let floor = if gamma < 1.0 {
            t.reward_range().0.min(0.0) / (1.0 - gamma)
        } else {
            f64::NEG_INFINITY
        };
        let mut v = vec![0.0; m.num_states()];
        for e in (0..se).filter(|&e| !t.env_terminal(e)) {
            v[e * stride..(e + 1) * stride].fill(floor);
        }
        Lower {
            values: v,
            policy: vec![0u32; m.num_states()],
            eps: vec![0.0; se],
        }
    });
    let mut eps_of = vec![0.0f64; se];
    let (mut total_sweeps, mut max_residual) = (0usize, 0.0f64);
    for (li, level) in levels.iter().enumerate() {
        let live: Vec<usize> = level
            .iter()
            .copied()
            .filter(|&e| !t.env_terminal(e) && reach[e])
            .collect();
        if live.is_empty() {
            report(LevelReport {
                done: li + 1,
                levels: levels.len(),
                sweeps: 0,
                residual: 0.0,
            });
            continue;
        }
        let mut pos = vec![usize::MAX; se];
        for (i, &e) in live.iter().enumerate() {
            pos[e] = i;
        }
        // Chains used at this level, and their positions.
        let mut level_pos = vec![usize::MAX; chains.len()];
        let mut n_chain = 0;
        for &e in &live {
            for a in 0..nar {
                let c = chain_of[e * nar + a];
                if level_pos[c] == usize::MAX {
                    level_pos[c] = n_chain;
                    n_chain += 1;
                }
            }
        }
        // Environment outcomes and the finished successor levels.
        let mut next_env: Vec<usize> = Vec::new();
        let mut env = Vec::with_capacity(live.len() * neh * ner);
        for &e in &live {
            for eps in 0..neh {
                for er in 0..ner {
                    let (en, ep, _) = t.env().row(0, e, eps * ner + er);
                    let mut outs = Vec::new();
                    for i in 0..ep.len() {
                        if ep[i] == 0.0 {
                            continue;
                        }
                        let e2 = en[i] as usize;
                        let target = if t.env_terminal(e2) {
                            Target::Terminal
                        } else if pos[e2] != usize::MAX {
                            Target::Same(pos[e2])
                        } else {
                            let j = match next_env.iter().position(|&x| x == e2) {
                                Some(j) => j,
                                None => {
                                    next_env.push(e2);
                                    next_env.len() - 1
                                }
                            };
                            Target::Next(j)
                        };
                        outs.push(EnvOut {
                            target,
                            p: ep[i],
                            progress: t.progress_reward(e, e2),
                        });
                    }
                    env.push(outs);
                }
            }
        }
        let next = NextLevels {
            level_pos: &level_pos,
            next_env: &next_env,
        };
        let lv = Level {
            m,
            k,
            sh,
            sr,
            nar,
            neh,
            ner,
            gamma,
            live: live.clone(),
            chains: &chains,
            chain_of: &chain_of,
            level_pos: level_pos.clone(),
            n_chain,
            env: env.clone(),
            ynext: next.ys(&chains, &values, stride, hx, neh),
            n_next: next_env.len(),
            prox_t: &prox_t,
            runs: &runs,
            need: need_chains(&live, &env, &chain_of, nar, neh, ner),
        };
        let gather = |src: &[f64]| -> Vec<f64> {
            live.iter()
                .flat_map(|&e| src[e * stride..(e + 1) * stride].iter().copied())
                .collect()
        };
        let mut cur = gather(&values);
        let mut arg = vec![0u32; cur.len()];
        let mut qsum = opts
            .observation_policy
            .then(|| vec![0.0; live.len() * sr * sh * nar]);
        let (sweeps, r_j) = lv.solve(
            &mut cur,
            &mut arg,
            None,
            opts,
            interrupt,
            qsum.as_deref_mut(),
        )?;
        total_sweeps += sweeps + 1;
        max_residual = max_residual.max(r_j);
        let succ_eps = next_env.iter().map(|&e2| eps_of[e2]).fold(0.0, f64::max);
        let level_eps = if gamma < 1.0 {
            r_j / (1.0 - gamma) + succ_eps
        } else {
            f64::INFINITY
        };
        for (i, &e) in live.iter().enumerate() {
            values[e * stride..(e + 1) * stride]
                .copy_from_slice(&cur[i * stride..(i + 1) * stride]);
            policy[e * stride..(e + 1) * stride]
                .copy_from_slice(&arg[i * stride..(i + 1) * stride]);
            eps_of[e] = level_eps;
        }
        if let (Some(qs), Some(low)) = (qsum, lower.as_mut()) {
            // The observation-only policy: the best action on average over the intents.
            let pi0: Vec<u32> = qs
                .chunks_exact(nar)
                .map(|row| {
                    let mut b = 0;
                    for a in 1..nar {
                        if row[a] > row[b] {
                            b = a;
                        }
                    }
                    b as u32
                })
                .collect();
            let lv0 = Level {
                ynext: next.ys(&chains, &low.values, stride, hx, neh),
                ..lv
            };
            let mut lcur = cur.clone();
            let mut larg = vec![0u32; lcur.len()];
            // A default-policy value needs less precision than the upper bound: ten times
            // the tolerance (its error is subtracted, so it stays a lower bound).
            let eval_opts = MdpOptions {
                tolerance: 10.0 * opts.tolerance,
                ..*opts
            };
            let (s0, r0) = lv0.solve(
                &mut lcur,
                &mut larg,
                Some(&pi0),
                &eval_opts,
                interrupt,
                None,
            )?;
            total_sweeps += s0 + 1;
            let succ = next_env.iter().map(|&e2| low.eps[e2]).fold(0.0, f64::max);
            let eps0 = if gamma < 1.0 {
                r0 / (1.0 - gamma) + succ
            } else {
                f64::INFINITY
            };
            for (i, &e) in live.iter().enumerate() {
                let (lo, hi) = (e * stride, (e + 1) * stride);
                for (dst, &v) in low.values[lo..hi]
                    .iter_mut()
                    .zip(&lcur[i * stride..(i + 1) * stride])
                {
                    *dst = v - eps0;
                }
                low.policy[lo..hi].copy_from_slice(&larg[i * stride..(i + 1) * stride]);
                low.eps[e] = eps0;
            }
        }
        report(LevelReport {
            done: li + 1,
            levels: levels.len(),
            sweeps: sweeps + 1,
            residual: r_j,
        });
    }
    let error_bound = eps_of.iter().copied().fold(0.0, f64::max);
    Ok(MdpSolution {
        values,
        policy,
        iterations: total_sweeps,
        residual: max_residual,
        error_bound,
        one_sided: true,
        lower: lower.map(|l| ObservationPolicy {
            values: l.values,
            policy: l.policy,
        }),
    })
}

/// The lower bound under construction.
struct Lower {
    values: Vec<f64>,
    policy: Vec<u32>,
    eps: Vec<f64>,
}

/// The finished successor levels of a level, and the chains it uses.
struct NextLevels<'a> {
    level_pos: &'a [usize],
    next_env: &'a [usize],
}

impl NextLevels<'_> {
    /// `Y = P^eps V(., ., e')` of every successor level from `src`, per (chain, event).
    fn ys(
        &self,
        chains: &[Chain],
        src: &[f64],
        stride: usize,
        hx: usize,
        neh: usize,
    ) -> Vec<Vec<f64>> {
        let n_chain = self.level_pos.iter().filter(|&&c| c != usize::MAX).count();
        let n_next = self.next_env.len();
        let mut out = vec![Vec::new(); n_chain * neh * n_next];
        for (cid, &cp) in self.level_pos.iter().enumerate() {
            if cp == usize::MAX {
                continue;
            }
            for eps in 0..neh {
                for (j, &e2) in self.next_env.iter().enumerate() {
                    let v = &src[e2 * stride..(e2 + 1) * stride];
                    let mut y = vec![0.0; stride];
                    y.par_chunks_mut(hx)
                        .zip(v.par_chunks(hx))
                        .for_each(|(o, v)| chains[cid].apply(eps, v, o));
                    out[(cp * neh + eps) * n_next + j] = y;
                }
            }
        }
        out
    }
}
