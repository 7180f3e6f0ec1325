//! The human's Markov chain as the robot's MDP sees it: with the robot's choices fixed, the
//! human's observable state and intent `(s_H, x)` move on their own (the human reacts to
//! the robot only through `s_A = g(s, a_R)`):
//!
//! `P^eps[(h, x), (h', x')] = sum_aH pi(a_H | s_A, x) T_H(h', eps | h, a_H) T_x(x' | s_A, x, a_H)`
//!
//! split by the event `eps` the human's outcome raises (Eq. 5.4 and 5.6 with the task's
//! factors). A backup of a robot state then needs `Y = P^eps V(., r', e')` per successor
//! `(r', e')` once, instead of once per predecessor and action.

use super::pomdp::RobotPomdp;

/// `P^eps` as sparse rows over `(h, x)` (row `h * K + x`), one table per human event.
#[derive(Debug, Clone)]
pub(crate) struct Chain {
    /// Row offsets per event, `[eps][row]`, length `S_H * K + 1`.
    off: Vec<Vec<u32>>,
    /// `(column h' * K + x', weight)` per event.
    ent: Vec<Vec<(u32, f64)>>,
    /// `q[eps][row]`: probability that the step raises `eps`.
    pub(crate) q: Vec<Vec<f64>>,
    /// `E_pi[r_H(h, a_H)]` at `(h, x)`.
    pub(crate) rh: Vec<f64>,
}

impl Chain {
    /// The chain when the human observes `s_A = sa[h]`.
    pub(crate) fn new(m: &RobotPomdp, sa: &[usize]) -> Chain {
        let t = m.task();
        let hm = m.human();
        let (k, sh, ah) = (m.num_latent(), sa.len(), t.human_actions());
        let eh = t.human().num_events;
        let mut off = vec![vec![0u32]; eh];
        let mut ent: Vec<Vec<(u32, f64)>> = vec![Vec::new(); eh];
        let mut q = vec![vec![0.0; sh * k]; eh];
        let mut rh = vec![0.0; sh * k];
        let rw = &t.parts().rewards.human;
        let mut row: Vec<Vec<(u32, f64)>> = vec![Vec::new(); eh];
        for h in 0..sh {
            for x in 0..k {
                row.iter_mut().for_each(|r| r.clear());
                let pi = hm.pi_row(x, sa[h]);
                for a in 0..ah {
                    let pa = pi[a];
                    if pa == 0.0 {
                        continue;
                    }
                    rh[h * k + x] += pa * rw[h * ah + a];
                    let tx = hm.t_x_row(x, sa[h], a);
                    let (hn, hp, hev) = t.human().row(0, h, a);
                    for i in 0..hp.len() {
                        if hp[i] == 0.0 {
                            continue;
                        }
                        for (x2, &p2) in tx.iter().enumerate() {
                            if p2 > 0.0 {
                                let col = hn[i] * k as u32 + x2 as u32;
                                row[hev[i] as usize].push((col, pa * hp[i] * p2));
                            }
                        }
                    }
                }
                for (eps, r) in row.iter_mut().enumerate() {
                    r.sort_unstable_by_key(|x| x.0);
                    let mut last = u32::MAX;
                    for &(c, w) in r.iter() {
                        q[eps][h * k + x] += w;
                        if c == last {
                            ent[eps].last_mut().expect("merged").1 += w;
                        } else {
                            ent[eps].push((c, w));
                            last = c;
                        }
                    }
                    off[eps].push(ent[eps].len() as u32);
                }
            }
        }
        Chain { off, ent, q, rh }
    }

    /// `out[row] = sum_col P^eps[row, col] v[col]` over the `S_H * K` rows.
    #[inline]
    pub(crate) fn apply(&self, eps: usize, v: &[f64], out: &mut [f64]) {
        let (off, ent) = (&self.off[eps], &self.ent[eps]);
        for (row, o) in out.iter_mut().enumerate() {
            let (lo, hi) = (off[row] as usize, off[row + 1] as usize);
            let mut acc = 0.0;
            for &(c, w) in &ent[lo..hi] {
                acc += w * v[c as usize];
            }
            *o = acc;
        }
    }
}
