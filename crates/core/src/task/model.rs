//! The factored multi-agent MDP of a collaborative task (thesis Sec. 3.1.2, 5.2.1).
//!
//! State `s = (s_H, s_R, s_E)`, joint action `(a_H, a_R)`, and (Eq. 3.1)
//! `T(s' | s, a) = T_H(s_H' | s_H, a_H) * T_R(s_R' | s_R, a_R, c(s_H)) * T_E(s_E' | s_E, e_H, e_R)`:
//! the human and robot factors move their own features; the robot's rows may depend on a
//! small context `c(s_H)` of the human's state (it halts inside the safety radius, a pour
//! waits while the human works beside the cup), and the environment (task progress) reacts
//! to the events `e_H`, `e_R` that labelled the two factors' outcomes. This is Eq. 3.1 with
//! the coupling made explicit: `T_R(s_R'|s, a)` and `T_E(s_E'|s, a)` of the thesis restricted
//! to what a factor table can hold without enumerating the joint space.
//!
//! Reward `R(s, a_H, a_R) = r_E(s_E) + r_HR(s_H, s_R) + r_H(s_H, a_H) + r_R(s_R, a_R) +
//! E[r_P(s_E, s_E')]`: a per-step cost of unfinished task progress, a proximity term,
//! action costs and a reward for progress transitions (a completed handover). Terminal
//! task progress is absorbing with reward 0.
//!
//! Joint states are indexed `s = s_H + S_H * (s_R + S_R * s_E)` (the human fastest, so the
//! states that one robot configuration shares sit together).

use super::factor::FactorTable;
use crate::error::{CoreError, Result};
use crate::prob::{self, Kind};
use rand::{Rng, RngCore};

/// The reward tables; shapes as in the module docs, row-major.
#[derive(Debug, Clone)]
pub struct Rewards {
    /// `r_E[s_E]`, shape `(S_E,)`.
    pub env: Vec<f64>,
    /// `r_HR[s_H, s_R]`, shape `(S_H, S_R)`.
    pub proximity: Vec<f64>,
    /// `r_H[s_H, a_H]`, shape `(S_H, A_H)`.
    pub human: Vec<f64>,
    /// `r_R[s_R, a_R]`, shape `(S_R, A_R)`.
    pub robot: Vec<f64>,
    /// `r_P[s_E, s_E']`, shape `(S_E, S_E)`.
    pub progress: Vec<f64>,
}

/// Everything a task is made of, before validation.
#[derive(Debug, Clone)]
pub struct TaskParts {
    pub name: String,
    /// Contexts 1, `num_events = E_H`.
    pub human: FactorTable,
    /// Contexts `C`, `num_events = E_R`.
    pub robot: FactorTable,
    /// Contexts 1, actions `E_H * E_R` (row `e_H * E_R + e_R`).
    pub env: FactorTable,
    /// `c(s_H)` in `0..C`, shape `(S_H,)`.
    pub robot_context: Vec<u32>,
    /// Terminal task progress, shape `(S_E,)`.
    pub terminal: Vec<bool>,
    pub rewards: Rewards,
    /// Within the safety radius, shape `(S_H, S_R)`; the world's safety stop reads it.
    pub safety: Vec<bool>,
    /// Initial distributions of the three factors (independent).
    pub initial: [Vec<f64>; 3],
    pub discount: f64,
    pub horizon: Option<usize>,
    /// The robot's no-op, executed while the safety stop holds it.
    pub robot_wait: Option<usize>,
}

/// A validated factored task.
#[derive(Debug, Clone)]
pub struct FactoredTask {
    parts: TaskParts,
    sh: usize,
    sr: usize,
    se: usize,
    er: usize,
    reward_range: (f64, f64),
}

/// One sampled joint step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskStep {
    pub human: u32,
    pub robot: u32,
    pub env: u32,
    pub reward: f64,
    pub terminal: bool,
    /// The uniform left after the three draws (for further draws from the same number).
    pub rest: f64,
}

fn check_len(name: &str, got: usize, shape: &[usize]) -> Result<()> {
    let want: usize = shape.iter().product();
    if got != want {
        return Err(CoreError::model(
            name,
            format!("expected shape {shape:?} ({want} entries), got {got} entries"),
        ));
    }
    Ok(())
}

fn check_finite(name: &str, v: &[f64]) -> Result<()> {
    if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(CoreError::model(
            name,
            format!("entry {i} is {x}, not finite"),
        ));
    }
    Ok(())
}

fn check_distribution(name: &str, v: &[f64], n: usize) -> Result<()> {
    check_len(name, v.len(), &[n])?;
    prob::check_distribution(Kind::Model, name, v)
}

fn min_max(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        })
}

/// Inverse-CDF draw from a dense distribution; returns `(index, rest)`.
#[inline]
pub(crate) fn draw_dense(p: &[f64], u: f64) -> (usize, f64) {
    let mut acc = 0.0;
    let mut last = 0;
    for (i, &q) in p.iter().enumerate() {
        if q > 0.0 {
            if u < acc + q {
                let rest = if q >= 1.0 {
                    u
                } else {
                    ((u - acc) / q).clamp(0.0, 1.0 - f64::EPSILON)
                };
                return (i, rest);
            }
            acc += q;
            last = i;
        }
    }
    (last, 0.5)
}

impl FactoredTask {
    /// Validate the parts against each other (each table was validated on its own).
    pub fn new(parts: TaskParts) -> Result<Self> {
        let (sh, ah) = (parts.human.dims.states, parts.human.dims.actions);
        let (sr, ar) = (parts.robot.dims.states, parts.robot.dims.actions);
        let se = parts.env.dims.states;
        let (eh, er) = (parts.human.num_events, parts.robot.num_events);
        for (name, f) in [("human", &parts.human), ("environment", &parts.env)] {
            if f.dims.contexts != 1 {
                return Err(CoreError::model(
                    name,
                    format!(
                        "the {name} factor takes no context, got {}",
                        f.dims.contexts
                    ),
                ));
            }
        }
        if parts.env.dims.actions != eh * er {
            return Err(CoreError::model(
                "environment",
                format!(
                    "rows must be indexed by (human event, robot event): {eh} x {er} = {} \
                     columns, got {}",
                    eh * er,
                    parts.env.dims.actions
                ),
            ));
        }
        check_len("robot_context", parts.robot_context.len(), &[sh])?;
        if let Some((h, &c)) = parts
            .robot_context
            .iter()
            .enumerate()
            .find(|(_, &c)| c as usize >= parts.robot.dims.contexts)
        {
            return Err(CoreError::model(
                "robot_context",
                format!(
                    "human state {} maps to context {c}, outside 0..{}",
                    parts.human.names.state(h),
                    parts.robot.dims.contexts
                ),
            ));
        }
        check_len("terminal", parts.terminal.len(), &[se])?;
        let r = &parts.rewards;
        for (name, v, shape) in [
            ("reward.env", &r.env, vec![se]),
            ("reward.proximity", &r.proximity, vec![sh, sr]),
            ("reward.human", &r.human, vec![sh, ah]),
            ("reward.robot", &r.robot, vec![sr, ar]),
            ("reward.progress", &r.progress, vec![se, se]),
        ] {
            check_len(name, v.len(), &shape)?;
            check_finite(name, v)?;
        }
        check_len("safety", parts.safety.len(), &[sh, sr])?;
        for (name, v, n) in [
            ("initial.human", &parts.initial[0], sh),
            ("initial.robot", &parts.initial[1], sr),
            ("initial.environment", &parts.initial[2], se),
        ] {
            check_distribution(name, v, n)?;
        }
        if !(parts.discount > 0.0 && parts.discount <= 1.0) {
            return Err(CoreError::model(
                "discount",
                format!("must lie in (0, 1], got {}", parts.discount),
            ));
        }
        if parts.horizon == Some(0) {
            return Err(CoreError::model("horizon", "must be >= 1, got 0"));
        }
        if let Some(w) = parts.robot_wait {
            if w >= ar {
                return Err(CoreError::model(
                    "robot_wait",
                    format!("action {w} is outside 0..{ar}"),
                ));
            }
        }
        let total = (sh as u128) * (sr as u128) * (se as u128);
        if total > (1u128 << 52) {
            return Err(CoreError::model(
                "task",
                format!("{sh} x {sr} x {se} joint states do not fit a 52-bit index"),
            ));
        }
        if parts.initial[2]
            .iter()
            .zip(&parts.terminal)
            .all(|(&p, &t)| p == 0.0 || t)
        {
            return Err(CoreError::model(
                "initial.environment",
                "every initial task progress is terminal: the task is done before it starts",
            ));
        }
        let reward_range = {
            let parts_rr = [
                min_max(&r.env),
                min_max(&r.proximity),
                min_max(&r.human),
                min_max(&r.robot),
                min_max(&r.progress),
            ];
            let lo: f64 = parts_rr.iter().map(|x| x.0).sum();
            let hi: f64 = parts_rr.iter().map(|x| x.1).sum();
            // Terminal states give 0, so 0 is always in range.
            (lo.min(0.0), hi.max(0.0))
        };
        Ok(FactoredTask {
            parts,
            sh,
            sr,
            se,
            er,
            reward_range,
        })
    }

    pub fn name(&self) -> &str {
        &self.parts.name
    }
    pub fn parts(&self) -> &TaskParts {
        &self.parts
    }
    pub fn human(&self) -> &FactorTable {
        &self.parts.human
    }
    pub fn robot(&self) -> &FactorTable {
        &self.parts.robot
    }
    pub fn env(&self) -> &FactorTable {
        &self.parts.env
    }
    /// `(S_H, S_R, S_E)`.
    pub fn sizes(&self) -> (usize, usize, usize) {
        (self.sh, self.sr, self.se)
    }
    pub fn num_states(&self) -> usize {
        self.sh * self.sr * self.se
    }
    pub fn human_actions(&self) -> usize {
        self.parts.human.dims.actions
    }
    pub fn robot_actions(&self) -> usize {
        self.parts.robot.dims.actions
    }
    pub fn discount(&self) -> f64 {
        self.parts.discount
    }
    pub fn horizon(&self) -> Option<usize> {
        self.parts.horizon
    }
    pub fn robot_wait(&self) -> Option<usize> {
        self.parts.robot_wait
    }
    pub fn reward_range(&self) -> (f64, f64) {
        self.reward_range
    }

    #[inline]
    pub fn join(&self, h: usize, r: usize, e: usize) -> u64 {
        (h + self.sh * (r + self.sr * e)) as u64
    }
    #[inline]
    pub fn split(&self, s: u64) -> (usize, usize, usize) {
        let s = s as usize;
        (
            s % self.sh,
            (s / self.sh) % self.sr,
            s / (self.sh * self.sr),
        )
    }
    /// Whether `s` is a valid joint-state index.
    pub fn contains(&self, s: u64) -> bool {
        (s as u128) < self.num_states() as u128
    }
    #[inline]
    pub fn env_terminal(&self, e: usize) -> bool {
        self.parts.terminal[e]
    }
    #[inline]
    pub fn is_terminal(&self, s: u64) -> bool {
        self.env_terminal(self.split(s).2)
    }
    /// Within the safety radius (the world's safety stop).
    #[inline]
    pub fn near(&self, h: usize, r: usize) -> bool {
        self.parts.safety[h * self.sr + r]
    }
    #[inline]
    pub fn context(&self, h: usize) -> usize {
        self.parts.robot_context[h] as usize
    }

    /// `R(s, a_H, a_R)` without the progress term (0 at terminal progress).
    #[inline]
    pub fn base_reward(&self, h: usize, r: usize, e: usize, ah: usize, ar: usize) -> f64 {
        if self.env_terminal(e) {
            return 0.0;
        }
        let rw = &self.parts.rewards;
        rw.env[e]
            + rw.proximity[h * self.sr + r]
            + rw.human[h * self.parts.human.dims.actions + ah]
            + rw.robot[r * self.parts.robot.dims.actions + ar]
    }

    /// `r_P(s_E, s_E')`.
    #[inline]
    pub fn progress_reward(&self, e: usize, e2: usize) -> f64 {
        self.parts.rewards.progress[e * self.se + e2]
    }

    /// Call `f(h', r', e', p, r_P)` for every joint successor of `(s, a_H, a_R)` with
    /// positive probability (Eq. 3.1); at terminal progress the state is its own successor.
    #[inline]
    pub fn for_each_successor(
        &self,
        h: usize,
        r: usize,
        e: usize,
        ah: usize,
        ar: usize,
        mut f: impl FnMut(u32, u32, u32, f64, f64),
    ) {
        if self.env_terminal(e) {
            f(h as u32, r as u32, e as u32, 1.0, 0.0);
            return;
        }
        let (hn, hp, hev) = self.parts.human.row(0, h, ah);
        let (rn, rp, rev) = self.parts.robot.row(self.context(h), r, ar);
        for i in 0..hp.len() {
            if hp[i] == 0.0 {
                continue;
            }
            for j in 0..rp.len() {
                if rp[j] == 0.0 {
                    continue;
                }
                let col = hev[i] as usize * self.er + rev[j] as usize;
                let (en, ep, _) = self.parts.env.row(0, e, col);
                for k in 0..ep.len() {
                    if ep[k] == 0.0 {
                        continue;
                    }
                    let p = hp[i] * rp[j] * ep[k];
                    f(
                        hn[i],
                        rn[j],
                        en[k],
                        p,
                        self.progress_reward(e, en[k] as usize),
                    );
                }
            }
        }
    }

    /// Sample the joint step from `(s, a_H, a_R)` with one uniform `u` in `[0, 1)`.
    #[inline]
    pub fn step(&self, h: usize, r: usize, e: usize, ah: usize, ar: usize, u: f64) -> TaskStep {
        if self.env_terminal(e) {
            return TaskStep {
                human: h as u32,
                robot: r as u32,
                env: e as u32,
                reward: 0.0,
                terminal: true,
                rest: u,
            };
        }
        let (h2, eh, u1) = self.parts.human.draw(0, h, ah, u);
        let (r2, er, u2) = self.parts.robot.draw(self.context(h), r, ar, u1);
        let col = eh as usize * self.er + er as usize;
        let (e2, _, u3) = self.parts.env.draw(0, e, col, u2);
        TaskStep {
            human: h2,
            robot: r2,
            env: e2,
            reward: self.base_reward(h, r, e, ah, ar) + self.progress_reward(e, e2 as usize),
            terminal: self.env_terminal(e2 as usize),
            rest: u3,
        }
    }

    /// The expected MMDP reward `R(s, a_H, a_R)` including the progress term.
    pub fn expected_reward(&self, h: usize, r: usize, e: usize, ah: usize, ar: usize) -> f64 {
        let mut progress = 0.0;
        self.for_each_successor(h, r, e, ah, ar, |_, _, _, p, rp| progress += p * rp);
        self.base_reward(h, r, e, ah, ar) + progress
    }

    /// The initial distributions of `(s_H, s_R, s_E)`, independent, shapes `(S_H,)`,
    /// `(S_R,)`, `(S_E,)`.
    pub fn initial_parts(&self) -> &[Vec<f64>; 3] {
        &self.parts.initial
    }

    /// Draw `(s_H, s_R, s_E)` from the initial distributions.
    pub fn initial_state(&self, rng: &mut dyn RngCore) -> (usize, usize, usize) {
        let [bh, br, be] = &self.parts.initial;
        let h = draw_dense(bh, rng.gen::<f64>()).0;
        let r = draw_dense(br, rng.gen::<f64>()).0;
        let e = draw_dense(be, rng.gen::<f64>()).0;
        (h, r, e)
    }

    /// Which progress states the initial progress can reach, shape `(S_E,)`.
    pub fn reachable_progress(&self) -> Vec<bool> {
        let mut seen = vec![false; self.se];
        let mut stack: Vec<usize> = (0..self.se)
            .filter(|&e| self.parts.initial[2][e] > 0.0)
            .collect();
        for &e in &stack {
            seen[e] = true;
        }
        let mut buf = Vec::new();
        while let Some(e) = stack.pop() {
            if self.env_terminal(e) {
                continue;
            }
            self.parts.env.successors_of(e, &mut buf);
            for &e2 in &buf {
                if !seen[e2 as usize] {
                    seen[e2 as usize] = true;
                    stack.push(e2 as usize);
                }
            }
        }
        seen
    }

    /// The progress levels: strongly connected components of the environment factor's
    /// transition graph, listed so that every level comes after all levels it can reach
    /// (sinks first). Task progress that only moves forward gives one level per progress
    /// state; value iteration sweeps them in this order (Tarjan's algorithm, iterative).
    pub fn progress_levels(&self) -> Vec<Vec<usize>> {
        let n = self.se;
        let mut succ: Vec<Vec<u32>> = Vec::with_capacity(n);
        let mut buf = Vec::new();
        for e in 0..n {
            if self.env_terminal(e) {
                succ.push(Vec::new());
            } else {
                self.parts.env.successors_of(e, &mut buf);
                buf.retain(|&x| x as usize != e);
                succ.push(buf.clone());
            }
        }
        tarjan(&succ)
    }
}

/// Strongly connected components of a graph given by successor lists, in reverse
/// topological order (a component is emitted after every component it reaches).
fn tarjan(succ: &[Vec<u32>]) -> Vec<Vec<usize>> {
    let n = succ.len();
    let mut index = vec![usize::MAX; n];
    let mut low = vec![0; n];
    let mut on_stack = vec![false; n];
    let mut stack = Vec::new();
    let mut out = Vec::new();
    let mut next_index = 0;
    for root in 0..n {
        if index[root] != usize::MAX {
            continue;
        }
        // (node, next successor position)
        let mut call: Vec<(usize, usize)> = vec![(root, 0)];
        index[root] = next_index;
        low[root] = next_index;
        next_index += 1;
        stack.push(root);
        on_stack[root] = true;
        while let Some(top) = call.len().checked_sub(1) {
            let (v, pos) = call[top];
            if pos < succ[v].len() {
                let w = succ[v][pos] as usize;
                call[top].1 += 1;
                if index[w] == usize::MAX {
                    index[w] = next_index;
                    low[w] = next_index;
                    next_index += 1;
                    stack.push(w);
                    on_stack[w] = true;
                    call.push((w, 0));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
            } else {
                call.pop();
                if let Some(&(u, _)) = call.last() {
                    low[u] = low[u].min(low[v]);
                }
                if low[v] == index[v] {
                    let mut comp = Vec::new();
                    loop {
                        let w = stack.pop().expect("tarjan stack");
                        on_stack[w] = false;
                        comp.push(w);
                        if w == v {
                            break;
                        }
                    }
                    comp.sort_unstable();
                    out.push(comp);
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tarjan_orders_sinks_first() {
        // 0 -> 1 <-> 2 -> 3
        let succ = vec![vec![1], vec![2], vec![1, 3], vec![]];
        let comps = tarjan(&succ);
        assert_eq!(comps, vec![vec![3], vec![1, 2], vec![0]]);
    }

    #[test]
    fn draw_dense_is_inverse_cdf() {
        let p = [0.25, 0.0, 0.75];
        assert_eq!(draw_dense(&p, 0.1).0, 0);
        assert_eq!(draw_dense(&p, 0.3).0, 2);
        assert!((draw_dense(&p, 0.625).1 - 0.5).abs() < 1e-12);
    }
}
