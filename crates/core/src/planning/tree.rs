//! The DESPOT tree as an arena: belief nodes ([`VNode`]) and action nodes ([`QNode`]) in two
//! `Vec`s addressed by `u32` newtype indices, and every node's scenarios in a third.
//!
//! Node values are stored weighted as in Ye et al. (2017): a node at depth d holding the
//! scenarios Phi_b carries `|Phi_b| / K * gamma^d` times its per-scenario values, so a
//! parent's value is its reward plus the plain sum of its children's.
//!
//! Nodes own no heap memory: a node's scenarios and children are spans of the arenas (an
//! expansion adds a node's action children one after another, and each action child's
//! belief children one after another, so both are contiguous). A search's tree of 10^5
//! nodes is then three allocations instead of two or three per node: clearing it for the
//! next decision is free and keeps its capacity, where dropping the nodes one by one took
//! tens of milliseconds of a 0.3 s decision on one thread.
//!
//! Only the root's and the expanded nodes' scenarios are stored. Most nodes stay leaves (on
//! RockSample(7, 8) about one in fifteen is ever expanded), and storing every leaf's
//! scenarios wrote about 120 MB a 0.3 s decision, copied on the search's one coordinating
//! thread; a leaf keeps their number, and the search simulates them again from its parent's
//! when it expands the leaf (`Search::scenarios` in `despot/nodes.rs`).

use super::pomdp::Obs;
pub use super::pomdp::Particle;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct VNodeId(pub u32);
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct QNodeId(pub u32);

/// `len` consecutive entries of an arena from `start`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Span {
    pub start: usize,
    pub len: u32,
}

impl Span {
    #[inline]
    pub fn range(self) -> std::ops::Range<usize> {
        self.start..self.start + self.len as usize
    }
    #[inline]
    pub fn is_empty(self) -> bool {
        self.len == 0
    }
}

#[derive(Debug, Clone)]
pub struct VNode {
    pub parent: Option<QNodeId>,
    /// The observation on the edge from the parent (0 at the root).
    pub obs: Obs,
    pub depth: u32,
    /// |Phi_b|, the number of scenarios at b.
    pub count: u32,
    /// Phi_b in `Tree::particles` once stored (the root's, an expanded node's); empty before.
    pub particles: Span,
    /// l_0(b): weighted default-policy value.
    pub default_value: f64,
    /// l(b), u(b): weighted lower and upper bounds on the optimal value.
    pub lower: f64,
    pub upper: f64,
    /// mu(b): weighted regularised value (RWDU) lower bound, lambda charged per policy node.
    pub mu: f64,
    /// The action children in `Tree::qnodes`.
    pub children: Span,
    /// Made a default-policy leaf (depth D reached or pruned): bounds fixed at l_0.
    pub is_default: bool,
}

#[derive(Debug, Clone)]
pub struct QNode {
    pub parent: VNodeId,
    pub action: usize,
    /// Weighted immediate reward `sum_phi gamma^d R(s_phi, a) / K`.
    pub reward: f64,
    /// The belief children in `Tree::vnodes`.
    pub children: Span,
    pub lower: f64,
    pub upper: f64,
    pub mu: f64,
}

#[derive(Debug, Clone, Default)]
pub struct Tree {
    pub vnodes: Vec<VNode>,
    pub qnodes: Vec<QNode>,
    pub particles: Vec<Particle>,
}

impl Tree {
    /// Empty the tree for the next search, keeping its memory.
    pub fn clear(&mut self) {
        self.vnodes.clear();
        self.qnodes.clear();
        self.particles.clear();
    }
    /// Store a node's scenarios.
    pub fn add_particles(&mut self, p: &[Particle]) -> Span {
        let start = self.particles.len();
        self.particles.extend_from_slice(p);
        Span {
            start,
            len: p.len() as u32,
        }
    }
    pub fn add_v(&mut self, node: VNode) -> VNodeId {
        self.vnodes.push(node);
        VNodeId(self.vnodes.len() as u32 - 1)
    }
    pub fn add_q(&mut self, node: QNode) -> QNodeId {
        self.qnodes.push(node);
        QNodeId(self.qnodes.len() as u32 - 1)
    }
    #[inline]
    pub fn v(&self, id: VNodeId) -> &VNode {
        &self.vnodes[id.0 as usize]
    }
    #[inline]
    pub fn v_mut(&mut self, id: VNodeId) -> &mut VNode {
        &mut self.vnodes[id.0 as usize]
    }
    #[inline]
    pub fn q(&self, id: QNodeId) -> &QNode {
        &self.qnodes[id.0 as usize]
    }
    #[inline]
    pub fn q_mut(&mut self, id: QNodeId) -> &mut QNode {
        &mut self.qnodes[id.0 as usize]
    }
    /// The scenarios of `b`.
    #[inline]
    pub fn particles_of(&self, b: VNodeId) -> &[Particle] {
        &self.particles[self.v(b).particles.range()]
    }
    /// The action children of `b`, in the order they were added.
    #[inline]
    pub fn actions_of(&self, b: VNodeId) -> impl Iterator<Item = QNodeId> + Clone {
        self.v(b).children.range().map(|i| QNodeId(i as u32))
    }
    /// The belief children of `q`, in the order they were added.
    #[inline]
    pub fn beliefs_of(&self, q: QNodeId) -> impl Iterator<Item = VNodeId> + Clone {
        self.q(q).children.range().map(|i| VNodeId(i as u32))
    }
    /// The child of action node `q` reached by `obs`.
    pub fn child_by_obs(&self, q: QNodeId, obs: Obs) -> Option<VNodeId> {
        self.beliefs_of(q).find(|&c| self.v(c).obs == obs)
    }
    /// Copy the subtree under `b` into `out` (emptied first) as a tree of its own: `b`
    /// becomes the root at depth 0, every node moves up by `b`'s depth, and every weighted
    /// value (rewards, bounds, default values) is multiplied by `scale`, the ratio of the
    /// new root's weight to `b`'s (Ye et al. 2017 weigh a node's values by
    /// `|Phi_b| / K * gamma^d`; the new root weighs 1). Nodes go in breadth-first order, so
    /// children stay contiguous and after their parents; the regularised values `mu`, which
    /// charge lambda per node and so do not scale, are then recomputed from the leaves.
    /// Stored scenarios are copied; `b`'s must be stored (it was expanded).
    pub fn copy_subtree(&self, b: VNodeId, scale: f64, lambda: f64, out: &mut Tree) {
        out.clear();
        let d0 = self.v(b).depth;
        let copy_v = |out: &mut Tree, old: &VNode, parent: Option<QNodeId>| {
            let particles = if old.particles.is_empty() {
                Span::default()
            } else {
                out.add_particles(&self.particles[old.particles.range()])
            };
            out.add_v(VNode {
                parent,
                obs: if parent.is_none() { 0 } else { old.obs },
                depth: old.depth - d0,
                count: old.count,
                particles,
                default_value: old.default_value * scale,
                lower: old.lower * scale,
                upper: old.upper * scale,
                mu: old.default_value * scale,
                children: Span::default(),
                is_default: old.is_default,
            })
        };
        debug_assert!(!self.v(b).particles.is_empty() || self.v(b).children.is_empty());
        copy_v(out, self.v(b), None);
        // (old node, its copy), in breadth-first order.
        let mut queue = std::collections::VecDeque::from([(b, VNodeId(0))]);
        while let Some((old, new)) = queue.pop_front() {
            let first_q = out.qnodes.len();
            for q in self.actions_of(old) {
                let oq = self.q(q);
                out.add_q(QNode {
                    parent: new,
                    action: oq.action,
                    reward: oq.reward * scale,
                    children: Span::default(),
                    lower: oq.lower * scale,
                    upper: oq.upper * scale,
                    mu: 0.0,
                });
            }
            out.v_mut(new).children = Span {
                start: first_q,
                len: (out.qnodes.len() - first_q) as u32,
            };
            for (i, q) in self.actions_of(old).enumerate() {
                let nq = QNodeId((first_q + i) as u32);
                let first_v = out.vnodes.len();
                for c in self.beliefs_of(q) {
                    let id = copy_v(out, self.v(c), Some(nq));
                    queue.push_back((c, id));
                }
                out.q_mut(nq).children = Span {
                    start: first_v,
                    len: (out.vnodes.len() - first_v) as u32,
                };
            }
        }
        // Children come after their parents: one backward pass recomputes every value.
        for v in (0..out.vnodes.len()).rev() {
            let v = VNodeId(v as u32);
            for q in out.actions_of(v) {
                out.refresh_q(q, lambda);
            }
            out.refresh_v(v);
        }
    }

    /// Recompute `q` from its children.
    pub fn refresh_q(&mut self, q: QNodeId, lambda: f64) {
        let (mut lo, mut up, mut mu) = (0.0, 0.0, 0.0);
        for v in &self.vnodes[self.q(q).children.range()] {
            lo += v.lower;
            up += v.upper;
            mu += v.mu;
        }
        let node = self.q_mut(q);
        node.lower = node.reward + lo;
        node.upper = node.reward + up;
        node.mu = node.reward - lambda + mu;
    }
    /// Recompute `v` from its action children (Bellman backup on the bounds).
    pub fn refresh_v(&mut self, v: VNodeId) {
        let node = self.v(v);
        if node.is_default || node.children.is_empty() {
            return;
        }
        let l0 = node.default_value;
        let (mut lo, mut up, mut mu) = (l0, f64::NEG_INFINITY, l0);
        for qn in &self.qnodes[node.children.range()] {
            lo = lo.max(qn.lower);
            up = up.max(qn.upper);
            mu = mu.max(qn.mu);
        }
        let node = self.v_mut(v);
        node.lower = lo;
        node.upper = up.max(lo);
        node.mu = mu;
    }
}
