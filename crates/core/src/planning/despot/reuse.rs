//! Subtree reuse: the next decision keeps the last decision's subtree under the executed
//! action and the observation ([`DespotConfig::reuse_min`]).

use super::Despot;
use crate::error::Result;
use crate::planning::belief::Belief;
use crate::planning::pomdp::{check_action, check_obs, Obs};
use crate::planning::tree::VNodeId;
use rand::Rng;
use std::time::Instant;

impl Despot {
    /// The decision after `action` was executed and `obs` received, `belief` being the
    /// updated belief. With [`DespotConfig::reuse_min`] set, the last decision's subtree
    /// under `(action, obs)` is kept when it was expanded and holds at least `reuse_min *
    /// K` scenarios: its scenarios (the last decision's that gave `obs`, each stepped with
    /// its own random number, so a sample of the updated belief under the model) stay the
    /// new root's, its nodes keep their bounds (rescaled to the new root's weight, see
    /// [`Tree::copy_subtree`]) and the search goes on growing it; `belief` then only names
    /// the model. The kept nodes' values were computed to the last decision's horizon, one
    /// step short of a new tree's (D - 1 from the new root, against D for the nodes this
    /// search adds): at most `gamma^(D-1)` of a scenario's reward range, 1 % of it at
    /// gamma = 0.95, D = 90. Otherwise (and after an interleaved decision) as
    /// [`Despot::plan_since`].
    pub fn plan_after(
        &mut self,
        start: Instant,
        action: usize,
        obs: Obs,
        belief: &dyn Belief,
        interrupt: &dyn Fn() -> bool,
    ) -> Result<usize> {
        check_action(self.model.as_ref(), "action", action)?;
        check_obs(self.model.as_ref(), "obs", obs)?;
        belief.check_model(self.model.as_ref())?;
        let Some(kept) = self.kept_child(action, obs) else {
            return self.plan_since(start, belief, interrupt);
        };
        self.pending = None;
        let old = self
            .released
            .take()
            .expect("kept_child found the last tree");
        let mut tree = self.spare.take().unwrap_or_default();
        let v = old.v(kept);
        let inv_k = 1.0 / v.count as f64;
        let weight = self.released_inv_k * self.model.discount().powi(v.depth as i32);
        old.copy_subtree(kept, inv_k / weight, self.config.lambda, &mut tree);
        self.spare = Some(old);
        // The kept nodes' random numbers move up one depth; the deepest row is new.
        let (k, depth) = (self.config.k, self.config.depth);
        let mut streams = std::mem::take(&mut self.streams);
        streams.copy_within(k.., 0);
        for x in &mut streams[depth * k..] {
            *x = self.rng.gen::<f64>();
        }
        let searched = self.grow(tree, None, streams, inv_k, None, start, interrupt)?;
        Ok(self.decide(start, searched))
    }

    /// The last plain decision's root child under `(action, obs)`, when `reuse_min` allows
    /// keeping it: expanded, and holding at least `reuse_min * K` scenarios.
    pub(super) fn kept_child(&self, action: usize, obs: Obs) -> Option<VNodeId> {
        let min = self.config.reuse_min?;
        let tree = self.released.as_ref()?;
        if tree.vnodes.is_empty() {
            return None;
        }
        let q = tree
            .actions_of(VNodeId(0))
            .find(|&q| tree.q(q).action == action)?;
        let c = tree.child_by_obs(q, obs)?;
        let v = tree.v(c);
        (!v.children.is_empty() && v.count as f64 >= min * self.config.k as f64).then_some(c)
    }
}
