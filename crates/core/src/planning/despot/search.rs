//! The search loop: scenarios sampled from the belief, trials until the gap, the trial cap
//! or the clock stops them (Ye et al. 2017, Alg. 1), and the action returned.

use super::rollout::{past, Ctx};
use super::{Despot, SearchStats};
use crate::error::{CoreError, Result};
use crate::planning::belief::Belief;
use crate::planning::bounds::DefaultPolicy;
use crate::planning::pomdp::{Pomdp, State};
use crate::planning::tree::{Particle, QNode, QNodeId, Tree, VNodeId};
use rand::{Rng, RngCore, SeedableRng};
use rand_pcg::Pcg64;
use std::time::Instant;

pub(super) struct Search<'a> {
    pub(super) ctx: &'a Ctx<'a>,
    /// Search threads; above 1, that many trials run at once (see `run_parallel`).
    pub(super) threads: usize,
    pub(super) tree: Tree,
    pub(super) root_action: Option<usize>,
    pub(super) stats: SearchStats,
    /// When the search must stop (`finish` times the whole decision).
    pub(super) deadline: Option<Instant>,
    /// The search ended because the deadline passed (not the gap, the trial cap or D).
    pub(super) hit_deadline: bool,
}
impl<'a> Search<'a> {
    pub(super) fn trial(&mut self, root: VNodeId) {
        let mut b = root;
        loop {
            let root_gap = {
                let r = self.tree.v(root);
                r.upper - r.lower
            };
            let v = self.tree.v(b);
            if v.depth as usize >= self.ctx.cfg.depth {
                self.make_default(b);
                break;
            }
            // The root is always explored (its excess is (1 - xi) times the gap, zero at xi = 1).
            if v.is_default || (b != root && self.excess(b, root_gap) <= 0.0) || self.prune(b) {
                break;
            }
            // Past the deadline a trial expands nothing more (the root excepted, so that a
            // decision always has one level of look-ahead).
            if b != root && self.deadline.is_some_and(|d| Instant::now() >= d) {
                break;
            }
            if self.tree.v(b).children.is_empty() && !self.expand(b) {
                break; // the deadline passed during this expansion
            }
            let Some(q) = self.best_q(b, |q| q.upper) else {
                break;
            };
            let next = self.tree.beliefs_of(q).max_by(|&x, &y| {
                self.excess(x, root_gap)
                    .total_cmp(&self.excess(y, root_gap))
            });
            match next {
                Some(c) => b = c,
                None => break, // every scenario terminated under this action
            }
        }
        self.backup(b);
    }

    pub(super) fn best_q(&self, b: VNodeId, key: impl Fn(&QNode) -> f64) -> Option<QNodeId> {
        let mut best: Option<(QNodeId, f64)> = None;
        for q in self.tree.actions_of(b) {
            let k = key(self.tree.q(q));
            if !matches!(best, Some((_, bk)) if k <= bk) {
                best = Some((q, k));
            }
        }
        best.map(|x| x.0)
    }

    pub(super) fn run(&mut self, root: VNodeId, interrupt: &dyn Fn() -> bool) -> Result<()> {
        if self.threads > 1 {
            self.run_parallel(root, interrupt)?;
            self.close(root);
            return Ok(());
        }
        loop {
            let r = self.tree.v(root);
            if r.upper - r.lower <= self.ctx.cfg.epsilon_0 || r.is_default {
                break;
            }
            if self
                .ctx
                .cfg
                .max_trials
                .is_some_and(|m| self.stats.trials >= m)
            {
                break;
            }
            if past(self.deadline) {
                self.hit_deadline = true;
                break;
            }
            if self.stats.trials % 32 == 31 && interrupt() {
                return Err(CoreError::Interrupted);
            }
            self.trial(root);
            self.stats.trials += 1;
        }
        self.close(root);
        Ok(())
    }

    /// The root's statistics at the end of a search.
    pub(super) fn close(&mut self, root: VNodeId) {
        let r = self.tree.v(root);
        self.stats.root_upper = r.upper;
        self.stats.root_lower = r.lower;
        self.stats.gap = r.upper - r.lower;
        self.stats.num_vnodes = self.tree.vnodes.len();
    }
}

/// The action R-DESPOT takes at belief node `b`: the action child with the largest
/// regularised value mu (ties by the lower bound), or the default policy's action when `b`
/// was never expanded or the default policy's value is at least as good.
pub(super) fn best_action(
    tree: &Tree,
    b: VNodeId,
    model: &dyn Pomdp,
    default: &DefaultPolicy,
) -> usize {
    let v = tree.v(b);
    let mut best: Option<(usize, f64, f64)> = None;
    for q in tree.actions_of(b) {
        let qn = tree.q(q);
        let better = match best {
            None => true,
            Some((_, mu, lo)) => qn.mu > mu || (qn.mu == mu && qn.lower > lo),
        };
        if better {
            best = Some((qn.action, qn.mu, qn.lower));
        }
    }
    match best {
        Some((a, mu, _)) if mu >= v.default_value || v.count == 0 => a,
        _ => {
            let states: Vec<State> = tree.particles_of(b).iter().map(|p| p.state).collect();
            if states.is_empty() {
                0
            } else {
                default.action(model, &states)
            }
        }
    }
}
impl Despot {
    /// Returns the tree, its root, the statistics and whether the clock ended the search.
    pub(super) fn search(
        &mut self,
        belief: &dyn Belief,
        root_action: Option<usize>,
        start: Instant,
        interrupt: &dyn Fn() -> bool,
    ) -> Result<(Tree, VNodeId, SearchStats, bool)> {
        let mut tree = self
            .released
            .take()
            .or_else(|| self.spare.take())
            .unwrap_or_default();
        tree.clear();
        let model = self.model.as_ref();
        let cfg = &self.config;
        belief.check_model(model)?;
        let states = belief.sample(model, cfg.k, &mut self.rng);
        if states.len() != cfg.k {
            return Err(CoreError::data(
                "belief",
                "does not fit the model (no states drawn)",
            ));
        }
        if let Some(s) = states.iter().find(|&&s| !model.contains_state(s)) {
            return Err(CoreError::data(
                "belief",
                format!("holds {s}, not a state of {}", model.name()),
            ));
        }
        let width = cfg.depth + 1;
        // One generator per scenario (as before), stored depth-major, in the last search's
        // memory. The size was capped by `validate`; reserve rather than abort should
        // memory still run out.
        let n = cfg.k * width;
        let mut streams = std::mem::take(&mut self.streams);
        streams.clear();
        streams.try_reserve_exact(n).map_err(|_| {
            CoreError::config(
                "K",
                format!("cannot allocate the {n} random numbers of K * (D + 1)"),
            )
        })?;
        streams.resize(n, 0.0);
        for scenario in 0..cfg.k {
            let mut r = Pcg64::seed_from_u64(self.rng.next_u64());
            for d in 0..width {
                streams[d * cfg.k + scenario] = r.gen::<f64>();
            }
        }
        let particles: Vec<Particle> = states
            .into_iter()
            .enumerate()
            .filter(|(_, st)| !model.is_terminal(*st))
            .map(|(i, state)| Particle {
                scenario: i as u32,
                state,
            })
            .collect();
        let inv_k = 1.0 / cfg.k as f64;
        self.grow(
            tree,
            Some(&particles),
            streams,
            inv_k,
            root_action,
            start,
            interrupt,
        )
    }

    /// Search on `tree` until the budget, the trial cap or the gap stops it: from a new
    /// root holding the `fresh` scenarios, or (`None`) from the tree's root, kept from the
    /// last decision by [`Despot::plan_after`]. `inv_k` is the weight of one scenario
    /// (`1 / K` for a fresh root, `1 / |Phi|` for a kept one, so the root weighs 1).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn grow(
        &mut self,
        tree: Tree,
        fresh: Option<&[Particle]>,
        streams: Vec<f64>,
        inv_k: f64,
        root_action: Option<usize>,
        start: Instant,
        interrupt: &dyn Fn() -> bool,
    ) -> Result<(Tree, VNodeId, SearchStats, bool)> {
        let margin = self.margin();
        let model = self.model.as_ref();
        let cfg = &self.config;
        let g = model.discount();
        let width = cfg.depth + 1;
        let discount_pow = (0..=width).map(|d| g.powi(d as i32)).collect();
        let ctx = Ctx {
            model,
            cfg,
            upper: &self.upper,
            default: &self.default,
            streams,
            discount_pow,
            inv_k,
        };
        let mut s = Search {
            ctx: &ctx,
            threads: self.threads,
            tree,
            root_action,
            stats: SearchStats {
                margin_s: margin,
                reused_tree: fresh.is_none(),
                ..SearchStats::default()
            },
            deadline: cfg.time_budget.map(|t| {
                // Both are validated (0 <= margin < t <= MAX_SECONDS), so the conversion and
                // the sum hold; were they to fail, the search stops at once.
                std::time::Duration::try_from_secs_f64((t - margin).max(0.0))
                    .ok()
                    .and_then(|d| start.checked_add(d))
                    .unwrap_or(start)
            }),
            hit_deadline: false,
        };
        let root = match fresh {
            Some(particles) => s.new_root(particles),
            None => VNodeId(0),
        };
        s.run(root, interrupt)?;
        let (tree, stats, hit) = (s.tree, s.stats, s.hit_deadline);
        self.streams = ctx.streams;
        self.released_inv_k = inv_k;
        Ok((tree, root, stats, hit))
    }
}
