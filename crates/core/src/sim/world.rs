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

/// Run one closed-loop episode of `planner` (which must plan on `model`) with `human`.
pub fn run_episode(
    model: &Arc<RobotPomdp>,
    planner: &mut Despot,
    human: &mut dyn SimHuman,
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
    let task: &FactoredTask = model.task();
    let (sh, _, se) = task.sizes();
    check_actions(task, human)?;
    let gs = g.shape();
    if gs[1] != sh || (gs[0] != 1 && gs[0] != se) {
        return Err(CoreError::model("g", "does not fit the task"));
    }
    let wait = match (opts.safety_stop, task.robot_wait()) {
        (true, None) => {
            return Err(CoreError::model(
                "robot_wait",
                "the safety stop needs the robot's no-op action (robot_wait)",
            ))
        }
        (_, w) => w.unwrap_or(0),
    };
    let k = model.num_latent();
    let mut rng = Pcg64::seed_from_u64(opts.seed);
    let (mut h, mut r, mut e) = task.initial_state(&mut rng);
    human.reset(&mut rng);
    let mut belief = ExactBelief::new(
        model.as_ref(),
        task.join(h, r, e),
        model.human().b_x().to_vec(),
    )?;
    let mut rec = EpisodeRecord::default();
    let push_state = |rec: &mut EpisodeRecord, h, r, e, x: usize, b: &ExactBelief| {
        rec.human.push(h as u32);
        rec.robot.push(r as u32);
        rec.env.push(e as u32);
        rec.latent.push(x as u32);
        rec.belief.extend_from_slice(b.probs());
    };
    let push_stats = |rec: &mut EpisodeRecord, p: &Despot| {
        let st = p.last_stats().cloned().unwrap_or_default();
        rec.trials.push(st.trials);
        rec.gap.push(st.gap);
        rec.decision_s.push(st.time_s);
        rec.reused_tree.push(st.reused_tree);
    };
    let gamma = task.discount();
    let mut discount = 1.0;
    let mut action = planner.plan(&belief, interrupt)?;
    for t in 0..opts.max_steps {
        push_state(&mut rec, h, r, e, human.latent(), &belief);
        push_stats(&mut rec, planner);
        let stop = opts.safety_stop && task.near(h, r);
        let executed = if stop { wait } else { action };
        if opts.interleaved && t + 1 < opts.max_steps {
            planner.plan_during(&belief, executed, interrupt)?;
        }
        let s_a = observe(g, e, h, executed, human)?;
        let ah = human.act(s_a, &mut rng);
        human.advance(s_a, ah, &mut rng);
        let st = task.step(h, r, e, ah, executed, rng.gen::<f64>());
        rec.human_action.push(ah as u32);
        rec.robot_action.push(action as u32);
        rec.robot_executed.push(executed as u32);
        rec.reward.push(st.reward);
        rec.safety_stop.push(stop);
        rec.total_reward += st.reward;
        rec.discounted_return += discount * st.reward;
        discount *= gamma;
        (h, r, e) = (st.human as usize, st.robot as usize, st.env as usize);
        let obs = task.join(h, r, e);
        let reset = belief
            .update(model.as_ref(), executed, obs, &mut rng)
            .is_err();
        if reset {
            belief = ExactBelief::new(model.as_ref(), obs, vec![1.0 / k as f64; k])?;
        }
        rec.belief_reset.push(reset);
        if st.terminal {
            rec.done = true;
            break;
        }
        if t + 1 == opts.max_steps {
            break;
        }
        action = if opts.interleaved {
            planner.action_after(obs, &belief, interrupt)?
        } else {
            planner.plan(&belief, interrupt)?
        };
    }
    push_state(&mut rec, h, r, e, human.latent(), &belief);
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
