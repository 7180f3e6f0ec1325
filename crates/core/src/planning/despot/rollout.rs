//! A new node's initial bounds `(l_0, u_0)` (Ye et al. 2017, Sec. 4): the default policy's
//! rollouts over the node's scenarios and the upper bound, read from the search's fixed
//! context [`Ctx`].

use super::DespotConfig;
use crate::planning::bounds::{DefaultPolicy, UpperBound};
use crate::planning::pomdp::{GroupPolicy, GroupRollout, GroupValue, Obs, Pomdp, State};
use crate::planning::tree::Particle;
use std::time::Instant;

/// Reusable buffers of the default-policy rollouts, one per thread of an expansion, so a
/// rollout allocates nothing per step.
#[derive(Default)]
pub(super) struct Scratch {
    pub(super) buf: Vec<(Obs, Particle)>,
    pub(super) states: Vec<State>,
    pub(super) mode: Vec<State>,
}

/// Check the clock every this many rollout depths (a clock read costs ~25 ns).
pub(super) const CLOCK_EVERY: usize = 4;

/// What a search reads and never changes: the model, the options, the bounds and the
/// scenarios' random numbers. Expansions are pure functions of it and a node's scenarios,
/// so the threads of a parallel search share it.
pub(super) struct Ctx<'a> {
    pub(super) model: &'a dyn Pomdp,
    pub(super) cfg: &'a DespotConfig,
    pub(super) upper: &'a UpperBound,
    pub(super) default: &'a DefaultPolicy,
    /// `streams[depth * K + scenario]` (depth-major: one step of a group reads neighbours).
    pub(super) streams: Vec<f64>,
    pub(super) discount_pow: Vec<f64>,
    pub(super) inv_k: f64,
}

#[inline]
pub(super) fn past(cut: Option<Instant>) -> bool {
    cut.is_some_and(|d| Instant::now() >= d)
}
impl<'a> Ctx<'a> {
    #[inline]
    pub(super) fn u(&self, scenario: u32, depth: usize) -> f64 {
        self.streams[depth.min(self.cfg.depth) * self.cfg.k + scenario as usize]
    }

    /// Weighted value of the default policy run on `particles` from `depth` to D; `None`
    /// when the clock passed `cut` (the caller then drops the unfinished expansion).
    /// Belief-level policies (mode-MDP, fixed action): scenarios that share a history share
    /// the policy's decision (it maps beliefs to actions), so after each step they are
    /// regrouped by observation. Per-scenario policies run each scenario on its own.
    pub(super) fn rollout(
        &self,
        particles: &[Particle],
        depth: usize,
        scratch: &mut Scratch,
        cut: Option<Instant>,
    ) -> Option<f64> {
        if self.default.per_scenario() {
            return self.rollout_per_scenario(particles, depth, cut);
        }
        if let Some(policy) = self.group_policy() {
            let clock = || past(cut);
            let request = GroupRollout {
                policy,
                depth,
                end: self.cfg.depth,
                discount_pow: &self.discount_pow,
                streams: &self.streams,
                k: self.cfg.k,
                cut: &clock,
            };
            match self.model.group_rollout(&request, particles) {
                GroupValue::Value(v) => return Some(v * self.inv_k),
                GroupValue::Cut => return None,
                GroupValue::Unsupported => {}
            }
        }
        let mut buf = std::mem::take(&mut scratch.buf);
        buf.clear();
        buf.extend(particles.iter().map(|p| (0, *p)));
        let v = self.rollout_in_place(&mut buf, depth, scratch, cut);
        scratch.buf = buf;
        v
    }

    /// The default policy as the model's [`Pomdp::group_rollout`] sees it (belief-level
    /// policies only).
    pub(super) fn group_policy(&self) -> Option<GroupPolicy<'a>> {
        match self.default {
            DefaultPolicy::Fixed(a) => Some(GroupPolicy::Fixed(*a)),
            DefaultPolicy::ModeMdp(pi) => Some(GroupPolicy::Table(pi.as_slice())),
            DefaultPolicy::ModelModeMdp => Some(GroupPolicy::ModelMdp),
            _ => None,
        }
    }

    /// Each scenario follows the policy at its own state until a terminal state or D.
    pub(super) fn rollout_per_scenario(
        &self,
        particles: &[Particle],
        depth: usize,
        cut: Option<Instant>,
    ) -> Option<f64> {
        let mut total = 0.0;
        for (i, p) in particles.iter().enumerate() {
            if i % 16 == 15 && past(cut) {
                return None;
            }
            let mut s = p.state;
            for d in depth..self.cfg.depth {
                let a = self.default.state_action(self.model, s);
                let st = self.model.step(s, a, self.u(p.scenario, d));
                total += st.reward * self.discount_pow[d];
                if st.terminal {
                    break;
                }
                s = st.next;
            }
        }
        Some(total * self.inv_k)
    }

    /// The belief-level rollout over a scratch slice: steps in place, drops terminated
    /// scenarios, regroups by observation (no sort when all agree) and recurses per group.
    pub(super) fn rollout_in_place(
        &self,
        buf: &mut [(Obs, Particle)],
        depth: usize,
        scratch: &mut Scratch,
        cut: Option<Instant>,
    ) -> Option<f64> {
        if buf.is_empty() || depth >= self.cfg.depth {
            return Some(0.0);
        }
        if depth.is_multiple_of(CLOCK_EVERY) && past(cut) {
            return None;
        }
        let a = match self.default {
            DefaultPolicy::Fixed(a) => *a,
            policy => {
                scratch.states.clear();
                scratch.states.extend(buf.iter().map(|x| x.1.state));
                policy.action_with(self.model, &scratch.states, &mut scratch.mode)
            }
        };
        let mut reward = 0.0;
        let mut live = 0;
        let mut mixed = false;
        for i in 0..buf.len() {
            let p = buf[i].1;
            let st = self.model.step(p.state, a, self.u(p.scenario, depth));
            reward += st.reward;
            if !st.terminal {
                mixed |= live > 0 && st.obs != buf[0].0;
                buf[live] = (
                    st.obs,
                    Particle {
                        scenario: p.scenario,
                        state: st.next,
                    },
                );
                live += 1;
            }
        }
        let mut value = reward * self.discount_pow[depth] * self.inv_k;
        let rest = &mut buf[..live];
        if !mixed {
            return Some(value + self.rollout_in_place(rest, depth + 1, scratch, cut)?);
        }
        rest.sort_unstable_by_key(|x| x.0);
        let mut i = 0;
        while i < rest.len() {
            let o = rest[i].0;
            let j = i + rest[i..].partition_point(|x| x.0 == o);
            value += self.rollout_in_place(&mut rest[i..j], depth + 1, scratch, cut)?;
            i = j;
        }
        Some(value)
    }

    /// `(l_0, u_0)` of a new node: the default-policy rollout and the upper bound, both
    /// weighted; `None` past `cut`. Pure, so the children of an expansion are evaluated in
    /// parallel.
    pub(super) fn evaluate(
        &self,
        particles: &[Particle],
        depth: usize,
        scratch: &mut Scratch,
        cut: Option<Instant>,
    ) -> Option<(f64, f64)> {
        let l0 = match self.default {
            DefaultPolicy::Tabulated { values, .. } => {
                let sum: f64 = particles
                    .iter()
                    .map(|p| values.get(p.state as usize).copied().unwrap_or(0.0))
                    .sum();
                sum * self.discount_pow[depth] * self.inv_k
            }
            _ => self.rollout(particles, depth, scratch, cut)?,
        };
        let u0 = if depth >= self.cfg.depth {
            l0
        } else {
            let sum: f64 = particles
                .iter()
                .map(|p| self.upper.value(self.model, p.state))
                .sum();
            sum * self.discount_pow[depth] * self.inv_k
        };
        Some((l0, u0))
    }
}
