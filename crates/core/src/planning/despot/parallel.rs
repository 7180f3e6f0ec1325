//! Parallel rounds: several trials in flight at once, their expansions simulated on a team
//! of threads while the calling thread works the tree.

use super::expand::Expansion;
use super::rollout::past;
use super::search::Search;
use crate::error::{CoreError, Result};
use crate::planning::tree::{Particle, QNodeId, VNodeId};
use crate::planning::workers::with_team;
use std::sync::Arc;
use std::time::Instant;

impl<'a> Search<'a> {
    /// Whether a new trial may start (the checks `run` makes before each trial); sets
    /// `hit_deadline` when the clock says no.
    pub(super) fn may_start(&mut self, root: VNodeId, started: u64) -> bool {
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
    pub(super) fn advance(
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
    pub(super) fn unclaimed_child(
        &self,
        b: VNodeId,
        root_gap: f64,
        claimed: &[VNodeId],
    ) -> Option<VNodeId> {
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
    pub(super) fn end_trial(&mut self, b: VNodeId) {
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
    /// results are collected, [`Rounds::swap`](crate::planning::workers::Rounds::swap), the helper's
    /// idle time fell from 16 % to 7 % of a RockSample(7, 8) decision, and four trials a
    /// group then made 1.6-1.9x one thread's tree nodes a decision on RockSample against
    /// 1.5-1.6x with two, at the same returns, benchmarks/RESULTS.md). Trials start and end as in
    /// [`Search::run`]. Which thread simulates what never changes a result, so the same
    /// seed, trial cap and thread count give the same tree.
    pub(super) fn run_parallel(
        &mut self,
        root: VNodeId,
        interrupt: &dyn Fn() -> bool,
    ) -> Result<()> {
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
    pub(super) fn enter_results(&mut self, group: &mut Group) {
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
pub(super) struct Group {
    /// Each trial's node and whether it was just expanded; `None`: no trial.
    pub(super) slots: Vec<Option<(VNodeId, bool)>>,
    /// The nodes the group's batch expands (in flight until its results are entered).
    pub(super) claimed: Vec<VNodeId>,
    /// The slot of each claim.
    pub(super) owners: Vec<usize>,
    /// The claim of each job of the batch.
    pub(super) job_claims: Vec<usize>,
    /// The finished batch's results, in job order.
    pub(super) results: Vec<Option<Expansion>>,
    /// The claimed nodes' scenarios, one after the other, for the team.
    pub(super) buffer: Arc<Vec<Particle>>,
}

/// Where a trial of the parallel search stands after [`Search::advance`].
pub(super) enum Next {
    /// It must expand this node next.
    Expand(VNodeId),
    /// It waits at this node for another trial's expansion.
    Wait(VNodeId),
    /// It ends at this node.
    End(VNodeId),
}

/// One action of one claimed node, for the team of a parallel search.
pub(super) struct Job {
    pub(super) action: usize,
    pub(super) depth: usize,
    pub(super) cut: Option<Instant>,
    /// The group's buffer and this node's scenarios in it.
    pub(super) particles: Arc<Vec<Particle>>,
    pub(super) scenarios: std::ops::Range<usize>,
}
