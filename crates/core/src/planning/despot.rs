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

use super::belief::{Belief, MAX_PARTICLES};
use super::bounds::{resolve, DefaultPolicy, DefaultPolicySpec, UpperBound, UpperBoundSpec};
use super::pomdp::{
    check_action, check_obs, GroupPolicy, GroupRollout, GroupValue, Obs, Pomdp, State,
};
use super::tree::{Particle, QNode, QNodeId, Span, Tree, VNode, VNodeId};
use super::workers::with_team;
use crate::error::{CoreError, Result};
use rand::{Rng, RngCore, SeedableRng};
use rand_pcg::Pcg64;
use std::sync::Arc;
use std::time::Instant;

/// Options of R-DESPOT, named as in the paper.
#[derive(Debug, Clone, PartialEq)]
pub struct DespotConfig {
    /// K: number of sampled scenarios.
    pub k: usize,
    /// D: maximum search (and rollout) depth.
    pub depth: usize,
    /// lambda: regularisation, charged per belief node of the policy.
    pub lambda: f64,
    /// epsilon_0: stop when the root gap is at most this.
    pub epsilon_0: f64,
    /// xi: fraction of the root gap a node must exceed to be explored, in (0, 1].
    pub xi: f64,
    /// Wall-clock seconds per decision (> 0); `None`: no time limit (needs `max_trials`).
    pub time_budget: Option<f64>,
    /// Cap on trials per decision; gives machine-independent searches.
    pub max_trials: Option<u64>,
    /// Seconds the search stops before `time_budget`, so that a decision (belief sampling,
    /// search, clearing the last tree) returns within the budget. `None`: adaptive,
    /// [`MARGIN_FACTOR`] times a high quantile of the overruns of the last [`MARGIN_WINDOW`] clock-ended
    /// decisions (see [`margin_rank`]), at most half the budget; [`MARGIN_PRIOR`] of the
    /// budget before the first.
    pub time_margin: Option<f64>,
    pub upper_bound: UpperBoundSpec,
    pub default_policy: DefaultPolicySpec,
    pub seed: u64,
    /// Search threads; 0: one per core. With more than one, that many trials run at once
    /// (their expansions in parallel, see `run_parallel`): the same seed, trial cap and
    /// thread count give the same decisions.
    pub threads: usize,
    /// Keep the last decision's subtree under the executed action and the observation
    /// ([`Despot::plan_after`]) when it holds at least this share of the K scenarios, in
    /// (0, 1]; `None`: every decision searches afresh from the belief.
    pub reuse_min: Option<f64>,
}

impl Default for DespotConfig {
    fn default() -> Self {
        DespotConfig {
            k: 500,
            depth: 90,
            lambda: 0.0,
            epsilon_0: 1e-3,
            xi: 0.95,
            time_budget: Some(0.3),
            max_trials: None,
            time_margin: None,
            upper_bound: UpperBoundSpec::Mdp,
            default_policy: DefaultPolicySpec::ModeMdp,
            seed: 0,
            threads: 1,
            reuse_min: None,
        }
    }
}

/// A number for a message: scientific notation when very large or small.
fn short(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// The deepest search allowed (D): 2^16 levels.
pub const MAX_DEPTH: usize = 1 << 16;
/// The most random numbers a search draws, `K * (D + 1)`: 2^26 (512 MiB).
pub const MAX_STREAM_NUMBERS: usize = 1 << 26;
/// The most search threads.
pub const MAX_THREADS: usize = 256;
/// The longest time budget or margin, in seconds (about 11.6 days).
pub const MAX_SECONDS: f64 = 1e6;

impl DespotConfig {
    /// The one check of the planner's options (each error `name: must ..., got value`):
    /// the Python package passes the numbers through unchecked and the binding maps the
    /// error to `InvalidConfigError` (`python/adacorl/planning/despot.py`).
    pub fn validate(&self) -> Result<()> {
        if self.k == 0 || self.k > MAX_PARTICLES {
            return Err(CoreError::config(
                "K",
                format!("must lie in 1..={MAX_PARTICLES}, got {}", self.k),
            ));
        }
        if self.depth == 0 || self.depth > MAX_DEPTH {
            return Err(CoreError::config(
                "D",
                format!("must lie in 1..={MAX_DEPTH}, got {}", self.depth),
            ));
        }
        if self.k.saturating_mul(self.depth + 1) > MAX_STREAM_NUMBERS {
            return Err(CoreError::config(
                "D",
                format!(
                    "K * (D + 1) = {} * {} random numbers a search exceed the maximum \
                     {MAX_STREAM_NUMBERS}; lower K or D",
                    self.k,
                    self.depth + 1
                ),
            ));
        }
        if !(self.lambda >= 0.0 && self.lambda.is_finite()) {
            return Err(CoreError::config(
                "lambda",
                format!("must be finite and >= 0, got {}", self.lambda),
            ));
        }
        if !(self.epsilon_0 >= 0.0 && self.epsilon_0.is_finite()) {
            return Err(CoreError::config(
                "epsilon_0",
                format!("must be finite and >= 0, got {}", self.epsilon_0),
            ));
        }
        if !(self.xi > 0.0 && self.xi <= 1.0) {
            return Err(CoreError::config(
                "xi",
                format!("must lie in (0, 1], got {}", self.xi),
            ));
        }
        match self.time_budget {
            Some(t) if !(t > 0.0 && t <= MAX_SECONDS) => {
                return Err(CoreError::config(
                    "time_budget",
                    format!("must lie in (0, {MAX_SECONDS:e}] seconds, got {}", short(t)),
                ))
            }
            None if self.max_trials.is_none() => {
                return Err(CoreError::config(
                    "time_budget",
                    "None needs max_trials to bound the search",
                ))
            }
            _ => {}
        }
        if let Some(m) = self.time_margin {
            let budget = self.time_budget.unwrap_or(MAX_SECONDS);
            if !(m >= 0.0 && m < budget) {
                return Err(CoreError::config(
                    "time_margin",
                    format!(
                        "must be >= 0 and below time_budget ({}), got {}",
                        short(budget),
                        short(m)
                    ),
                ));
            }
        }
        if self.max_trials == Some(0) {
            return Err(CoreError::config("max_trials", "must be >= 1, got 0"));
        }
        if let Some(r) = self.reuse_min {
            if !(r > 0.0 && r <= 1.0) {
                return Err(CoreError::config(
                    "reuse_min",
                    format!("must lie in (0, 1] (a share of K), got {}", short(r)),
                ));
            }
        }
        if self.threads > MAX_THREADS {
            return Err(CoreError::config(
                "threads",
                format!(
                    "must lie in 0..={MAX_THREADS} (0: one per core), got {}",
                    self.threads
                ),
            ));
        }
        Ok(())
    }
}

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

/// Decisions remembered by the adaptive time margin.
pub const MARGIN_WINDOW: usize = 512;

/// Which overrun of `n` remembered ones sets the margin: the `k`-th largest, `k = max(1,
/// (n + 1) / 256)`. A new decision's overrun exceeds the k-th largest of n exchangeable
/// ones with probability `k / (n + 1)`: at most 1/100 once n >= 99 and 1/256 once
/// n >= 255. Real overruns come in bursts (a loaded machine, a stalled virtual CPU), so
/// the target is well below the 1/100 that p99 needs; from 511 decisions on a single
/// outlier no longer sets the margin alone.
pub fn margin_rank(n: usize) -> usize {
    ((n + 1) / 256).max(1)
}

/// The adaptive margin is this multiple of the [`margin_rank`]-th largest overrun. Below
/// 511 decisions that overrun is the largest so far, and the first n decisions of even an
/// unchanging machine set about ln n new largest ones (about 6 in 500), each of them a
/// late decision at a factor of 1. On the benchmarks' machine (RockSample(7, 8), 0.3 s, a
/// spinning second core, 1,000 decisions) factor 1.5 left 1.2 % late and 2 left 0.4 %
/// (benchmarks/RESULTS.md); the price is the extra margin in search time, about 3 ms of
/// 0.3 s there (731 against 740 trials a decision).
pub const MARGIN_FACTOR: f64 = 2.0;

/// The adaptive margin, as a fraction of the budget, before any overrun was recorded: a
/// search stopped at the budget itself always returns a little after it.
pub const MARGIN_PRIOR: f64 = 0.01;

/// Up to this many distinct observations an expansion groups its scenarios by scanning for
/// each; beyond, by a stable sort.
const MAX_BUCKETS: usize = 8;

/// The outcome of simulating one action from a node, before it enters the tree.
struct Expansion {
    action: usize,
    reward: f64,
    /// Per observation child: the observation, its number of scenarios and `(l_0, u_0)`
    /// (the scenarios themselves are simulated again if the child is expanded).
    children: Children,
}

/// One child of an expansion: its observation, number of scenarios and `(l_0, u_0)`.
type Child = (Obs, u32, f64, f64);

/// Children an expansion keeps inline (more go to the heap).
const INLINE_CHILDREN: usize = 4;

/// An expansion's children, inline up to [`INLINE_CHILDREN`] (a step yields one to a few
/// observations), so that a result made on a helper thread allocates nothing: made on one
/// thread and freed on another, heap blocks went through glibc's arena locks, and a
/// 2-thread RockSample(7, 8) search spent a fifth of its time in their futex calls.
struct Children {
    inline: [Child; INLINE_CHILDREN],
    len: usize,
    /// All the children once there are more than `INLINE_CHILDREN` (then `inline` is unused).
    spill: Vec<Child>,
}

impl Children {
    fn new() -> Self {
        Children {
            inline: [(0, 0, 0.0, 0.0); INLINE_CHILDREN],
            len: 0,
            spill: Vec::new(),
        }
    }

    fn push(&mut self, c: Child) {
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

    fn as_slice(&self) -> &[Child] {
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
struct SimScratch {
    next: Vec<(Obs, Particle)>,
    seen: Vec<(Obs, usize)>,
    group: Vec<Particle>,
    rollout: Scratch,
}

thread_local! {
    static SIM_SCRATCH: std::cell::RefCell<SimScratch> = std::cell::RefCell::default();
}

/// Reusable buffers of the default-policy rollouts, one per thread of an expansion, so a
/// rollout allocates nothing per step.
#[derive(Default)]
struct Scratch {
    buf: Vec<(Obs, Particle)>,
    states: Vec<State>,
    mode: Vec<State>,
}

/// Check the clock every this many rollout depths (a clock read costs ~25 ns).
const CLOCK_EVERY: usize = 4;

/// What a search reads and never changes: the model, the options, the bounds and the
/// scenarios' random numbers. Expansions are pure functions of it and a node's scenarios,
/// so the threads of a parallel search share it.
struct Ctx<'a> {
    model: &'a dyn Pomdp,
    cfg: &'a DespotConfig,
    upper: &'a UpperBound,
    default: &'a DefaultPolicy,
    /// `streams[depth * K + scenario]` (depth-major: one step of a group reads neighbours).
    streams: Vec<f64>,
    discount_pow: Vec<f64>,
    inv_k: f64,
}

struct Search<'a> {
    ctx: &'a Ctx<'a>,
    /// Search threads; above 1, that many trials run at once (see `run_parallel`).
    threads: usize,
    tree: Tree,
    root_action: Option<usize>,
    stats: SearchStats,
    /// When the search must stop (`finish` times the whole decision).
    deadline: Option<Instant>,
    /// The search ended because the deadline passed (not the gap, the trial cap or D).
    hit_deadline: bool,
}

#[inline]
fn past(cut: Option<Instant>) -> bool {
    cut.is_some_and(|d| Instant::now() >= d)
}

impl<'a> Ctx<'a> {
    #[inline]
    fn u(&self, scenario: u32, depth: usize) -> f64 {
        self.streams[depth.min(self.cfg.depth) * self.cfg.k + scenario as usize]
    }

    /// Weighted value of the default policy run on `particles` from `depth` to D; `None`
    /// when the clock passed `cut` (the caller then drops the unfinished expansion).
    /// Belief-level policies (mode-MDP, fixed action): scenarios that share a history share
    /// the policy's decision (it maps beliefs to actions), so after each step they are
    /// regrouped by observation. Per-scenario policies run each scenario on its own.
    fn rollout(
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
    fn group_policy(&self) -> Option<GroupPolicy<'a>> {
        match self.default {
            DefaultPolicy::Fixed(a) => Some(GroupPolicy::Fixed(*a)),
            DefaultPolicy::ModeMdp(pi) => Some(GroupPolicy::Table(pi.as_slice())),
            DefaultPolicy::ModelModeMdp => Some(GroupPolicy::ModelMdp),
            _ => None,
        }
    }

    /// Each scenario follows the policy at its own state until a terminal state or D.
    fn rollout_per_scenario(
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
    fn rollout_in_place(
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
    fn evaluate(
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

    /// One action of an expansion: the weighted reward and, per observation, the child's
    /// scenarios and `(l_0, u_0)`; `None` past `cut`. Runs on this thread's buffers.
    fn simulate(
        &self,
        particles: &[Particle],
        a: usize,
        depth: usize,
        cut: Option<Instant>,
    ) -> Option<Expansion> {
        SIM_SCRATCH.with_borrow_mut(|scratch| self.simulate_with(particles, a, depth, cut, scratch))
    }

    fn simulate_with(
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

impl<'a> Search<'a> {
    fn new_root(&mut self, particles: &[Particle]) -> VNodeId {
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
    fn scenarios(&mut self, b: VNodeId) -> Span {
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

    fn insert_vnode(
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
    fn expand(&mut self, b: VNodeId) -> bool {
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
    fn expansion_of(&self, b: VNodeId) -> (std::ops::Range<usize>, usize, Option<Instant>) {
        let v = self.tree.v(b);
        let is_root = v.parent.is_none();
        let actions = match (self.root_action, is_root) {
            (Some(a), true) => a..a + 1,
            _ => 0..self.ctx.model.num_actions(),
        };
        let cut = if is_root { None } else { self.deadline };
        (actions, v.depth as usize, cut)
    }

    fn insert_expansions<'e>(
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

    fn weight(&self, b: VNodeId) -> f64 {
        self.tree.v(b).count as f64 * self.ctx.inv_k
    }

    fn excess(&self, b: VNodeId, root_gap: f64) -> f64 {
        let v = self.tree.v(b);
        (v.upper - v.lower) - self.ctx.cfg.xi * self.weight(b) * root_gap
    }

    fn make_default(&mut self, b: VNodeId) {
        let v = self.tree.v_mut(b);
        v.is_default = true;
        v.lower = v.default_value;
        v.upper = v.default_value;
        v.mu = v.default_value;
    }

    /// Ye et al. 2017, PRUNE: b is blocked when some ancestor y (b included) cannot beat its
    /// default policy even with a policy subtree reaching b: `u(y) - l_0(y) <= lambda * n`,
    /// n the number of belief nodes from y to b.
    fn prune(&mut self, b: VNodeId) -> bool {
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

    fn backup(&mut self, mut b: VNodeId) {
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

    fn trial(&mut self, root: VNodeId) {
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

    fn best_q(&self, b: VNodeId, key: impl Fn(&QNode) -> f64) -> Option<QNodeId> {
        let mut best: Option<(QNodeId, f64)> = None;
        for q in self.tree.actions_of(b) {
            let k = key(self.tree.q(q));
            if !matches!(best, Some((_, bk)) if k <= bk) {
                best = Some((q, k));
            }
        }
        best.map(|x| x.0)
    }

    fn run(&mut self, root: VNodeId, interrupt: &dyn Fn() -> bool) -> Result<()> {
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
    fn close(&mut self, root: VNodeId) {
        let r = self.tree.v(root);
        self.stats.root_upper = r.upper;
        self.stats.root_lower = r.lower;
        self.stats.gap = r.upper - r.lower;
        self.stats.num_vnodes = self.tree.vnodes.len();
    }

    /// Whether a new trial may start (the checks `run` makes before each trial); sets
    /// `hit_deadline` when the clock says no.
    fn may_start(&mut self, root: VNodeId, started: u64) -> bool {
        let r = self.tree.v(root);
        if r.upper - r.lower <= self.ctx.cfg.epsilon_0 || r.is_default {
            return false;
        }
        if self.ctx.cfg.max_trials.is_some_and(|m| started >= m) {
            return false;
        }
        if past(self.deadline) {
            self.hit_deadline = true;
            return false;
        }
        true
    }

    /// One trial's way down from `b`, as [`Search::trial`] takes it, until it must expand a
    /// node, wait or end. `expanded`: `b` was just expanded for this trial (its checks were
    /// made before). A child another trial of this round is expanding is passed over for
    /// the best unclaimed child with positive excess, under the actions in decreasing upper
    /// bound (a virtual loss); with none, the trial waits a round.
    fn advance(
        &mut self,
        root: VNodeId,
        mut b: VNodeId,
        mut expanded: bool,
        claimed: &[VNodeId],
    ) -> Next {
        loop {
            let root_gap = {
                let r = self.tree.v(root);
                r.upper - r.lower
            };
            if !expanded {
                let v = self.tree.v(b);
                if v.depth as usize >= self.ctx.cfg.depth {
                    self.make_default(b);
                    return Next::End(b);
                }
                if v.is_default || (b != root && self.excess(b, root_gap) <= 0.0) || self.prune(b) {
                    return Next::End(b);
                }
                if b != root && past(self.deadline) {
                    return Next::End(b);
                }
                if self.tree.v(b).children.is_empty() {
                    return if claimed.contains(&b) {
                        Next::Wait(b)
                    } else {
                        Next::Expand(b)
                    };
                }
            }
            expanded = false;
            let Some(q) = self.best_q(b, |q| q.upper) else {
                return Next::End(b);
            };
            let next = self.tree.beliefs_of(q).max_by(|&x, &y| {
                self.excess(x, root_gap)
                    .total_cmp(&self.excess(y, root_gap))
            });
            match next {
                None => return Next::End(b),
                Some(c) if !claimed.contains(&c) => b = c,
                Some(_) => match self.unclaimed_child(b, root_gap, claimed) {
                    Some(c) => b = c,
                    None => return Next::Wait(b),
                },
            }
        }
    }

    /// The child of `b` with the largest positive excess that no trial of this round is
    /// expanding, under the first action (in decreasing upper bound) that has one.
    fn unclaimed_child(&self, b: VNodeId, root_gap: f64, claimed: &[VNodeId]) -> Option<VNodeId> {
        let mut qs: Vec<QNodeId> = self.tree.actions_of(b).collect();
        qs.sort_by(|&x, &y| self.tree.q(y).upper.total_cmp(&self.tree.q(x).upper));
        qs.into_iter().find_map(|q| {
            self.tree
                .beliefs_of(q)
                .filter(|c| !claimed.contains(c))
                .map(|c| (c, self.excess(c, root_gap)))
                .filter(|x| x.1 > 0.0)
                .max_by(|x, y| x.1.total_cmp(&y.1))
                .map(|x| x.0)
        })
    }

    /// End the trial at `b`: back up its path and count it.
    fn end_trial(&mut self, b: VNodeId) {
        self.backup(b);
        self.stats.trials += 1;
    }

    /// Parallel R-DESPOT: up to `4 * threads` trials in flight, in two groups of
    /// `2 * threads` that take turns.
    /// In a group's turn the calling thread enters the group's finished expansions into the
    /// tree, in a fixed order, and takes each of its trials down the tree to the node it
    /// must expand next (a node another trial claimed, of either group, is passed over, see
    /// [`Search::advance`]); then every action of every node the group claimed is simulated
    /// on the team of threads (the expensive part: steps, rollouts, bounds) while the
    /// calling thread takes the other group's turn. So the tree's serial work (the descents,
    /// the insertions, the backups, which the team cannot share) overlaps the simulations
    /// instead of leaving the helpers idle; with a single group, on RockSample(7, 8), it
    /// held the two threads to 1.44x one thread's trials. Each group holds `2 * threads`
    /// trials: with one trial a group, RockSample's cheap trials left the team
    /// waiting on the hand-over (2 threads: 0.77x one thread's trials, Tag 1.75x; with two a
    /// group 0.97x and 2.09x, idle machine; without heap blocks passed between threads, see
    /// [`Children`], 1.7-2.1x on both; with the next batch published before the last one's
    /// results are collected, [`Rounds::swap`](super::workers::Rounds::swap), the helper's
    /// idle time fell from 16 % to 7 % of a RockSample(7, 8) decision, and four trials a
    /// group then made 1.6-1.9x one thread's tree nodes a decision on RockSample against
    /// 1.5-1.6x with two, at the same returns, benchmarks/RESULTS.md). Trials start and end as in
    /// [`Search::run`]. Which thread simulates what never changes a result, so the same
    /// seed, trial cap and thread count give the same tree.
    fn run_parallel(&mut self, root: VNodeId, interrupt: &dyn Fn() -> bool) -> Result<()> {
        let ctx = self.ctx;
        let work =
            |j: &Job| ctx.simulate(&j.particles[j.scenarios.clone()], j.action, j.depth, j.cut);
        let per_group = 2 * self.threads;
        with_team(self.threads - 1, &work, |team| {
            let mut groups: [Group; 2] = std::array::from_fn(|_| Group {
                slots: vec![None; per_group],
                ..Group::default()
            });
            let mut started = 0u64;
            let mut turn = 0u64;
            // Turns in a row in which nothing was claimed and nothing was in flight.
            let mut idle = 0;
            loop {
                if turn % 32 == 31 && interrupt() {
                    return Err(CoreError::Interrupted);
                }
                let [a, b] = &mut groups;
                let (this, other) = if turn.is_multiple_of(2) {
                    (a, b)
                } else {
                    (b, a)
                };
                turn += 1;
                self.enter_results(this);
                // Claims of the other group's batch (in flight) are taken already.
                let mut claimed = other.claimed.clone();
                let taken = claimed.len();
                for (i, slot) in this.slots.iter_mut().enumerate() {
                    loop {
                        let (b, expanded) = match *slot {
                            Some(x) => x,
                            None if self.may_start(root, started) => {
                                started += 1;
                                (root, false)
                            }
                            None => break,
                        };
                        match self.advance(root, b, expanded, &claimed) {
                            Next::Expand(c) => {
                                claimed.push(c);
                                this.owners.push(i);
                                *slot = Some((c, false));
                                break;
                            }
                            Next::Wait(c) => {
                                *slot = Some((c, false));
                                break;
                            }
                            Next::End(c) => {
                                self.end_trial(c);
                                *slot = None;
                            }
                        }
                    }
                }
                this.claimed = claimed.split_off(taken);
                if this.claimed.is_empty() && other.claimed.is_empty() {
                    idle += 1;
                    if idle == 2 {
                        // Nothing to expand for either group: the in-flight trials (none can
                        // wait on no claim) end.
                        for slot in groups.iter_mut().flat_map(|g| g.slots.iter_mut()) {
                            if let Some((b, _)) = slot.take() {
                                self.end_trial(b);
                            }
                        }
                        return Ok(());
                    }
                } else {
                    idle = 0;
                }
                // A copy of the claimed nodes' scenarios that the team reads while the tree
                // grows, in the group's buffer (reused once the team has let go of it).
                if Arc::get_mut(&mut this.buffer).is_none() {
                    this.buffer = Arc::default();
                }
                let buffer = Arc::get_mut(&mut this.buffer).expect("the buffer is not shared");
                buffer.clear();
                let mut spans = Vec::with_capacity(this.claimed.len());
                for &b in &this.claimed {
                    let span = self.scenarios(b);
                    let start = buffer.len();
                    buffer.extend_from_slice(&self.tree.particles[span.range()]);
                    spans.push(start..buffer.len());
                }
                let mut jobs = Vec::new();
                for (n, (&b, scenarios)) in this.claimed.iter().zip(spans).enumerate() {
                    let (actions, depth, cut) = self.expansion_of(b);
                    this.job_claims.extend(actions.clone().map(|_| n));
                    jobs.extend(actions.map(|action| Job {
                        action,
                        depth,
                        cut,
                        particles: this.buffer.clone(),
                        scenarios: scenarios.clone(),
                    }));
                }
                // The other group's batch (none on the first turn) ends as this one starts.
                other.results = team.swap(jobs);
            }
        })
    }

    /// Enter the finished expansions of `group`'s claims into the tree, in claim order;
    /// each trial goes on from the node it expanded, or ends where the deadline cut the
    /// expansion.
    fn enter_results(&mut self, group: &mut Group) {
        // A claim's jobs are consecutive (see `run_parallel`).
        let mut first = 0;
        for (n, &b) in group.claimed.iter().enumerate() {
            let last = first + group.job_claims[first..].partition_point(|&c| c == n);
            let results = &group.results[first..last];
            let slot = &mut group.slots[group.owners[n]];
            if results.iter().all(Option::is_some) {
                self.insert_expansions(b, results.iter().flatten());
                *slot = Some((b, true));
            } else {
                self.end_trial(b);
                *slot = None;
            }
            first = last;
        }
        group.results.clear();
        group.claimed.clear();
        group.owners.clear();
        group.job_claims.clear();
    }
}

/// One of the two groups of trials of a parallel search.
#[derive(Default)]
struct Group {
    /// Each trial's node and whether it was just expanded; `None`: no trial.
    slots: Vec<Option<(VNodeId, bool)>>,
    /// The nodes the group's batch expands (in flight until its results are entered).
    claimed: Vec<VNodeId>,
    /// The slot of each claim.
    owners: Vec<usize>,
    /// The claim of each job of the batch.
    job_claims: Vec<usize>,
    /// The finished batch's results, in job order.
    results: Vec<Option<Expansion>>,
    /// The claimed nodes' scenarios, one after the other, for the team.
    buffer: Arc<Vec<Particle>>,
}

/// Where a trial of the parallel search stands after [`Search::advance`].
enum Next {
    /// It must expand this node next.
    Expand(VNodeId),
    /// It waits at this node for another trial's expansion.
    Wait(VNodeId),
    /// It ends at this node.
    End(VNodeId),
}

/// One action of one claimed node, for the team of a parallel search.
struct Job {
    action: usize,
    depth: usize,
    cut: Option<Instant>,
    /// The group's buffer and this node's scenarios in it.
    particles: Arc<Vec<Particle>>,
    scenarios: std::ops::Range<usize>,
}

/// The action R-DESPOT takes at belief node `b`: the action child with the largest
/// regularised value mu (ties by the lower bound), or the default policy's action when `b`
/// was never expanded or the default policy's value is at least as good.
fn best_action(tree: &Tree, b: VNodeId, model: &dyn Pomdp, default: &DefaultPolicy) -> usize {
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

    /// Seconds the next search stops before its budget.
    fn margin(&self) -> f64 {
        let Some(budget) = self.config.time_budget else {
            return 0.0;
        };
        self.config.time_margin.unwrap_or_else(|| {
            if self.overruns.is_empty() {
                return MARGIN_PRIOR * budget;
            }
            let mut o: Vec<f64> = self.overruns.iter().copied().collect();
            let k = margin_rank(o.len());
            let (_, kth, _) = o.select_nth_unstable_by(k - 1, |a, b| b.total_cmp(a));
            (MARGIN_FACTOR * *kth).min(0.5 * budget)
        })
    }

    /// Close a decision begun at `start`: its time, and (for a clock-ended search) its
    /// overrun past the search's deadline, which sets the adaptive margin.
    fn finish(&mut self, start: Instant, hit_deadline: bool, stats: &mut SearchStats) {
        stats.time_s = start.elapsed().as_secs_f64();
        if let (Some(budget), true) = (self.config.time_budget, hit_deadline) {
            if self.overruns.len() == MARGIN_WINDOW {
                self.overruns.pop_front();
            }
            let target = budget - stats.margin_s;
            self.overruns.push_back((stats.time_s - target).max(0.0));
        }
    }

    /// Returns the tree, its root, the statistics and whether the clock ended the search.
    fn search(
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
    fn grow(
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
    fn kept_child(&self, action: usize, obs: Obs) -> Option<VNodeId> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::belief::{ExactBelief, ParticleBelief};
    use crate::planning::problems::Tiger;

    fn cfg(trials: u64, seed: u64) -> DespotConfig {
        DespotConfig {
            k: 200,
            time_budget: None,
            max_trials: Some(trials),
            seed,
            ..Default::default()
        }
    }

    #[test]
    fn tiger_listens_first_and_opens_when_confident() {
        let model: Arc<dyn Pomdp> = Arc::new(Tiger::default());
        for threads in [1, 2] {
            let config = DespotConfig {
                threads,
                ..cfg(300, 1)
            };
            let mut p = Despot::new(model.clone(), config, &|| false).unwrap();
            let mut rng = Pcg64::seed_from_u64(3);
            let mut b = ExactBelief::initial(model.as_ref(), &mut rng).unwrap();
            assert_eq!(p.plan(&b, &|| false).unwrap(), 0);
            for _ in 0..3 {
                b.update(model.as_ref(), 0, 1, &mut rng).unwrap();
            }
            // After three "hear right" the tiger is right with prob ~0.995: open left.
            assert_eq!(p.plan(&b, &|| false).unwrap(), 1);
            let st = p.last_stats().unwrap();
            assert!(st.trials > 0 && st.root_upper >= st.root_lower);
        }
    }

    #[test]
    fn same_seed_same_actions() {
        let model: Arc<dyn Pomdp> = Arc::new(Tiger::default());
        let run = |seed| {
            let mut p = Despot::new(model.clone(), cfg(50, seed), &|| false).unwrap();
            let mut rng = Pcg64::seed_from_u64(9);
            let b = ParticleBelief::initial(model.as_ref(), 100, &mut rng).unwrap();
            (0..5)
                .map(|_| p.plan(&b, &|| false).unwrap())
                .collect::<Vec<_>>()
        };
        assert_eq!(run(4), run(4));
    }

    #[test]
    fn bad_config_names_the_option() {
        let model: Arc<dyn Pomdp> = Arc::new(Tiger::default());
        let bad = DespotConfig {
            k: 0,
            ..Default::default()
        };
        let err = Despot::new(model.clone(), bad, &|| false).err().unwrap();
        assert!(matches!(err, CoreError::InvalidConfig { ref name, .. } if name == "K"));
        let bad = DespotConfig {
            time_budget: Some(-1.0),
            ..Default::default()
        };
        let err = Despot::new(model.clone(), bad, &|| false).err().unwrap();
        assert!(matches!(err, CoreError::InvalidConfig { ref name, .. } if name == "time_budget"));
        let bad = DespotConfig {
            threads: MAX_THREADS + 1,
            ..Default::default()
        };
        let err = Despot::new(model.clone(), bad, &|| false).err().unwrap();
        assert!(matches!(err, CoreError::InvalidConfig { ref name, .. } if name == "threads"));
        for r in [0.0, -0.5, 1.5, f64::NAN] {
            let bad = DespotConfig {
                reuse_min: Some(r),
                ..Default::default()
            };
            let err = Despot::new(model.clone(), bad, &|| false).err().unwrap();
            assert!(
                matches!(err, CoreError::InvalidConfig { ref name, .. } if name == "reuse_min"),
                "{r}"
            );
        }
    }

    #[test]
    fn adaptive_margin_learns_the_overrun_and_bad_margin_is_refused() {
        use crate::planning::problems::RockSample;
        let model: Arc<dyn Pomdp> = Arc::new(RockSample::new(7, 8).unwrap());
        let budget = 0.02;
        let config = DespotConfig {
            k: 100,
            time_budget: Some(budget),
            ..Default::default()
        };
        let mut p = Despot::new(model.clone(), config.clone(), &|| false).unwrap();
        let mut rng = Pcg64::seed_from_u64(1);
        let b = ParticleBelief::initial(model.as_ref(), 100, &mut rng).unwrap();
        p.plan(&b, &|| false).unwrap();
        assert_eq!(
            p.last_stats().unwrap().margin_s,
            MARGIN_PRIOR * budget,
            "no history, the prior margin"
        );
        for _ in 0..4 {
            p.plan(&b, &|| false).unwrap();
        }
        // The margin of a decision comes from the overruns recorded before it.
        let before: Vec<f64> = p.overruns.iter().copied().collect();
        p.plan(&b, &|| false).unwrap();
        let st = p.last_stats().unwrap();
        // With fewer than 511 decisions the margin is MARGIN_FACTOR times the largest
        // recorded overrun, never more than half the budget.
        let worst = before.iter().copied().fold(0.0, f64::max);
        assert!(!before.is_empty());
        assert!(
            st.margin_s == (MARGIN_FACTOR * worst).min(0.5 * budget),
            "{st:?} {:?}",
            p.overruns
        );
        // A fixed margin is used as given.
        let fixed = DespotConfig {
            time_margin: Some(0.005),
            ..config.clone()
        };
        let mut p = Despot::new(model.clone(), fixed, &|| false).unwrap();
        p.plan(&b, &|| false).unwrap();
        assert_eq!(p.last_stats().unwrap().margin_s, 0.005);
        for m in [-0.001, budget, f64::NAN] {
            let bad = DespotConfig {
                time_margin: Some(m),
                ..config.clone()
            };
            let err = Despot::new(model.clone(), bad, &|| false).err().unwrap();
            assert!(
                matches!(err, CoreError::InvalidConfig { ref name, .. } if name == "time_margin"),
                "{m}"
            );
        }
    }

    #[test]
    fn sizes_and_budgets_are_capped_before_allocating() {
        let model: Arc<dyn Pomdp> = Arc::new(Tiger::default());
        let bad = |c: DespotConfig| match Despot::new(model.clone(), c, &|| false) {
            Err(CoreError::InvalidConfig { name, .. }) => name,
            Err(e) => panic!("wrong error {e}"),
            Ok(_) => panic!("accepted"),
        };
        let base = DespotConfig::default();
        assert_eq!(
            bad(DespotConfig {
                depth: 1 << 40,
                ..base.clone()
            }),
            "D"
        );
        assert_eq!(
            bad(DespotConfig {
                depth: usize::MAX,
                ..base.clone()
            }),
            "D"
        );
        assert_eq!(
            bad(DespotConfig {
                k: MAX_PARTICLES + 1,
                ..base.clone()
            }),
            "K"
        );
        assert_eq!(
            bad(DespotConfig {
                k: 1 << 20,
                depth: 1 << 10,
                ..base.clone()
            }),
            "D"
        );
        for t in [1e300, f64::INFINITY, f64::NAN, MAX_SECONDS * 2.0] {
            let c = DespotConfig {
                time_budget: Some(t),
                ..base.clone()
            };
            assert_eq!(bad(c), "time_budget", "{t}");
        }
        let c = DespotConfig {
            time_budget: None,
            max_trials: Some(1),
            time_margin: Some(1e300),
            ..base.clone()
        };
        assert_eq!(bad(c), "time_margin");
        // The largest budget converts to a deadline without a panic.
        let c = DespotConfig {
            k: 10,
            depth: 3,
            time_budget: Some(MAX_SECONDS),
            max_trials: Some(3),
            ..base
        };
        let mut p = Despot::new(model.clone(), c, &|| false).unwrap();
        let mut rng = Pcg64::seed_from_u64(1);
        let b = ParticleBelief::initial(model.as_ref(), 10, &mut rng).unwrap();
        p.plan(&b, &|| false).unwrap();
    }

    #[test]
    fn the_planner_refuses_a_belief_of_another_model() {
        use crate::planning::problems::{RockSample, Tag};
        let cfg = DespotConfig {
            k: 20,
            depth: 5,
            time_budget: None,
            max_trials: Some(5),
            ..Default::default()
        };
        let mut rng = Pcg64::seed_from_u64(2);
        let tag: Arc<dyn Pomdp> = Arc::new(Tag::default());
        let rs: Arc<dyn Pomdp> = Arc::new(RockSample::new(11, 11).unwrap());
        let rs_belief = ParticleBelief::initial(rs.as_ref(), 20, &mut rng).unwrap();
        let tag_belief = ParticleBelief::initial(tag.as_ref(), 20, &mut rng).unwrap();
        let mut on_tag = Despot::new(tag.clone(), cfg.clone(), &|| false).unwrap();
        let e = on_tag.plan(&rs_belief, &|| false).unwrap_err();
        assert!(
            matches!(&e, CoreError::InvalidData { name, .. } if name == "belief"),
            "{e}"
        );
        let mut on_rs = Despot::new(rs, cfg, &|| false).unwrap();
        let e = on_rs.plan(&tag_belief, &|| false).unwrap_err();
        assert!(e.to_string().contains("built for Tag"), "{e}");
        assert!(on_tag.plan(&tag_belief, &|| false).is_ok());
        let e = on_tag.action_after(58, &tag_belief, &|| false).unwrap_err();
        assert!(
            matches!(&e, CoreError::InvalidData { name, .. } if name == "obs"),
            "{e}"
        );
    }

    #[test]
    fn margin_rank_keeps_the_exceedance_rate_below_one_percent() {
        assert_eq!(margin_rank(1), 1);
        assert_eq!(margin_rank(400), 1);
        assert_eq!(margin_rank(MARGIN_WINDOW), 2);
        for n in 99..=MARGIN_WINDOW {
            let k = margin_rank(n) as f64;
            assert!(k / (n as f64 + 1.0) <= 0.01, "{n}");
            assert!(n < 255 || k / (n as f64 + 1.0) <= 1.0 / 256.0, "{n}");
        }
    }

    /// A model without its [`Pomdp::group_rollout`]: the planner simulates every rollout.
    struct Simulated(Arc<dyn Pomdp>);

    impl Pomdp for Simulated {
        fn num_actions(&self) -> usize {
            self.0.num_actions()
        }
        fn discount(&self) -> f64 {
            self.0.discount()
        }
        fn step(&self, s: State, a: usize, u: f64) -> crate::planning::Step {
            self.0.step(s, a, u)
        }
        fn obs_prob(&self, o: Obs, s: State, a: usize) -> f64 {
            self.0.obs_prob(o, s, a)
        }
        fn initial_particles(&self, n: usize, rng: &mut dyn RngCore) -> Vec<State> {
            self.0.initial_particles(n, rng)
        }
        fn is_terminal(&self, s: State) -> bool {
            self.0.is_terminal(s)
        }
        fn reward_range(&self) -> (f64, f64) {
            self.0.reward_range()
        }
        fn mode_state_with(&self, p: &[State], scratch: &mut Vec<State>) -> State {
            self.0.mode_state_with(p, scratch)
        }
        fn explicit(&self) -> Option<&dyn crate::planning::Explicit> {
            self.0.explicit()
        }
        fn mixed(&self) -> Option<&dyn crate::planning::MixedObservability> {
            self.0.mixed()
        }
        fn mdp_upper_bound(&self, s: State) -> Option<f64> {
            self.0.mdp_upper_bound(s)
        }
        fn mdp_action(&self, s: State) -> Option<usize> {
            self.0.mdp_action(s)
        }
        fn name(&self) -> String {
            self.0.name()
        }
        fn num_observations(&self) -> Option<u64> {
            self.0.num_observations()
        }
        fn fingerprint(&self) -> u64 {
            self.0.fingerprint()
        }
    }

    #[test]
    fn model_rollouts_equal_the_simulated_ones() {
        use crate::planning::problems::{RockSample, Tag};
        let models: Vec<(Arc<dyn Pomdp>, DefaultPolicySpec)> = vec![
            (
                Arc::new(RockSample::new(7, 8).unwrap()),
                DefaultPolicySpec::ModeMdp,
            ),
            (
                Arc::new(RockSample::new(7, 8).unwrap()),
                DefaultPolicySpec::FixedAction(1),
            ),
            (
                Arc::new(RockSample::new(5, 3).unwrap()),
                DefaultPolicySpec::FixedAction(4),
            ),
            (
                Arc::new(RockSample::new(5, 3).unwrap()),
                DefaultPolicySpec::FixedAction(0),
            ),
            (
                Arc::new(RockSample::new(11, 11).unwrap()),
                DefaultPolicySpec::ModeMdp,
            ),
            (Arc::new(Tag::default()), DefaultPolicySpec::ModeMdp),
            (Arc::new(Tag::default()), DefaultPolicySpec::FixedAction(4)),
        ];
        for (model, dp) in models {
            let config = DespotConfig {
                k: 100,
                depth: 40,
                time_budget: None,
                max_trials: Some(30),
                default_policy: dp.clone(),
                seed: 5,
                ..Default::default()
            };
            let sim: Arc<dyn Pomdp> = Arc::new(Simulated(model.clone()));
            let mut fast = Despot::new(model.clone(), config.clone(), &|| false).unwrap();
            let mut slow = Despot::new(sim, config, &|| false).unwrap();
            let mut rng = Pcg64::seed_from_u64(8);
            for _ in 0..3 {
                let b = ParticleBelief::initial(model.as_ref(), 100, &mut rng).unwrap();
                let (a, b2) = (
                    fast.plan(&b, &|| false).unwrap(),
                    slow.plan(&b, &|| false).unwrap(),
                );
                let (f, s) = (fast.last_stats().unwrap(), slow.last_stats().unwrap());
                let what = format!("{} {dp:?}: {f:?} {s:?}", model.name());
                // Rounding can break a tie between two children differently, so the trees
                // may differ by a few nodes; the decision and the root's bounds do not.
                assert_eq!(a, b2, "{what}");
                assert!((f.root_lower - s.root_lower).abs() < 1e-9, "{what}");
                assert!((f.root_upper - s.root_upper).abs() < 1e-9, "{what}");
                assert!(f.root_lower <= f.root_upper + 1e-9, "{what}");
            }
        }
    }

    /// The default-policy value of `group` from `depth`, weighted, with streams from `seed`.
    fn rollout_value(
        model: &dyn Pomdp,
        dp: &DefaultPolicySpec,
        group: &[Particle],
        depth: usize,
        seed: u64,
    ) -> f64 {
        let cfg = DespotConfig {
            k: 64,
            depth: 30,
            default_policy: dp.clone(),
            ..Default::default()
        };
        let (upper, default) =
            resolve(model, &UpperBoundSpec::Constant(0.0), dp, &|| false).unwrap();
        let mut rng = Pcg64::seed_from_u64(seed);
        let s = Ctx {
            model,
            cfg: &cfg,
            upper: &upper,
            default: &default,
            streams: (0..64 * 31).map(|_| rng.gen::<f64>()).collect(),
            discount_pow: (0..=32).map(|d| model.discount().powi(d)).collect(),
            inv_k: 1.0 / 64.0,
        };
        s.rollout(group, depth, &mut Scratch::default(), None)
            .unwrap()
    }

    #[test]
    fn model_rollout_values_equal_the_simulated_ones_node_by_node() {
        use crate::planning::problems::{RockSample, Tag};
        let mut rng = Pcg64::seed_from_u64(21);
        let rs: Arc<dyn Pomdp> = Arc::new(RockSample::new(7, 8).unwrap());
        let tag: Arc<dyn Pomdp> = Arc::new(Tag::default());
        for trial in 0..60u64 {
            let n = rng.gen_range(1..64usize);
            let depth = rng.gen_range(0..32usize);
            let scenarios = |rng: &mut Pcg64| -> Vec<u32> {
                let mut all: Vec<u32> = (0..64).collect();
                for i in 0..n {
                    let j = rng.gen_range(i..64);
                    all.swap(i, j);
                }
                all.truncate(n);
                all
            };
            let cell = rng.gen_range(0..49u64);
            // Skewed rock masks, so that some rocks are good in most scenarios.
            let rs_group: Vec<Particle> = scenarios(&mut rng)
                .into_iter()
                .map(|scenario| Particle {
                    scenario,
                    state: (cell << 8) | (rng.gen::<u64>() & rng.gen::<u64>() | 0b1001) & 0xff,
                })
                .collect();
            let robot = rng.gen_range(0..29u64);
            let tag_group: Vec<Particle> = scenarios(&mut rng)
                .into_iter()
                .map(|scenario| Particle {
                    scenario,
                    state: robot * 30 + rng.gen_range(0..29u64).min(rng.gen_range(0..29u64)),
                })
                .collect();
            for (model, group, dp) in [
                (&rs, &rs_group, DefaultPolicySpec::ModeMdp),
                (&rs, &rs_group, DefaultPolicySpec::FixedAction(1)),
                (&rs, &rs_group, DefaultPolicySpec::FixedAction(4)),
                (&rs, &rs_group, DefaultPolicySpec::FixedAction(2)),
                (&tag, &tag_group, DefaultPolicySpec::ModeMdp),
                (&tag, &tag_group, DefaultPolicySpec::FixedAction(4)),
                (
                    &tag,
                    &tag_group,
                    DefaultPolicySpec::FixedAction(trial as usize % 4),
                ),
            ] {
                let sim = Simulated(model.clone());
                let fast = rollout_value(model.as_ref(), &dp, group, depth, trial);
                let slow = rollout_value(&sim, &dp, group, depth, trial);
                assert!(
                    (fast - slow).abs() <= 1e-9 * (1.0 + slow.abs()),
                    "{} {dp:?} depth {depth} n {n}: {fast} vs {slow}",
                    model.name()
                );
            }
        }
    }

    /// K = 100, D = 40, a trial cap and no clock: searches independent of the machine.
    fn capped(trials: u64, threads: usize, seed: u64) -> DespotConfig {
        DespotConfig {
            k: 100,
            depth: 40,
            time_budget: None,
            max_trials: Some(trials),
            threads,
            seed,
            ..Default::default()
        }
    }

    #[test]
    fn parallel_search_is_reproducible_and_keeps_the_bounds_ordered() {
        use crate::planning::problems::{RockSample, Tag};
        let models: Vec<Arc<dyn Pomdp>> = vec![
            Arc::new(Tiger::default()),
            Arc::new(RockSample::new(7, 8).unwrap()),
            Arc::new(Tag::default()),
        ];
        for model in models {
            for threads in [2, 3] {
                let config = capped(60, threads, 3);
                let run = || {
                    let mut p = Despot::new(model.clone(), config.clone(), &|| false).unwrap();
                    let mut rng = Pcg64::seed_from_u64(4);
                    (0..3)
                        .map(|_| {
                            let b = ParticleBelief::initial(model.as_ref(), 100, &mut rng).unwrap();
                            let a = p.plan(&b, &|| false).unwrap();
                            let st = p.last_stats().unwrap().clone();
                            assert!(st.root_lower <= st.root_upper + 1e-9, "{st:?}");
                            assert!(st.trials <= 60 && st.trials > 0, "{st:?}");
                            (
                                a,
                                st.num_vnodes,
                                st.root_lower.to_bits(),
                                st.root_upper.to_bits(),
                            )
                        })
                        .collect::<Vec<_>>()
                };
                assert_eq!(run(), run(), "{} threads {threads}", model.name());
            }
        }
    }

    fn rock_sample_and_tag() -> Vec<Arc<dyn Pomdp>> {
        use crate::planning::problems::{RockSample, Tag};
        vec![
            Arc::new(RockSample::new(7, 8).unwrap()),
            Arc::new(Tag::default()),
        ]
    }

    #[test]
    fn the_flat_tree_keeps_counts_scenarios_and_bounds_consistent() {
        for model in rock_sample_and_tag() {
            for threads in [1, 2] {
                let mut p = Despot::new(model.clone(), capped(80, threads, 5), &|| false).unwrap();
                let mut rng = Pcg64::seed_from_u64(6);
                // Two decisions: the second grows its tree in the first one's memory.
                for _ in 0..2 {
                    let b = ParticleBelief::initial(model.as_ref(), 100, &mut rng).unwrap();
                    p.plan(&b, &|| false).unwrap();
                    assert_tree_consistent(&p, model.as_ref());
                }
            }
        }
    }

    /// The last tree's invariants: bounds ordered; expanded nodes (and the root) store
    /// their scenarios, which are the parent's stepped with the parent action (with the
    /// search's random numbers), of the node's observation, in the parent's order; an
    /// action's children hold no more scenarios than their parent.
    fn assert_tree_consistent(p: &Despot, model: &dyn Pomdp) {
        let tree = p.released.as_ref().unwrap();
        let mut stored = 0;
        for (i, v) in tree.vnodes.iter().enumerate() {
            let id = VNodeId(i as u32);
            assert!(v.lower <= v.upper + 1e-9, "{}: node {i}", model.name());
            if !v.children.is_empty() || v.parent.is_none() {
                assert_eq!(v.particles.len, v.count);
            }
            if let (false, Some(q)) = (v.particles.is_empty(), v.parent) {
                stored += 1;
                let q = tree.q(q);
                let parent = tree.v(q.parent);
                let want: Vec<Particle> = tree
                    .particles_of(q.parent)
                    .iter()
                    .filter_map(|x| {
                        let u = p_stream(p, x.scenario, parent.depth);
                        let st = model.step(x.state, q.action, u);
                        (!st.terminal && st.obs == v.obs).then_some(Particle {
                            scenario: x.scenario,
                            state: st.next,
                        })
                    })
                    .collect();
                assert_eq!(tree.particles_of(id), &want[..]);
            }
            for q in tree.actions_of(id) {
                let n: u32 = tree.beliefs_of(q).map(|c| tree.v(c).count).sum();
                assert!(n <= v.count);
            }
        }
        assert!(stored > 0, "{}", model.name());
    }

    #[test]
    fn a_kept_subtree_carries_its_scenarios_and_bounds_into_the_next_decision() {
        for model in rock_sample_and_tag() {
            for threads in [1, 2] {
                let cfg = DespotConfig {
                    reuse_min: Some(0.05),
                    ..capped(300, threads, 5)
                };
                let (k, g) = (cfg.k, model.discount());
                let mut p = Despot::new(model.clone(), cfg.clone(), &|| false).unwrap();
                let mut rng = Pcg64::seed_from_u64(8);
                let b = ParticleBelief::initial(model.as_ref(), 100, &mut rng).unwrap();
                let a = p.plan(&b, &|| false).unwrap();
                let old = p.released.clone().unwrap();
                let q = old
                    .actions_of(VNodeId(0))
                    .find(|&q| old.q(q).action == a)
                    .unwrap();
                let c = old
                    .beliefs_of(q)
                    .filter(|&c| !old.v(c).children.is_empty())
                    .max_by_key(|&c| old.v(c).count)
                    .expect("an expanded child of the chosen action");
                let (obs, count) = (old.v(c).obs, old.v(c).count);
                assert_eq!(p.kept_child(a, obs), Some(c));
                // Oracle for the rescaling and the shifted streams: the kept root's default
                // value equals a fresh rollout of its scenarios at depth 0, one scenario
                // weighing 1 / count, with the random numbers moved up one depth, to the
                // old tree's horizon (D - 1 from the new root).
                let scale = (1.0 / count as f64) / (g / k as f64);
                let mut shifted = p.streams.clone();
                shifted.copy_within(k.., 0);
                let horizon = DespotConfig {
                    depth: cfg.depth - 1,
                    ..cfg.clone()
                };
                let ctx = Ctx {
                    model: model.as_ref(),
                    cfg: &horizon,
                    upper: &p.upper,
                    default: &p.default,
                    streams: shifted,
                    discount_pow: (0..=cfg.depth + 1).map(|d| g.powi(d as i32)).collect(),
                    inv_k: 1.0 / count as f64,
                };
                let (l0, _) = ctx
                    .evaluate(old.particles_of(c), 0, &mut Scratch::default(), None)
                    .unwrap();
                let want = old.v(c).default_value * scale;
                assert!(
                    (l0 - want).abs() <= 1e-9 * (1.0 + want.abs()),
                    "{l0} vs {want}"
                );
                // The next decision grows the kept subtree: its root holds c's scenarios,
                // its lower bound only rose, and the tree stays consistent.
                let b2 = ParticleBelief::initial(model.as_ref(), 100, &mut rng).unwrap();
                let a2 = p
                    .plan_after(Instant::now(), a, obs, &b2, &|| false)
                    .unwrap();
                let stats = p.last_stats().unwrap().clone();
                assert!(stats.reused_tree, "{}", model.name());
                let new = p.released.as_ref().unwrap();
                assert_eq!(new.v(VNodeId(0)).count, count);
                assert_eq!(new.particles_of(VNodeId(0)), old.particles_of(c));
                assert!(new.v(VNodeId(0)).lower >= old.v(c).lower * scale - 1e-9);
                assert_tree_consistent(&p, model.as_ref());
                // The same seed gives the same two decisions.
                let mut p2 = Despot::new(model.clone(), cfg.clone(), &|| false).unwrap();
                assert_eq!(p2.plan(&b, &|| false).unwrap(), a);
                assert_eq!(
                    p2.plan_after(Instant::now(), a, obs, &b2, &|| false)
                        .unwrap(),
                    a2
                );
                assert_eq!(p2.last_stats().unwrap().root_lower, stats.root_lower);
                // Without reuse_min the next decision searches afresh.
                let mut p3 = Despot::new(
                    model.clone(),
                    DespotConfig {
                        reuse_min: None,
                        ..cfg.clone()
                    },
                    &|| false,
                )
                .unwrap();
                p3.plan(&b, &|| false).unwrap();
                p3.plan_after(Instant::now(), a, obs, &b2, &|| false)
                    .unwrap();
                assert!(!p3.last_stats().unwrap().reused_tree);
                // A share above the child's refuses to keep it.
                let mut p4 = Despot::new(
                    model.clone(),
                    DespotConfig {
                        reuse_min: Some((count as f64 + 0.5) / k as f64),
                        ..cfg.clone()
                    },
                    &|| false,
                )
                .unwrap();
                p4.plan(&b, &|| false).unwrap();
                assert_eq!(p4.kept_child(a, obs), None);
            }
        }
    }

    /// The random number of `scenario` at `depth` in the planner's last search.
    fn p_stream(p: &Despot, scenario: u32, depth: u32) -> f64 {
        p.streams[depth as usize * p.config.k + scenario as usize]
    }

    #[test]
    fn interleaved_reuses_the_tree() {
        let model: Arc<dyn Pomdp> = Arc::new(Tiger::default());
        let mut p = Despot::new(model.clone(), cfg(300, 2), &|| false).unwrap();
        let mut rng = Pcg64::seed_from_u64(5);
        let mut b = ExactBelief::initial(model.as_ref(), &mut rng).unwrap();
        p.plan_during(&b, 0, &|| false).unwrap();
        b.update(model.as_ref(), 0, 0, &mut rng).unwrap();
        let a = p.action_after(0, &b, &|| false).unwrap();
        assert!(p.last_stats().unwrap().reused_tree);
        assert_eq!(a, 0); // one "hear left" is not enough to open a door
    }

    #[test]
    fn children_keep_their_order_inline_and_past_the_inline_capacity() {
        for n in [0, 1, INLINE_CHILDREN, INLINE_CHILDREN + 1, 3 * MAX_BUCKETS] {
            let mut c = Children::new();
            let want: Vec<Child> = (0..n as u64)
                .map(|o| (o, o as u32 + 1, -(o as f64), o as f64))
                .collect();
            for &x in &want {
                c.push(x);
            }
            assert_eq!(c.as_slice(), &want[..], "{n} children");
        }
    }
}
