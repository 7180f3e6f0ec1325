//! Simulating one action from a node: its reward and, per observation, the child's
//! scenarios and initial bounds, before the result enters the tree (the part of a search
//! the threads of a parallel search share).

use super::rollout::{Ctx, Scratch};
use crate::planning::pomdp::Obs;
use crate::planning::tree::Particle;
use std::time::Instant;

/// Up to this many distinct observations an expansion groups its scenarios by scanning for
/// each; beyond, by a stable sort.
pub(super) const MAX_BUCKETS: usize = 8;

/// The outcome of simulating one action from a node, before it enters the tree.
pub(super) struct Expansion {
    pub(super) action: usize,
    pub(super) reward: f64,
    /// Per observation child: the observation, its number of scenarios and `(l_0, u_0)`
    /// (the scenarios themselves are simulated again if the child is expanded).
    pub(super) children: Children,
}

/// One child of an expansion: its observation, number of scenarios and `(l_0, u_0)`.
pub(super) type Child = (Obs, u32, f64, f64);

/// Children an expansion keeps inline (more go to the heap).
pub(super) const INLINE_CHILDREN: usize = 4;

/// An expansion's children, inline up to [`INLINE_CHILDREN`] (a step yields one to a few
/// observations), so that a result made on a helper thread allocates nothing: made on one
/// thread and freed on another, heap blocks went through glibc's arena locks, and a
/// 2-thread RockSample(7, 8) search spent a fifth of its time in their futex calls.
pub(super) struct Children {
    pub(super) inline: [Child; INLINE_CHILDREN],
    pub(super) len: usize,
    /// All the children once there are more than `INLINE_CHILDREN` (then `inline` is unused).
    pub(super) spill: Vec<Child>,
}

impl Children {
    pub(super) fn new() -> Self {
        Children {
            inline: [(0, 0, 0.0, 0.0); INLINE_CHILDREN],
            len: 0,
            spill: Vec::new(),
        }
    }

    pub(super) fn push(&mut self, c: Child) {
        if self.spill.is_empty() && self.len < INLINE_CHILDREN {
            self.inline[self.len] = c;
            self.len += 1;
            return;
        }
        if self.spill.is_empty() {
            self.spill.extend_from_slice(&self.inline[..self.len]);
        }
        self.spill.push(c);
    }

    pub(super) fn as_slice(&self) -> &[Child] {
        if self.spill.is_empty() {
            &self.inline[..self.len]
        } else {
            &self.spill
        }
    }
}

/// The buffers of one expansion ([`Ctx::simulate`]), one set per thread and kept between
/// expansions, so that an expansion allocates nothing once they have grown.
#[derive(Default)]
pub(super) struct SimScratch {
    pub(super) next: Vec<(Obs, Particle)>,
    pub(super) seen: Vec<(Obs, usize)>,
    pub(super) group: Vec<Particle>,
    pub(super) rollout: Scratch,
}

thread_local! {
    static SIM_SCRATCH: std::cell::RefCell<SimScratch> = std::cell::RefCell::default();
}
impl<'a> Ctx<'a> {
    /// One action of an expansion: the weighted reward and, per observation, the child's
    /// scenarios and `(l_0, u_0)`; `None` past `cut`. Runs on this thread's buffers.
    pub(super) fn simulate(
        &self,
        particles: &[Particle],
        a: usize,
        depth: usize,
        cut: Option<Instant>,
    ) -> Option<Expansion> {
        SIM_SCRATCH.with_borrow_mut(|scratch| self.simulate_with(particles, a, depth, cut, scratch))
    }

    pub(super) fn simulate_with(
        &self,
        particles: &[Particle],
        a: usize,
        depth: usize,
        cut: Option<Instant>,
        scratch: &mut SimScratch,
    ) -> Option<Expansion> {
        let SimScratch {
            next,
            seen,
            group,
            rollout,
        } = scratch;
        next.clear();
        // The distinct observations with their counts (a step yields one to a few), until
        // there are more than MAX_BUCKETS.
        seen.clear();
        let mut reward = 0.0;
        let mut many = false;
        for p in particles {
            let st = self.model.step(p.state, a, self.u(p.scenario, depth));
            reward += st.reward;
            if !st.terminal {
                if !many {
                    if let Some(x) = seen.iter_mut().find(|x| x.0 == st.obs) {
                        x.1 += 1;
                    } else if seen.len() == MAX_BUCKETS {
                        many = true;
                    } else {
                        seen.push((st.obs, 1));
                    }
                }
                next.push((
                    st.obs,
                    Particle {
                        scenario: p.scenario,
                        state: st.next,
                    },
                ));
            }
        }
        // Children in increasing observation order, each group in the scenarios' order (so
        // its steps read the streams in order, and `Search::scenarios` can rebuild it): a
        // pass per observation, or a stable sort.
        let mut children = Children::new();
        if !many {
            seen.sort_unstable_by_key(|x| x.0);
            for &(o, count) in seen.iter() {
                group.clear();
                group.extend(next.iter().filter(|x| x.0 == o).map(|x| x.1));
                let (l0, u0) = self.evaluate(group, depth + 1, rollout, cut)?;
                children.push((o, count as u32, l0, u0));
            }
        } else {
            next.sort_by_key(|x| x.0);
            let mut i = 0;
            while i < next.len() {
                let o = next[i].0;
                let j = i + next[i..].partition_point(|x| x.0 == o);
                group.clear();
                group.extend(next[i..j].iter().map(|x| x.1));
                let (l0, u0) = self.evaluate(group, depth + 1, rollout, cut)?;
                children.push((o, (j - i) as u32, l0, u0));
                i = j;
            }
        }
        Some(Expansion {
            action: a,
            reward: reward * self.discount_pow[depth] * self.inv_k,
            children,
        })
    }
}
