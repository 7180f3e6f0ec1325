//! The search's tree work: new roots, a leaf's scenarios rebuilt, expansions entered,
//! excess uncertainty, PRUNE and the backup of the bounds (Ye et al. 2017, Alg. 2-3).

use super::expand::Expansion;
use super::rollout::Scratch;
use super::search::Search;
use crate::planning::pomdp::Obs;
use crate::planning::tree::{Particle, QNode, QNodeId, Span, VNode, VNodeId};
use std::time::Instant;

impl<'a> Search<'a> {
    pub(super) fn new_root(&mut self, particles: &[Particle]) -> VNodeId {
        let (l0, u0) = self
            .ctx
            .evaluate(particles, 0, &mut Scratch::default(), None)
            .expect("no deadline");
        let root = self.insert_vnode(None, 0, 0, particles.len() as u32, l0, u0);
        self.tree.v_mut(root).particles = self.tree.add_particles(particles);
        root
    }

    /// The scenarios of `b`, stored in the tree's arena. A leaf holds only their number
    /// (see `tree.rs`): its parent's scenarios are stepped again with the parent's action
    /// and those that give b's observation kept. Steps are deterministic in the scenario's
    /// random number, so these are the states, in the order, that the expansion creating b
    /// simulated; it costs one step per scenario of the parent, against the expansion's one
    /// per scenario and action plus the children's bounds.
    pub(super) fn scenarios(&mut self, b: VNodeId) -> Span {
        let v = self.tree.v(b);
        if v.count == 0 || !v.particles.is_empty() {
            return v.particles;
        }
        let (count, obs) = (v.count, v.obs);
        let q = v.parent.expect("the root's scenarios are stored");
        let (p, a) = (self.tree.q(q).parent, self.tree.q(q).action);
        let (from, depth) = (self.tree.v(p).particles, self.tree.v(p).depth as usize);
        let start = self.tree.particles.len();
        for i in from.range() {
            let x = self.tree.particles[i];
            let st = self
                .ctx
                .model
                .step(x.state, a, self.ctx.u(x.scenario, depth));
            if !st.terminal && st.obs == obs {
                self.tree.particles.push(Particle {
                    scenario: x.scenario,
                    state: st.next,
                });
            }
        }
        let span = Span {
            start,
            len: (self.tree.particles.len() - start) as u32,
        };
        debug_assert_eq!(span.len, count, "the model's step is not deterministic");
        self.tree.v_mut(b).particles = span;
        span
    }

    pub(super) fn insert_vnode(
        &mut self,
        parent: Option<QNodeId>,
        obs: Obs,
        depth: u32,
        count: u32,
        l0: f64,
        u0: f64,
    ) -> VNodeId {
        if u0 < l0 - 1e-9 * (1.0 + l0.abs()) {
            self.stats.crossed_nodes += 1;
            self.stats.bounds_crossed |= depth == 0;
        }
        self.stats.tree_depth = self.stats.tree_depth.max(depth);
        self.tree.add_v(VNode {
            parent,
            obs,
            depth,
            count,
            particles: Span::default(),
            default_value: l0,
            lower: l0,
            upper: u0.max(l0),
            mu: l0,
            children: Span::default(),
            is_default: depth as usize >= self.ctx.cfg.depth,
        })
    }

    /// Expand `b` with every action (the root's given action in interleaved mode). Returns
    /// false, leaving `b` a leaf, when the deadline passed during the rollouts; the root is
    /// always expanded in full so that a decision has one level of look-ahead.
    pub(super) fn expand(&mut self, b: VNodeId) -> bool {
        let (actions, depth, cut) = self.expansion_of(b);
        let span = self.scenarios(b);
        let particles = &self.tree.particles[span.range()];
        let expansions: Option<Vec<Expansion>> = actions
            .map(|a| self.ctx.simulate(particles, a, depth, cut))
            .collect();
        match expansions {
            Some(e) => {
                self.insert_expansions(b, &e);
                true
            }
            None => false,
        }
    }

    /// The actions an expansion of `b` simulates (the root's given action in interleaved
    /// mode), its depth and its deadline (none at the root).
    pub(super) fn expansion_of(
        &self,
        b: VNodeId,
    ) -> (std::ops::Range<usize>, usize, Option<Instant>) {
        let v = self.tree.v(b);
        let is_root = v.parent.is_none();
        let actions = match (self.root_action, is_root) {
            (Some(a), true) => a..a + 1,
            _ => 0..self.ctx.model.num_actions(),
        };
        let cut = if is_root { None } else { self.deadline };
        (actions, v.depth as usize, cut)
    }

    pub(super) fn insert_expansions<'e>(
        &mut self,
        b: VNodeId,
        expansions: impl IntoIterator<Item = &'e Expansion>,
    ) {
        let depth = self.tree.v(b).depth;
        let first_q = self.tree.qnodes.len();
        for e in expansions {
            let q = self.tree.add_q(QNode {
                parent: b,
                action: e.action,
                reward: e.reward,
                children: Span {
                    start: self.tree.vnodes.len(),
                    len: e.children.as_slice().len() as u32,
                },
                lower: 0.0,
                upper: 0.0,
                mu: 0.0,
            });
            for &(o, count, l0, u0) in e.children.as_slice() {
                self.insert_vnode(Some(q), o, depth + 1, count, l0, u0);
            }
            self.tree.refresh_q(q, self.ctx.cfg.lambda);
        }
        self.tree.v_mut(b).children = Span {
            start: first_q,
            len: (self.tree.qnodes.len() - first_q) as u32,
        };
        self.tree.refresh_v(b);
    }

    pub(super) fn weight(&self, b: VNodeId) -> f64 {
        self.tree.v(b).count as f64 * self.ctx.inv_k
    }

    pub(super) fn excess(&self, b: VNodeId, root_gap: f64) -> f64 {
        let v = self.tree.v(b);
        (v.upper - v.lower) - self.ctx.cfg.xi * self.weight(b) * root_gap
    }

    pub(super) fn make_default(&mut self, b: VNodeId) {
        let v = self.tree.v_mut(b);
        v.is_default = true;
        v.lower = v.default_value;
        v.upper = v.default_value;
        v.mu = v.default_value;
    }

    /// Ye et al. 2017, PRUNE: b is blocked when some ancestor y (b included) cannot beat its
    /// default policy even with a policy subtree reaching b: `u(y) - l_0(y) <= lambda * n`,
    /// n the number of belief nodes from y to b.
    pub(super) fn prune(&mut self, b: VNodeId) -> bool {
        let depth_b = self.tree.v(b).depth;
        let mut y = b;
        loop {
            let v = self.tree.v(y);
            let n = (depth_b - v.depth + 1) as f64;
            if v.upper - v.default_value <= self.ctx.cfg.lambda * n && self.ctx.cfg.lambda > 0.0 {
                self.make_default(b);
                return true;
            }
            match v.parent {
                Some(q) => y = self.tree.q(q).parent,
                None => return false,
            }
        }
    }

    pub(super) fn backup(&mut self, mut b: VNodeId) {
        loop {
            self.tree.refresh_v(b);
            match self.tree.v(b).parent {
                Some(q) => {
                    self.tree.refresh_q(q, self.ctx.cfg.lambda);
                    b = self.tree.q(q).parent;
                }
                None => return,
            }
        }
    }
}
