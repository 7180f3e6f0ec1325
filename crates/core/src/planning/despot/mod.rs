//! Anytime R-DESPOT (Ye, Somani, Hsu & Lee, JAIR 2017, Alg. 1-3; thesis Sec. 5.5.1) and
//! the interleaved variant of thesis Sec. 5.5.2.
//!
//! A search samples K scenarios from the belief (a start state plus one random number per
//! depth, drawn from the planner's seeded generator), then runs trials until the root gap
//! `u(b0) - l(b0)` is at most `epsilon_0`, the time budget is spent or the trial cap is hit.
//! A trial descends along the action with the largest upper bound and the observation
//! child with the largest excess uncertainty `E(b) = u(b) - l(b) - xi |Phi_b|/K (u(b0) -
//! l(b0))`, expanding leaves (one child per observation, scenarios grouped by it), until
//! depth D, E(b) <= 0 or the node is pruned, then backs up the bounds to the root. The
//! action returned maximises the regularised value mu (lambda charged per policy node).
//!
//! One idea a file: `config.rs` (the options and their one check), `search.rs` (the search
//! loop and the action returned), `nodes.rs` (the tree work of a trial: expand, prune,
//! backup), `rollout.rs` (a new node's bounds: default-policy rollouts, the upper bound),
//! `expand.rs` (simulating one action from a node), `parallel.rs` (parallel rounds),
//! `reuse.rs` (keeping the executed subtree), `interleave.rs` (Sec. 5.5.2), `margin.rs`
//! (the adaptive time margin); the arena itself is `planning/tree.rs`.

mod config;
mod expand;
mod interleave;
mod margin;
mod nodes;
mod parallel;
mod reuse;
mod rollout;
mod search;
#[cfg(test)]
mod tests;

pub use config::{DespotConfig, MAX_DEPTH, MAX_SECONDS, MAX_STREAM_NUMBERS, MAX_THREADS};
pub use margin::{margin_rank, MARGIN_FACTOR, MARGIN_PRIOR, MARGIN_WINDOW};

use crate::error::{CoreError, Result};
use crate::planning::belief::Belief;
use crate::planning::bounds::{resolve, DefaultPolicy, UpperBound};
use crate::planning::pomdp::Pomdp;
use crate::planning::tree::{QNodeId, Tree, VNodeId};
use rand::SeedableRng;
use rand_pcg::Pcg64;
use search::best_action;
use std::sync::Arc;
use std::time::Instant;

/// Statistics of one search (one decision).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SearchStats {
    pub trials: u64,
    /// Deepest belief node reached.
    pub tree_depth: u32,
    pub num_vnodes: usize,
    /// u(b0), l(b0) at the end of the search (root weight 1, so unweighted values).
    pub root_upper: f64,
    pub root_lower: f64,
    pub gap: f64,
    /// Wall time of the decision: belief sampling, clearing the last tree, search.
    pub time_s: f64,
    /// Seconds the search stopped before the budget (see `DespotConfig::time_margin`).
    pub margin_s: f64,
    /// l_0(b0) > U(b0) at the root: the bounds are inconsistent for this belief.
    pub bounds_crossed: bool,
    /// Nodes whose initial upper bound fell below their default value (raised to it).
    pub crossed_nodes: u64,
    /// The decision grew the last decision's tree instead of a new one: interleaved mode
    /// (the tree grown during the previous action), or [`Despot::plan_after`] keeping the
    /// subtree under the executed action and the observation.
    pub reused_tree: bool,
}

/// The R-DESPOT planner: configuration plus the bounds resolved once.
pub struct Despot {
    model: Arc<dyn Pomdp>,
    config: DespotConfig,
    upper: UpperBound,
    default: DefaultPolicy,
    rng: Pcg64,
    last: Option<SearchStats>,
    pending: Option<(Tree, VNodeId, QNodeId, SearchStats)>,
    /// The last decision's tree, emptied and grown again by the next search (its arenas'
    /// memory is reused, not freed and taken again).
    released: Option<Tree>,
    /// The last search's random numbers (`Ctx::streams`), whose memory the next reuses.
    streams: Vec<f64>,
    /// A second tree's memory: the tree a kept subtree was copied from, or an interleaved
    /// decision's, so that `released` only ever holds a plain decision's tree (root at
    /// index 0, every action expanded), the one [`Despot::plan_after`] keeps from.
    spare: Option<Tree>,
    /// The weight of one scenario in `released` (`Ctx::inv_k`).
    released_inv_k: f64,
    /// Overruns past the search's own deadline of the last clock-ended decisions.
    overruns: std::collections::VecDeque<f64>,
    /// `config.threads` with 0 resolved to the number of cores.
    threads: usize,
}
impl Despot {
    /// `solve(config, model)`: validate the options and resolve the bounds once.
    pub fn new(
        model: Arc<dyn Pomdp>,
        config: DespotConfig,
        interrupt: &dyn Fn() -> bool,
    ) -> Result<Self> {
        config.validate()?;
        if model.num_actions() == 0 {
            return Err(CoreError::model("num_actions", "the action set is empty"));
        }
        let (upper, default) = resolve(
            model.as_ref(),
            &config.upper_bound,
            &config.default_policy,
            interrupt,
        )?;
        let rng = Pcg64::seed_from_u64(config.seed);
        let config_threads = config.threads;
        Ok(Despot {
            model,
            config,
            upper,
            default,
            rng,
            last: None,
            pending: None,
            released: None,
            streams: Vec::new(),
            spare: None,
            released_inv_k: 0.0,
            overruns: std::collections::VecDeque::with_capacity(MARGIN_WINDOW),
            threads: match config_threads {
                0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
                n => n,
            },
        })
    }

    pub fn config(&self) -> &DespotConfig {
        &self.config
    }
    pub fn model(&self) -> &Arc<dyn Pomdp> {
        &self.model
    }
    pub fn upper_bound(&self) -> &UpperBound {
        &self.upper
    }
    pub fn default_policy(&self) -> &DefaultPolicy {
        &self.default
    }
    /// Statistics of the last decision.
    pub fn last_stats(&self) -> Option<&SearchStats> {
        self.last.as_ref()
    }

    /// The root's actions after the last plain decision ([`Despot::plan`],
    /// [`Despot::plan_after`]): `(action, l, u)` of every expanded root action, its lower
    /// and upper bounds at the end of the search (the root's weight is 1, so these are
    /// unweighted values, comparable with the root's `l(b0)`, `u(b0)`). `None` before the
    /// first plain decision. Why a message was or was not said (thesis Ch. 6).
    pub fn root_action_values(&self) -> Option<Vec<(usize, f64, f64)>> {
        let tree = self.released.as_ref()?;
        if tree.vnodes.is_empty() {
            return None;
        }
        Some(
            tree.actions_of(VNodeId(0))
                .map(|q| {
                    let n = tree.q(q);
                    (n.action, n.lower, n.upper)
                })
                .collect(),
        )
    }

    /// Search from `belief` and return the best action.
    pub fn plan(&mut self, belief: &dyn Belief, interrupt: &dyn Fn() -> bool) -> Result<usize> {
        self.plan_since(Instant::now(), belief, interrupt)
    }

    /// [`Despot::plan`] with the time budget counted from `start`, when the caller asked
    /// for the decision: a binding's own work before the search (reading the belief) then
    /// counts against the budget, and its overruns teach the adaptive margin.
    pub fn plan_since(
        &mut self,
        start: Instant,
        belief: &dyn Belief,
        interrupt: &dyn Fn() -> bool,
    ) -> Result<usize> {
        self.pending = None;
        let searched = self.search(belief, None, start, interrupt)?;
        Ok(self.decide(start, searched))
    }

    /// Close a plain decision begun at `start` on its searched tree: the best action, the
    /// tree kept for the next decision's memory (or subtree), the statistics.
    fn decide(&mut self, start: Instant, searched: (Tree, VNodeId, SearchStats, bool)) -> usize {
        let (tree, root, mut stats, hit) = searched;
        let a = best_action(&tree, root, self.model.as_ref(), &self.default);
        self.released = Some(tree);
        self.finish(start, hit, &mut stats);
        self.last = Some(stats);
        a
    }
}
