//! Interleaved planning (thesis Sec. 5.5.2): the tree grows while an action executes, and
//! the next action is read from it once the observation arrives.

use super::search::best_action;
use super::Despot;
use crate::error::Result;
use crate::planning::belief::Belief;
use crate::planning::pomdp::{check_action, check_obs, Obs};
use std::time::Instant;

impl Despot {
    /// Interleaved planning (thesis Sec. 5.5.2), first half: while `action` executes from
    /// `belief`, grow a tree whose root is expanded with `action` only.
    pub fn plan_during(
        &mut self,
        belief: &dyn Belief,
        action: usize,
        interrupt: &dyn Fn() -> bool,
    ) -> Result<()> {
        check_action(self.model.as_ref(), "action", action)?;
        let start = Instant::now();
        let (tree, root, mut stats, hit) = self.search(belief, Some(action), start, interrupt)?;
        self.finish(start, hit, &mut stats);
        // No trial ran: no child to reuse, `action_after` will search afresh.
        let q = tree.actions_of(root).next();
        self.pending = q.map(|q| (tree, root, q, stats));
        Ok(())
    }

    /// Interleaved planning, second half: `obs` arrived (and `belief` is the updated belief).
    /// Take the best action of the root child matching `obs`; when there is no such expanded
    /// child, search afresh from `belief`.
    pub fn action_after(
        &mut self,
        obs: Obs,
        belief: &dyn Belief,
        interrupt: &dyn Fn() -> bool,
    ) -> Result<usize> {
        check_obs(self.model.as_ref(), "obs", obs)?;
        belief.check_model(self.model.as_ref())?;
        if let Some((tree, _root, q, mut stats)) = self.pending.take() {
            let reused = tree
                .child_by_obs(q, obs)
                .filter(|&c| !tree.v(c).children.is_empty())
                .map(|c| best_action(&tree, c, self.model.as_ref(), &self.default));
            self.spare = Some(tree);
            if let Some(a) = reused {
                stats.reused_tree = true;
                self.last = Some(stats);
                return Ok(a);
            }
        }
        self.plan(belief, interrupt)
    }
}
