//! The robot POMDP as the planner reads it: the generative step, the explicit tables and
//! the mixed observability of `RobotPomdp` (`planning::pomdp`'s interfaces), and its MDP
//! solved by the structured solver of `mdp.rs`. Apart from `pomdp.rs` (the model's data)
//! so that the solver can read the model without the model importing the solver.

use super::mdp;
use super::pomdp::RobotPomdp;
use crate::error::Result;
use crate::planning::mdp::{LevelReport, MdpOptions, MdpSolution};
use crate::planning::pomdp::{mode_by_sort, Explicit, MixedObservability, Obs, Pomdp, State, Step};
use crate::task::model::draw_dense;
use rand::{Rng, RngCore};

impl Pomdp for RobotPomdp {
    /// The task's initial distributions (human, robot, progress independent) times the
    /// prior over the human's latent `b_x`.
    fn initial_distribution(&self) -> Option<Vec<(State, f64)>> {
        let [bh, br, be] = self.task.initial_parts();
        let bx = self.human.b_x();
        let mut out = Vec::new();
        for (h, &ph) in bh.iter().enumerate().filter(|x| *x.1 > 0.0) {
            for (r, &pr) in br.iter().enumerate().filter(|x| *x.1 > 0.0) {
                for (e, &pe) in be.iter().enumerate().filter(|x| *x.1 > 0.0) {
                    let o = self.task.join(h, r, e);
                    for (x, &px) in bx.iter().enumerate().filter(|x| *x.1 > 0.0) {
                        out.push((self.join(o, x), ph * pr * pe * px));
                    }
                }
            }
        }
        out.sort_unstable_by_key(|x| x.0);
        Some(out)
    }
    /// The task state, and what the human said when the robot hears (`obs_prob`'s support).
    fn observation_distribution(
        &self,
        next: State,
        action: usize,
        out: &mut Vec<(Obs, f64)>,
    ) -> bool {
        out.clear();
        let k = self.k as u64;
        match &self.responses {
            None => out.push((next / k, 1.0)),
            Some(_) => {
                for said in 0..=k {
                    let o = (next / k) * (k + 1) + said;
                    let p = self.obs_prob(o, next, action);
                    if p > 0.0 {
                        out.push((o, p));
                    }
                }
            }
        }
        true
    }
    fn num_actions(&self) -> usize {
        self.task.robot_actions()
    }
    fn discount(&self) -> f64 {
        self.task.discount()
    }
    fn step(&self, state: State, action: usize, u: f64) -> Step {
        let (o, x) = self.split(state);
        let (h, r, e) = self.task.split(o);
        if self.task.env_terminal(e) {
            return Step {
                next: state,
                obs: self.observation(state, 0),
                reward: 0.0,
                terminal: true,
            };
        }
        let sa = self.observed_human(h, e, action);
        let (ah, u1) = draw_dense(self.human.pi_row(x, sa), u);
        let st = self.task.step(h, r, e, ah, action, u1);
        let (x2, u2) = draw_dense(self.human.t_x_row(x, sa, ah), st.rest);
        let o2 = self
            .task
            .join(st.human as usize, st.robot as usize, st.env as usize);
        let next = self.join(o2, x2);
        let said = match &self.responses {
            Some(resp) => resp.draw(x2, action, self.k, u2),
            None => 0,
        };
        let _ = o;
        Step {
            next,
            obs: self.observation(next, said),
            reward: st.reward,
            terminal: st.terminal,
        }
    }
    fn obs_prob(&self, obs: Obs, next: State, action: usize) -> f64 {
        let k = self.k as u64;
        match &self.responses {
            None => f64::from(u8::from(next / k == obs)),
            Some(resp) => {
                if next / k != obs / (k + 1) {
                    return 0.0;
                }
                resp.prob(
                    (obs % (k + 1)) as usize,
                    (next % k) as usize,
                    action,
                    self.k,
                )
            }
        }
    }
    fn initial_particles(&self, n: usize, rng: &mut dyn RngCore) -> Vec<State> {
        let (h, r, e) = self.task.initial_state(rng);
        let o = self.task.join(h, r, e);
        (0..n)
            .map(|_| self.join(o, draw_dense(self.human.b_x(), rng.gen::<f64>()).0))
            .collect()
    }
    fn is_terminal(&self, state: State) -> bool {
        self.task.is_terminal(state / self.k as u64)
    }
    fn reward_range(&self) -> (f64, f64) {
        self.task.reward_range()
    }
    /// The mode of particles that share their task state (as every tree node's do, the
    /// task state being observed) is their most frequent `x`: a count, not a sort.
    fn mode_state_with(&self, particles: &[State], scratch: &mut Vec<State>) -> State {
        let k = self.k as u64;
        let o = particles[0] / k;
        if self.k > 64 || particles.iter().any(|&s| s / k != o) {
            return mode_by_sort(particles, scratch);
        }
        let mut counts = [0u32; 64];
        for &s in particles {
            counts[(s % k) as usize] += 1;
        }
        let mut best = 0;
        for x in 1..self.k {
            if counts[x] > counts[best] {
                best = x;
            }
        }
        o * k + best as u64
    }
    fn explicit(&self) -> Option<&dyn Explicit> {
        Some(self)
    }
    fn mixed(&self) -> Option<&dyn MixedObservability> {
        Some(self)
    }
    fn solve_mdp(
        &self,
        opts: &MdpOptions,
        interrupt: &dyn Fn() -> bool,
        report: &mut dyn FnMut(LevelReport),
    ) -> Option<Result<MdpSolution>> {
        Some(mdp::solve(self, opts, interrupt, report))
    }
    fn name(&self) -> String {
        format!("robot POMDP of {}", self.task.name())
    }
    /// The signature (task name and sizes, `K`, whether it hears) and the AMM's tables.
    fn fingerprint(&self) -> u64 {
        crate::planning::pomdp::signature_hash(self) ^ self.human_hash.rotate_left(17)
    }
    /// The task states, times `K + 1` when the robot hears the human.
    fn num_observations(&self) -> Option<u64> {
        let n = self.task.num_states() as u64;
        Some(match self.responses {
            Some(_) => n.saturating_mul(self.k as u64 + 1),
            None => n,
        })
    }
}

impl Explicit for RobotPomdp {
    fn num_states(&self) -> usize {
        self.task.num_states() * self.k
    }
    /// Successors merged and sorted by state.
    fn transitions(&self, state: State, action: usize, out: &mut Vec<(State, f64)>) {
        out.clear();
        self.for_each_transition(state, action, |s2, p| out.push((s2, p)));
        out.sort_unstable_by_key(|x| x.0);
        let mut w = 0;
        for i in 0..out.len() {
            if w > 0 && out[w - 1].0 == out[i].0 {
                out[w - 1].1 += out[i].1;
            } else {
                out[w] = out[i];
                w += 1;
            }
        }
        out.truncate(w);
    }
    /// Eq. 5.7 (with the task's expected progress reward).
    fn reward(&self, state: State, action: usize) -> f64 {
        let (o, x) = self.split(state);
        let (h, r, e) = self.task.split(o);
        if self.task.env_terminal(e) {
            return 0.0;
        }
        let sa = self.observed_human(h, e, action);
        self.human
            .pi_row(x, sa)
            .iter()
            .enumerate()
            .filter(|(_, &p)| p > 0.0)
            .map(|(ah, &p)| p * self.task.expected_reward(h, r, e, ah, action))
            .sum()
    }
}

impl MixedObservability for RobotPomdp {
    fn num_hidden(&self) -> usize {
        self.k
    }
    #[inline]
    fn split(&self, state: State) -> (u64, usize) {
        (state / self.k as u64, (state % self.k as u64) as usize)
    }
    #[inline]
    fn join(&self, observed: u64, hidden: usize) -> State {
        observed * self.k as u64 + hidden as u64
    }
    fn num_observed(&self) -> Option<u64> {
        Some(self.task.num_states() as u64)
    }
    fn initial_hidden(&self, rng: &mut dyn RngCore) -> (u64, Vec<f64>) {
        let (h, r, e) = self.task.initial_state(rng);
        (self.task.join(h, r, e), self.human.b_x().to_vec())
    }
}
