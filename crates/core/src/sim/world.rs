//! The world: the task stepped with a simulated human and a robot that plans online
//! (thesis Sec. 5.5.2, 5.6). The world is never the planner's model: the human's actions
//! come from a [`SimHuman`], the planner only sees the task state.
//!
//! Every step: the robot's safety stop (Sec. 5.6.1) holds it with its no-op action while
//! it is within the safety radius of the human, so it stays halted until the human leaves;
//! the human acts on `s_A = g(s, a_R)`; the task's factors draw the next state; the robot's
//! exact belief over `x_H` is updated with the executed action and the observed state. With
//! interleaving (the default), the next action is searched while the current one executes
//! and picked from that tree once the new state arrives.

use super::human::SimHuman;
use crate::error::{CoreError, Result};
use crate::planning::belief::{Belief, ExactBelief};
use crate::planning::despot::Despot;

use crate::robot::{ObservedMap, RobotPomdp};
use crate::task::FactoredTask;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::sync::Arc;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldOptions {
    pub max_steps: usize,
    /// Plan during execution (Sec. 5.5.2).
    pub interleaved: bool,
    /// The world's safety stop.
    pub safety_stop: bool,
    /// Seeds the world (initial state, human, task outcomes); the planner has its own.
    pub seed: u64,
}

/// One episode, step by step: arrays of states have `steps + 1` entries, the rest `steps`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EpisodeRecord {
    pub human: Vec<u32>,
    pub robot: Vec<u32>,
    pub env: Vec<u32>,
    /// The simulated human's latent state when acting (the last entry: at the end).
    pub latent: Vec<u32>,
    /// The robot's belief over `x_H` before each step, `(steps + 1) * K`.
    pub belief: Vec<f64>,
    pub human_action: Vec<u32>,
    /// What the planner chose and what the robot did (the no-op under the safety stop).
    pub robot_action: Vec<u32>,
    pub robot_executed: Vec<u32>,
    pub reward: Vec<f64>,
    pub safety_stop: Vec<bool>,
    /// What the human said after each step: an intent, or -1 for nothing.
    pub said: Vec<i32>,
    /// The observation had probability 0 under the robot's model: its belief was reset to
    /// uniform over `x_H` at the observed state.
    pub belief_reset: Vec<bool>,
    /// Per decision: trials, root gap, wall time, whether the interleaved tree was reused.
    pub trials: Vec<u64>,
    pub gap: Vec<f64>,
    pub decision_s: Vec<f64>,
    pub reused_tree: Vec<bool>,
    pub total_reward: f64,
    pub discounted_return: f64,
    /// The task reached terminal progress.
    pub done: bool,
}

/// The simulated human must act with the task's human actions.
fn check_actions(task: &FactoredTask, human: &dyn SimHuman) -> Result<()> {
    if human.num_actions() != task.human_actions() {
        return Err(CoreError::model(
            "human",
            format!(
                "the simulated human has {} actions, the task's human factor {}",
                human.num_actions(),
                task.human_actions()
            ),
        ));
    }
    Ok(())
}

/// The simulated human's observable state `s_A = g(s_E, s_H, a_R)`, checked against it.
fn observe(g: &ObservedMap, e: usize, h: usize, ar: usize, human: &dyn SimHuman) -> Result<usize> {
    let s_a = g.get(e, h, ar);
    if s_a >= human.num_states() {
        return Err(CoreError::model(
            "g",
            format!(
                "maps to {s_a}, outside the simulated human's 0..{}",
                human.num_states()
            ),
        ));
    }
    Ok(s_a)
}

/// The world, one step at a time: the task's state, the simulated human, the safety stop.
/// [`run_episode`] drives it with a planner; a Python loop (the communication baselines,
/// Gymnasium wrappers) can drive it with anything.
pub struct World {
    task: Arc<FactoredTask>,
    human: Box<dyn SimHuman>,
    g: ObservedMap,
    safety_stop: bool,
    wait: usize,
    /// Robot actions that ask the human (its answer follows the step).
    asks: Vec<bool>,
    rng: Pcg64,
    state: (usize, usize, usize),
}

/// What one world step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// The robot's action as executed (its no-op under the safety stop).
    pub executed: usize,
    pub stopped: bool,
    pub human_action: usize,
    /// The human said "I am going to `<intent>`".
    pub said: Option<usize>,
    pub reward: f64,
    pub terminal: bool,
}

impl World {
    /// Check `human` and `g` against `task`, draw the initial state from `seed`, reset the
    /// human. `asks` (empty, or one flag per robot action) marks the actions that ask.
    pub fn new(
        task: Arc<FactoredTask>,
        mut human: Box<dyn SimHuman>,
        g: ObservedMap,
        safety_stop: bool,
        asks: Vec<bool>,
        seed: u64,
    ) -> Result<Self> {
        let (sh, _, se) = task.sizes();
        check_actions(&task, human.as_ref())?;
        let gs = g.shape();
        if gs[1] != sh || (gs[0] != 1 && gs[0] != se) {
            return Err(CoreError::model("g", "does not fit the task"));
        }
        let ar = task.robot_actions();
        if !asks.is_empty() && asks.len() != ar {
            return Err(CoreError::model(
                "asks",
                format!("has {} entries, the robot has {ar} actions", asks.len()),
            ));
        }
        let wait = match (safety_stop, task.robot_wait()) {
            (true, None) => {
                return Err(CoreError::model(
                    "robot_wait",
                    "the safety stop needs the robot's no-op action (robot_wait)",
                ))
            }
            (_, w) => w.unwrap_or(0),
        };
        let mut rng = Pcg64::seed_from_u64(seed);
        let state = task.initial_state(&mut rng);
        human.reset(&mut rng);
        Ok(World {
            task,
            human,
            g,
            safety_stop,
            wait,
            asks: if asks.is_empty() {
                vec![false; ar]
            } else {
                asks
            },
            rng,
            state,
        })
    }

    pub fn task(&self) -> &Arc<FactoredTask> {
        &self.task
    }
    /// `(s_H, s_R, s_E)`.
    pub fn state(&self) -> (usize, usize, usize) {
        self.state
    }
    /// The task state's joint index (what the robot observes).
    pub fn observed(&self) -> u64 {
        let (h, r, e) = self.state;
        self.task.join(h, r, e)
    }
    /// The simulated human's latent state.
    pub fn latent(&self) -> usize {
        self.human.latent()
    }
    pub fn done(&self) -> bool {
        self.task.env_terminal(self.state.2)
    }
    /// Whether the safety stop holds the robot now.
    pub fn stop_engaged(&self) -> bool {
        let (h, r, _) = self.state;
        self.safety_stop && self.task.near(h, r)
    }

    /// Execute the robot's `action` (held by the safety stop when engaged) beside the
    /// simulated human's own.
    pub fn step(&mut self, action: usize) -> Result<Outcome> {
        let ar = self.task.robot_actions();
        if action >= ar {
            return Err(CoreError::data(
                "action",
                format!("{action} is outside 0..{ar}"),
            ));
        }
        let (h, r, e) = self.state;
        if self.task.env_terminal(e) {
            return Err(CoreError::data("action", "the task is already done"));
        }
        let stopped = self.stop_engaged();
        let executed = if stopped { self.wait } else { action };
        let s_a = observe(&self.g, e, h, executed, self.human.as_ref())?;
        let ah = self.human.act(s_a, &mut self.rng);
        self.human.advance(s_a, ah, &mut self.rng);
        let st = self.task.step(h, r, e, ah, executed, self.rng.gen::<f64>());
        let said = self.human.say(self.asks[executed], &mut self.rng);
        self.state = (st.human as usize, st.robot as usize, st.env as usize);
        Ok(Outcome {
            executed,
            stopped,
            human_action: ah,
            said,
            reward: st.reward,
            terminal: st.terminal,
        })
    }
}

/// Run one closed-loop episode of `planner` (which must plan on `model`) in a world of
/// `model`'s task with `human`.
pub fn run_episode(
    model: &Arc<RobotPomdp>,
    planner: &mut Despot,
    human: Box<dyn SimHuman>,
    g: &ObservedMap,
    opts: &WorldOptions,
    interrupt: &dyn Fn() -> bool,
) -> Result<EpisodeRecord> {
    let same = std::ptr::eq(
        Arc::as_ptr(planner.model()) as *const u8,
        Arc::as_ptr(model) as *const u8,
    );
    if !same {
        return Err(CoreError::data(
            "planner",
            "plans on another model than the robot POMDP given",
        ));
    }
    if opts.max_steps == 0 {
        return Err(CoreError::config("max_steps", "must be >= 1, got 0"));
    }
    let asks = model
        .responses()
        .map(|r| r.asks.clone())
        .unwrap_or_default();
    let mut world = World::new(
        model.task().clone(),
        human,
        g.clone(),
        opts.safety_stop,
        asks,
        opts.seed,
    )?;
    let k = model.num_latent();
    let mut belief = ExactBelief::new(
        model.as_ref(),
        world.observed(),
        model.human().b_x().to_vec(),
    )?;
    let mut rec = EpisodeRecord::default();
    let push_state = |rec: &mut EpisodeRecord, w: &World, b: &ExactBelief| {
        let (h, r, e) = w.state();
        rec.human.push(h as u32);
        rec.robot.push(r as u32);
        rec.env.push(e as u32);
        rec.latent.push(w.latent() as u32);
        rec.belief.extend_from_slice(b.probs());
    };
    let push_stats = |rec: &mut EpisodeRecord, p: &Despot| {
        let st = p.last_stats().cloned().unwrap_or_default();
        rec.trials.push(st.trials);
        rec.gap.push(st.gap);
        rec.decision_s.push(st.time_s);
        rec.reused_tree.push(st.reused_tree);
    };
    let gamma = model.task().discount();
    let mut discount = 1.0;
    let mut action = planner.plan(&belief, interrupt)?;
    // The belief's own random numbers (the exact update draws none, kept for the API).
    let mut brng = Pcg64::seed_from_u64(opts.seed ^ 0x5EED_BE11_EF00_0001);
    for t in 0..opts.max_steps {
        push_state(&mut rec, &world, &belief);
        push_stats(&mut rec, planner);
        let executed = if world.stop_engaged() {
            world.wait
        } else {
            action
        };
        if opts.interleaved && t + 1 < opts.max_steps {
            planner.plan_during(&belief, executed, interrupt)?;
        }
        let out = world.step(action)?;
        rec.human_action.push(out.human_action as u32);
        rec.robot_action.push(action as u32);
        rec.robot_executed.push(out.executed as u32);
        rec.reward.push(out.reward);
        rec.safety_stop.push(out.stopped);
        rec.said.push(out.said.map_or(-1, |x| x as i32));
        rec.total_reward += out.reward;
        rec.discounted_return += discount * out.reward;
        discount *= gamma;
        let said = out.said.map_or(0, |x| x + 1);
        let obs = model.observe(world.observed(), said);
        let reset = belief
            .update(model.as_ref(), out.executed, obs, &mut brng)
            .is_err();
        if reset {
            belief = ExactBelief::new(model.as_ref(), world.observed(), vec![1.0 / k as f64; k])?;
        }
        rec.belief_reset.push(reset);
        if out.terminal {
            rec.done = true;
            break;
        }
        if t + 1 == opts.max_steps {
            break;
        }
        action = if opts.interleaved {
            planner.action_after(obs, &belief, interrupt)?
        } else if reset {
            planner.plan(&belief, interrupt)?
        } else {
            // Keeps the subtree under (executed, obs) when `reuse_min` allows it.
            let now = std::time::Instant::now();
            planner.plan_after(now, out.executed, obs, &belief, interrupt)?
        };
    }
    push_state(&mut rec, &world, &belief);
    Ok(rec)
}

/// Flat human-only traces: trace `i` is steps `offsets[i]..offsets[i + 1]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HumanTraces {
    pub s: Vec<i64>,
    pub a: Vec<i64>,
    pub x: Vec<i64>,
    pub offsets: Vec<i64>,
}

/// Human-only traces for learning: the human acts on `s_A = g(s_E0, s_H, wait)` with the
/// robot idle; a trace ends after `length` steps or, with `finish_after`, once the human
/// has finished that many counted activities.
pub fn human_traces(
    task: &FactoredTask,
    human: &mut dyn SimHuman,
    g: &ObservedMap,
    n_traces: usize,
    length: usize,
    finish_after: Option<usize>,
    seed: u64,
) -> Result<HumanTraces> {
    if n_traces == 0 || length == 0 {
        return Err(CoreError::config(
            "n_traces",
            format!("n_traces and length must be >= 1, got {n_traces} and {length}"),
        ));
    }
    let cap = crate::amm::sample::MAX_SAMPLE_STEPS;
    if n_traces.checked_mul(length).is_none_or(|t| t > cap) {
        return Err(CoreError::config(
            "n_traces",
            format!(
                "{n_traces} traces x {length} steps exceed the maximum {cap} steps of one call"
            ),
        ));
    }
    check_actions(task, human)?;
    let wait = task.robot_wait().unwrap_or(0);
    let (mut s, mut a, mut x, mut offsets) = (Vec::new(), Vec::new(), Vec::new(), vec![0i64]);
    for i in 0..n_traces {
        let mut rng = Pcg64::seed_from_u64(seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let (mut h, _, e) = task.initial_state(&mut rng);
        human.reset(&mut rng);
        for _ in 0..length {
            let s_a = observe(g, e, h, wait, human)?;
            let ah = human.act(s_a, &mut rng);
            s.push(s_a as i64);
            a.push(ah as i64);
            x.push(human.latent() as i64);
            human.advance(s_a, ah, &mut rng);
            h = task.human().draw(0, h, ah, rng.gen::<f64>()).0 as usize;
            if finish_after.is_some_and(|n| human.finished() >= n) {
                break;
            }
        }
        offsets.push(s.len() as i64);
    }
    Ok(HumanTraces { s, a, x, offsets })
}
