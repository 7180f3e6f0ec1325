//! Value and policy iteration over an explicit model treated as fully observable (the MDP of
//! thesis Sec. 5.5.1), giving the MDP policy (for the mode-MDP default policy) and the MDP
//! value (for the upper bound).
//!
//! Sweeps are parallel block Gauss-Seidel: rayon splits the states into contiguous blocks;
//! inside a block, updates read the block's fresh values, across blocks last sweep's. Each
//! sweep is still a gamma-contraction with fixed point V*, so it converges at least as fast
//! as Jacobi, and `||V - V*|| <= gamma / (1 - gamma) * residual` holds.

use super::mdp::check_options;
pub use super::mdp::{LevelReport, MdpOptions, MdpSolution, ObservationPolicy};
use super::pomdp::Pomdp;
use crate::error::{CoreError, Result};
use rayon::prelude::*;

/// Largest `states x actions` for which the transition table is built.
pub const MAX_STATE_ACTIONS: usize = 50_000_000;

/// The model flattened to CSR: row `s * A + a` holds `(next, p)` pairs.
struct Table {
    ns: usize,
    na: usize,
    gamma: f64,
    offsets: Vec<usize>,
    next: Vec<u32>,
    prob: Vec<f64>,
    reward: Vec<f64>,
    terminal: Vec<bool>,
}

impl Table {
    fn build(model: &dyn Pomdp) -> Result<Table> {
        let ex = model.explicit().ok_or_else(|| {
            CoreError::model("model", format!("{} has no explicit part", model.name()))
        })?;
        let (ns, na) = (ex.num_states(), model.num_actions());
        if na == 0 {
            return Err(CoreError::model("num_actions", "the action set is empty"));
        }
        if ns.saturating_mul(na) > MAX_STATE_ACTIONS || ns > u32::MAX as usize {
            return Err(CoreError::model(
                "model",
                format!("{ns} states x {na} actions is too large for a transition table"),
            ));
        }
        let mut t = Table {
            ns,
            na,
            gamma: model.discount(),
            offsets: Vec::with_capacity(ns * na + 1),
            next: Vec::new(),
            prob: Vec::new(),
            reward: Vec::with_capacity(ns * na),
            terminal: (0..ns).map(|s| model.is_terminal(s as u64)).collect(),
        };
        t.offsets.push(0);
        let mut row = Vec::new();
        for s in 0..ns {
            for a in 0..na {
                ex.transitions(s as u64, a, &mut row);
                for &(s2, p) in &row {
                    if s2 as usize >= ns {
                        return Err(CoreError::model(
                            "transitions",
                            format!("state {s} action {a} leads to {s2}, outside 0..{ns}"),
                        ));
                    }
                    t.next.push(s2 as u32);
                    t.prob.push(p);
                }
                t.offsets.push(t.next.len());
                t.reward.push(ex.reward(s as u64, a));
            }
        }
        Ok(t)
    }

    #[inline]
    fn q(&self, s: usize, a: usize, value: impl Fn(usize) -> f64) -> f64 {
        let row = s * self.na + a;
        let (lo, hi) = (self.offsets[row], self.offsets[row + 1]);
        let mut ev = 0.0;
        for i in lo..hi {
            ev += self.prob[i] * value(self.next[i] as usize);
        }
        self.reward[row] + self.gamma * ev
    }

    /// One parallel block Gauss-Seidel sweep from `old` into `new`; returns the residual.
    /// `policy = Some(pi)` evaluates pi instead of maximising.
    fn sweep(&self, old: &[f64], new: &mut [f64], policy: Option<&[u32]>) -> f64 {
        let block = (self.ns / (4 * rayon::current_num_threads())).max(256);
        new.copy_from_slice(old);
        new.par_chunks_mut(block)
            .enumerate()
            .map(|(bi, out)| {
                let base = bi * block;
                let mut res: f64 = 0.0;
                for i in 0..out.len() {
                    let s = base + i;
                    if self.terminal[s] {
                        out[i] = 0.0;
                        continue;
                    }
                    let v = |s2: usize| {
                        if s2 >= base && s2 < base + out.len() {
                            out[s2 - base]
                        } else {
                            old[s2]
                        }
                    };
                    let best = match policy {
                        Some(pi) => self.q(s, pi[s] as usize, v),
                        None => (0..self.na)
                            .map(|a| self.q(s, a, v))
                            .fold(f64::NEG_INFINITY, f64::max),
                    };
                    res = res.max((best - old[s]).abs());
                    out[i] = best;
                }
                res
            })
            .reduce(|| 0.0, f64::max)
    }

    fn greedy(&self, values: &[f64]) -> Vec<u32> {
        (0..self.ns)
            .into_par_iter()
            .map(|s| {
                let mut best = (0u32, f64::NEG_INFINITY);
                for a in 0..self.na {
                    let q = self.q(s, a, |s2| values[s2]);
                    if q > best.1 + 1e-12 {
                        best = (a as u32, q);
                    }
                }
                best.0
            })
            .collect()
    }

    fn iterate(
        &self,
        values: &mut Vec<f64>,
        policy: Option<&[u32]>,
        opts: &MdpOptions,
        interrupt: &dyn Fn() -> bool,
    ) -> Result<(usize, f64)> {
        let mut other = vec![0.0; self.ns];
        let mut residual = f64::INFINITY;
        for it in 1..=opts.max_iterations {
            if (it - 1) % 16 == 0 && interrupt() {
                return Err(CoreError::Interrupted);
            }
            residual = self.sweep(values, &mut other, policy);
            std::mem::swap(values, &mut other);
            if residual < opts.tolerance {
                return Ok((it, residual));
            }
        }
        Ok((opts.max_iterations, residual))
    }
}

fn bound(gamma: f64, residual: f64) -> f64 {
    if gamma < 1.0 {
        gamma / (1.0 - gamma) * residual
    } else {
        f64::INFINITY
    }
}

/// Value iteration to `opts.tolerance`, then the greedy policy. A model with a structured
/// solver ([`Pomdp::solve_mdp`]) answers with it; others are flattened into a table.
pub fn value_iteration(
    model: &dyn Pomdp,
    opts: &MdpOptions,
    interrupt: &dyn Fn() -> bool,
) -> Result<MdpSolution> {
    value_iteration_reporting(model, opts, interrupt, &mut |_| {})
}

/// [`value_iteration`], telling `report` of each level a structured solver finishes (the
/// table's value iteration reports nothing).
pub fn value_iteration_reporting(
    model: &dyn Pomdp,
    opts: &MdpOptions,
    interrupt: &dyn Fn() -> bool,
    report: &mut dyn FnMut(LevelReport),
) -> Result<MdpSolution> {
    check_options(opts)?;
    if let Some(sol) = model.solve_mdp(opts, interrupt, report) {
        return sol;
    }
    value_iteration_table(model, opts, interrupt)
}

/// [`value_iteration`] over the flattened transition table, whatever the model offers (the
/// oracle a structured solver is tested against).
pub fn value_iteration_table(
    model: &dyn Pomdp,
    opts: &MdpOptions,
    interrupt: &dyn Fn() -> bool,
) -> Result<MdpSolution> {
    check_options(opts)?;
    let t = Table::build(model)?;
    let mut values = vec![0.0; t.ns];
    let (iterations, residual) = t.iterate(&mut values, None, opts, interrupt)?;
    let policy = t.greedy(&values);
    Ok(MdpSolution {
        values,
        policy,
        iterations,
        residual,
        error_bound: bound(t.gamma, residual),
        one_sided: false,
        lower: None,
    })
}

/// Policy iteration: evaluate (iteratively, to `opts.tolerance`), improve greedily, until
/// the policy is stable; starts from the all-zero-action policy. A model with a structured
/// solver ([`Pomdp::solve_mdp`]) answers with that solver instead.
pub fn policy_iteration(
    model: &dyn Pomdp,
    opts: &MdpOptions,
    interrupt: &dyn Fn() -> bool,
) -> Result<MdpSolution> {
    check_options(opts)?;
    if let Some(sol) = model.solve_mdp(opts, interrupt, &mut |_| {}) {
        return sol;
    }
    let t = Table::build(model)?;
    let mut policy = vec![0u32; t.ns];
    let mut values = vec![0.0; t.ns];
    let mut total = 0;
    loop {
        let (it, _) = t.iterate(&mut values, Some(&policy), opts, interrupt)?;
        total += it;
        let improved = t.greedy(&values);
        // Keep the old action on ties so the loop terminates.
        let mut changed = false;
        for s in 0..t.ns {
            let keep = t.q(s, policy[s] as usize, |s2| values[s2]);
            let new = t.q(s, improved[s] as usize, |s2| values[s2]);
            if improved[s] != policy[s] && new > keep + 1e-9 {
                policy[s] = improved[s];
                changed = true;
            }
        }
        if !changed || total >= opts.max_iterations {
            break;
        }
    }
    // One Bellman sweep measures how far the evaluated values are from optimal.
    let mut next = vec![0.0; t.ns];
    let residual = t.sweep(&values, &mut next, None);
    Ok(MdpSolution {
        values,
        policy,
        iterations: total,
        residual,
        error_bound: bound(t.gamma, residual),
        one_sided: false,
        lower: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::problems::{RockSample, Tiger};
    use crate::planning::tabular::TabularPomdp;

    /// Two states, two actions: stay (reward 1 in state 1) or switch (reward 0).
    fn chain(gamma: f64) -> TabularPomdp {
        #[rustfmt::skip]
        let t = [1.0, 0.0, 0.0, 1.0,   // s0: stay -> 0, switch -> 1
                 0.0, 1.0, 1.0, 0.0]; // s1: stay -> 1, switch -> 0
        TabularPomdp::new(
            (2, 2, 1),
            &t,
            &[1.0; 4],
            &[0.0, 0.0, 1.0, 0.0],
            &[1.0, 0.0],
            gamma,
            None,
            None,
        )
        .unwrap()
    }

    #[test]
    fn closed_form_two_state_chain() {
        let g = 0.9;
        let m = chain(g);
        let never = || false;
        for sol in [
            value_iteration(&m, &MdpOptions::default(), &never).unwrap(),
            policy_iteration(&m, &MdpOptions::default(), &never).unwrap(),
        ] {
            // V(1) = 1 / (1 - g); V(0) = g V(1).
            assert!((sol.values[1] - 1.0 / (1.0 - g)).abs() < 1e-6);
            assert!((sol.values[0] - g / (1.0 - g)).abs() < 1e-6);
            assert_eq!(sol.policy, vec![1, 0]);
        }
    }

    #[test]
    fn tiger_mdp_opens_the_safe_door() {
        let sol = value_iteration(&Tiger::default(), &MdpOptions::default(), &|| false).unwrap();
        assert_eq!(sol.policy[0], 2);
        assert_eq!(sol.policy[1], 1);
        assert!((sol.values[0] - 10.0).abs() < 1e-9);
    }

    #[test]
    fn rock_sample_subset_dp_matches_value_iteration() {
        let rs = RockSample::new(4, 4).unwrap();
        let sol = value_iteration(&rs, &MdpOptions::default(), &|| false).unwrap();
        for s in 0..sol.values.len() as u64 {
            let closed = rs.mdp_upper_bound(s).unwrap();
            assert!((closed - sol.values[s as usize]).abs() < 1e-6, "state {s}");
        }
    }

    #[test]
    fn interrupt_is_honoured() {
        let rs = RockSample::new(4, 4).unwrap();
        let opts = MdpOptions {
            tolerance: 1e-300,
            max_iterations: 1000,
            ..Default::default()
        };
        let err = value_iteration(&rs, &opts, &|| true).unwrap_err();
        assert_eq!(err, CoreError::Interrupted);
    }
}
