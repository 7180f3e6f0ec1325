//! The one closed loop (thesis Sec. 5.5.2, 5.6): a [`World`] (a task with its teammate, or a
//! POMDP simulating itself) stepped with a robot [`Policy`], the robot's belief updated
//! exactly (the loop's model, the executed action, the observation), one
//! [`EpisodeRecord`] per episode.
//!
//! A step is [`Loop::plan`] (the policy chooses the coming action; an interleaved planner
//! then searches while that action executes) and [`Loop::step`] (the world executes it
//! beside the teammate's action; no planning inside, so a person's step never waits on the
//! planner beyond what `plan` took). [`run`] drives both to the end.

use super::policy::{Policy, Seen, View};
use super::worlds::RobotBelief;
use super::worlds::World;
use crate::error::{CoreError, Result};
use crate::planning::belief::{Belief, BeliefFallback};

use crate::planning::despot::SearchStats;
use crate::planning::pomdp::Obs;
use std::sync::Arc;

/// One episode, step by step: arrays of states have `steps + 1` entries, the rest `steps`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EpisodeRecord {
    /// The world's state index (the joint task state, or the POMDP's state).
    pub state: Vec<u64>,
    /// `(s_H, s_R, s_E)` of task worlds (empty for a model world).
    pub human: Vec<u32>,
    pub robot: Vec<u32>,
    pub env: Vec<u32>,
    /// The teammate's latent state when acting (the last entry: at the end), -1 unknown.
    pub latent: Vec<i32>,
    /// The robot's exact belief over `x_H` before each step, `(steps + 1) * K` (task
    /// worlds).
    pub belief: Vec<f64>,
    pub human_action: Vec<u32>,
    /// What the policy chose and what the robot did (the no-op under the safety stop).
    pub robot_action: Vec<u32>,
    pub robot_executed: Vec<u32>,
    /// The robot's observation after each step.
    pub obs: Vec<Obs>,
    pub reward: Vec<f64>,
    pub safety_stop: Vec<bool>,
    /// What the human said after each step: an intent, or -1 for nothing.
    pub said: Vec<i32>,
    /// The observation had probability 0 under the robot's model: its belief was reset to
    /// uniform over `x_H` at the observed state.
    pub belief_reset: Vec<bool>,
    /// The particle belief's fallback after each step (model worlds).
    pub fallback: Vec<BeliefFallback>,
    /// Per decision.
    pub search: Vec<SearchStats>,
    pub total_reward: f64,
    pub discounted_return: f64,
    /// The task reached a terminal state.
    pub done: bool,
}

/// What [`Loop::step`] returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    pub executed: usize,
    pub stopped: bool,
    pub human_action: Option<usize>,
    pub said: Option<usize>,
    pub reward: f64,
    pub terminal: bool,
    /// The policy's chosen action (a message when it is one).
    pub chosen: usize,
}

/// The closed loop, one step at a time (module docs). The policy is lent to each call, so
/// it may borrow a planner that lives elsewhere.
pub struct Loop {
    world: Box<dyn World>,
    model: Option<Arc<dyn crate::planning::pomdp::Pomdp>>,
    belief: RobotBelief,
    max_steps: usize,
    t: usize,
    done: bool,
    pending: Option<(usize, SearchStats)>,
    last: Option<Seen>,
    discount: f64,
    rec: EpisodeRecord,
}

impl Loop {
    pub fn new(mut world: Box<dyn World>, max_steps: usize) -> Result<Self> {
        if max_steps == 0 {
            return Err(CoreError::config("max_steps", "must be >= 1, got 0"));
        }
        let belief = world.initial_belief()?;
        Ok(Loop {
            model: world.model(),
            world,
            belief,
            max_steps,
            t: 0,
            done: false,
            pending: None,
            last: None,
            discount: 1.0,
            rec: EpisodeRecord::default(),
        })
    }

    pub fn t(&self) -> usize {
        self.t
    }
    pub fn done(&self) -> bool {
        self.done
    }
    pub fn max_steps(&self) -> usize {
        self.max_steps
    }
    pub fn world(&self) -> &dyn World {
        self.world.as_ref()
    }
    pub fn belief(&self) -> Option<&dyn Belief> {
        self.belief.as_dyn()
    }
    /// The loop's exact belief over `x_H`, when it keeps one.
    pub fn belief_probs(&self) -> Option<&[f64]> {
        self.belief.probs()
    }
    /// The robot action chosen for the coming step, if `plan` ran.
    pub fn pending_action(&self) -> Option<usize> {
        self.pending.as_ref().map(|p| p.0)
    }
    /// The record so far (complete once `done`).
    pub fn record(&self) -> &EpisodeRecord {
        &self.rec
    }
    /// The record so far with the state now as its last state (what a finished episode's
    /// record would hold had it ended here).
    pub fn snapshot(&self) -> EpisodeRecord {
        let mut rec = self.rec.clone();
        if !self.done {
            self.push_state_to(&mut rec);
        }
        rec
    }
    pub fn into_record(self) -> EpisodeRecord {
        self.rec
    }

    fn view(&self) -> View<'_> {
        View {
            t: self.t,
            max_steps: self.max_steps,
            state: self.world.task_state(),
            observed: self.world.state_index(),
            stop_engaged: self.world.stop_engaged(),
            wait: self.world.wait(),
            belief: self.belief.as_dyn(),
            last: self.last,
        }
    }

    fn check_running(&self, what: &str) -> Result<()> {
        if self.done {
            return Err(CoreError::data(
                what,
                format!("the episode is over after {} steps", self.t),
            ));
        }
        Ok(())
    }

    /// Choose the robot's action for the coming step (once; later calls return it), then
    /// let an interleaved planner search while it executes.
    pub fn plan(&mut self, policy: &mut dyn Policy, interrupt: &dyn Fn() -> bool) -> Result<usize> {
        self.check_running("plan")?;
        if let Some((a, _)) = &self.pending {
            return Ok(*a);
        }
        let action = policy.decide(&self.view(), interrupt)?;
        let n = self.world.num_actions();
        if action >= n {
            return Err(CoreError::data(
                "policy",
                format!("chose robot action {action}, outside 0..{n}"),
            ));
        }
        self.pending = Some((action, policy.stats()));
        let executed = if self.world.stop_engaged() {
            self.world.wait()
        } else {
            action
        };
        if self.t + 1 < self.max_steps {
            policy.executing(&self.view(), action, executed, interrupt)?;
        }
        Ok(action)
    }

    /// Check what an external teammate is given (before anything moves).
    fn give(&mut self, human: Option<(usize, Option<usize>)>) -> Result<()> {
        let k = self.num_hidden();
        let task = self.world.task_state().is_some();
        let Some(mate) = self.world.teammate() else {
            if human.is_some() {
                return Err(CoreError::data(
                    "human_action",
                    "this world has no teammate; give no human_action",
                ));
            }
            return Ok(());
        };
        match (mate.external(), human) {
            (true, None) => Err(CoreError::data(
                "human_action",
                "an external teammate's step needs human_action",
            )),
            (false, Some(_)) => Err(CoreError::data(
                "human_action",
                format!(
                    "the {} teammate chooses its own actions; only an external teammate takes \
                     human_action",
                    mate.kind()
                ),
            )),
            (false, None) => Ok(()),
            (true, Some((a, said))) => {
                if let Some(x) = said.filter(|&x| task && x >= k) {
                    return Err(CoreError::data(
                        "said",
                        format!("intent {x} is outside 0..{k}"),
                    ));
                }
                mate.give(a, said)
            }
        }
    }

    /// Execute the pending action (planning it first when `plan` was not called) beside the
    /// teammate's: `human` is `(action, said)` for an external teammate, `None` otherwise.
    pub fn step(
        &mut self,
        policy: &mut dyn Policy,
        human: Option<(usize, Option<usize>)>,
        interrupt: &dyn Fn() -> bool,
    ) -> Result<StepOutcome> {
        self.check_running("step")?;
        if let (Some((a, _)), Some(n)) = (human, self.world.human_actions()) {
            if a >= n {
                return Err(CoreError::data(
                    "human_action",
                    format!("{a} is outside 0..{n}"),
                ));
            }
        }
        self.give(human)?;
        self.plan(policy, interrupt)?;
        let (action, stats) = self.pending.take().unwrap_or_default();
        self.push_state();
        self.rec.search.push(stats);
        let out = match self.world.step(self.t, action) {
            Ok(o) => o,
            Err(e) => {
                // Nothing moved: the state pushed above is taken back.
                self.pop_state();
                self.rec.search.pop();
                return Err(e);
            }
        };
        let r = &mut self.rec;
        r.human_action.extend(out.human_action.map(|a| a as u32));
        r.robot_action.push(action as u32);
        r.robot_executed.push(out.executed as u32);
        r.obs.push(out.obs);
        r.reward.push(out.reward);
        r.safety_stop.push(out.stopped);
        r.said.push(out.said.map_or(-1, |x| x as i32));
        r.total_reward += out.reward;
        r.discounted_return += self.discount * out.reward;
        self.discount *= self.world.discount();
        let (reset, fallback) = self.world.update(&mut self.belief, &out)?;
        self.rec.belief_reset.push(reset);
        if !out.terminal {
            self.rec.fallback.push(fallback);
        }
        let seen = self.world.seen(self.t, &out, reset);
        self.t += 1;
        self.last = Some(seen);
        policy.observed(&self.view(), &seen)?;
        if out.terminal {
            self.rec.done = true;
        }
        if out.terminal || self.t == self.max_steps {
            self.done = true;
            self.push_state();
        }
        Ok(StepOutcome {
            executed: out.executed,
            stopped: out.stopped,
            human_action: out.human_action,
            said: out.said,
            reward: out.reward,
            terminal: out.terminal,
            chosen: action,
        })
    }

    fn push_state(&mut self) {
        let mut rec = std::mem::take(&mut self.rec);
        self.push_state_to(&mut rec);
        self.rec = rec;
    }

    fn push_state_to(&self, r: &mut EpisodeRecord) {
        r.state.push(self.world.state_index());
        if let Some((h, rs, e)) = self.world.task_state() {
            r.human.push(h as u32);
            r.robot.push(rs as u32);
            r.env.push(e as u32);
            r.latent.push(self.world.latent().map_or(-1, |x| x as i32));
        }
        if let (Some(p), Some(_)) = (self.belief.probs(), self.world.task_state()) {
            r.belief.extend_from_slice(p);
        }
    }

    /// The model's hidden values (intents), 0 without a model.
    fn num_hidden(&self) -> usize {
        self.model
            .as_ref()
            .and_then(|m| m.mixed().map(|x| x.num_hidden()))
            .unwrap_or(0)
    }

    fn pop_state(&mut self) {
        let k = if self.belief.probs().is_some() {
            self.num_hidden()
        } else {
            0
        };
        let r = &mut self.rec;
        r.state.pop();
        if self.world.task_state().is_some() {
            r.human.pop();
            r.robot.pop();
            r.env.pop();
            r.latent.pop();
            r.belief.truncate(r.belief.len().saturating_sub(k));
        }
    }
}

/// One whole episode of `policy` in `world`, at most `max_steps` steps.
pub fn run(
    world: Box<dyn World>,
    policy: &mut dyn Policy,
    max_steps: usize,
    interrupt: &dyn Fn() -> bool,
) -> Result<EpisodeRecord> {
    let mut lp = Loop::new(world, max_steps)?;
    while !lp.done() {
        lp.step(policy, None, interrupt)?;
    }
    Ok(lp.into_record())
}
