//! The robot side of the closed loop: a [`Policy`] chooses the robot's action for the
//! coming step from what the loop shows it ([`View`]), may search while that step executes
//! (interleaving, thesis Sec. 5.5.2), and hears what the step showed.
//!
//! * [`DespotPolicy`]: R-DESPOT on a robot POMDP. On the loop's own model it plans on the
//!   loop's exact belief (silent, or with messages when the model has them). On a coarser
//!   model, the silent POMDP of a communication task (Sec. 6.11.1), it keeps its own belief
//!   over that model's states: the world's progress state is divided by the stride, a
//!   message is its no-op; with `listen`, what the human says enters that belief by Bayes'
//!   rule with the response model. With [`CommRules`] the hand-crafted rules pick messages.
//! * [`ScriptedPolicy`]: a fixed sequence of actions.

use super::rules::{CommRules, RulesMemory};
use crate::error::{CoreError, Result};
use crate::planning::belief::{Belief, ExactBelief};
use crate::planning::despot::{Despot, SearchStats};
use crate::planning::pomdp::Obs;
use crate::robot::{Responses, RobotPomdp};
use rand::SeedableRng;
use rand_pcg::Pcg64;
use std::sync::Arc;

/// What the last step showed the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seen {
    /// The step's index.
    pub t: usize,
    /// The robot's action as executed (its no-op under the safety stop).
    pub executed: usize,
    /// The loop model's observation.
    pub obs: Obs,
    /// The loop's belief could not explain it and was reset.
    pub reset: bool,
    /// `(s_H, s_R, s_E)` after the step (task worlds).
    pub state: Option<(usize, usize, usize)>,
    pub said: Option<usize>,
}

/// What a policy sees when it decides.
pub struct View<'a> {
    pub t: usize,
    pub max_steps: usize,
    /// `(s_H, s_R, s_E)` of a task world.
    pub state: Option<(usize, usize, usize)>,
    /// The task state's joint index (task worlds) or the world's state.
    pub observed: u64,
    pub stop_engaged: bool,
    /// The robot's no-op.
    pub wait: usize,
    /// The loop's belief over its model (none in a bare task world).
    pub belief: Option<&'a dyn Belief>,
    /// The last step, `None` before the first.
    pub last: Option<Seen>,
}

/// The robot's decision rule (module docs).
pub trait Policy {
    /// The robot action for step `v.t`.
    fn decide(&mut self, v: &View, interrupt: &dyn Fn() -> bool) -> Result<usize>;
    /// Step `v.t` is about to execute `chosen` (`executed` after the safety stop) and a
    /// later step follows: an interleaved planner searches now.
    fn executing(
        &mut self,
        _v: &View,
        _chosen: usize,
        _executed: usize,
        _interrupt: &dyn Fn() -> bool,
    ) -> Result<()> {
        Ok(())
    }
    /// After the step, with `v` showing the new state: policies with their own belief
    /// update it.
    fn observed(&mut self, _v: &View, _seen: &Seen) -> Result<()> {
        Ok(())
    }
    /// The statistics of the last decision.
    fn stats(&self) -> SearchStats {
        SearchStats::default()
    }
}

/// How a planner on another model than the loop's sees the loop's world.
#[derive(Debug, Clone)]
struct Projection {
    model: Arc<RobotPomdp>,
    /// World progress state `e` is the model's `e / stride`.
    stride: usize,
    /// World robot actions from here on are messages (the model's no-op).
    messages_from: usize,
    wait: usize,
    belief: ExactBelief,
    /// The world's response model, when the robot listens.
    listen: Option<Responses>,
}

/// What an R-DESPOT policy keeps between calls (the planner itself is lent per call, so a
/// Python `Planner` stays usable).
pub struct DespotState {
    pub interleaved: bool,
    listen: bool,
    projection: Option<Projection>,
    rules: Option<(Arc<CommRules>, RulesMemory)>,
    /// The planner's own action for the coming step (without the rules' message).
    base: Option<usize>,
    stats: SearchStats,
}

impl DespotState {
    /// `listen`: a planner on a coarser model hears what the human says (the hand-crafted
    /// robot does; the silent one does not). `rules`: the hand-crafted messages.
    pub fn new(interleaved: bool, listen: bool, rules: Option<Arc<CommRules>>) -> Self {
        DespotState {
            interleaved,
            listen,
            projection: None,
            rules: rules.map(|r| (r, RulesMemory::default())),
            base: None,
            stats: SearchStats::default(),
        }
    }

    /// Bind to the loop's `world` model and the planner's `planned`; the initial belief of a
    /// projection is the planned model's prior at the world's first state.
    pub fn begin(
        &mut self,
        world: &Arc<RobotPomdp>,
        planned: Option<&Arc<RobotPomdp>>,
        observed: u64,
    ) -> Result<()> {
        self.base = None;
        if let Some((_, mem)) = &mut self.rules {
            *mem = RulesMemory::default();
        }
        let planned = match planned {
            Some(p) if !Arc::ptr_eq(p, world) => p,
            _ => {
                if self.rules.is_some() {
                    return Err(CoreError::config(
                        "rules",
                        "the hand-crafted rules run on the silent POMDP's planner, not the \
                         loop's own model",
                    ));
                }
                self.projection = None;
                return Ok(());
            }
        };
        let (wt, pt) = (world.task(), planned.task());
        let ((wh, wr, we), (ph, pr, pe)) = (wt.sizes(), pt.sizes());
        if wh != ph || wr != pr || pe == 0 || we % pe != 0 {
            return Err(CoreError::data(
                "planner",
                format!(
                    "plans on a task of sizes ({ph}, {pr}, {pe}), which is no projection of \
                     the loop's ({wh}, {wr}, {we})"
                ),
            ));
        }
        if planned.num_latent() != world.num_latent() {
            return Err(CoreError::data(
                "planner",
                format!(
                    "plans with {} intents, the loop's model has {}",
                    planned.num_latent(),
                    world.num_latent()
                ),
            ));
        }
        let wait = pt.robot_wait().ok_or_else(|| {
            CoreError::model(
                "robot_wait",
                "a planner on another model needs its no-op action for the messages",
            )
        })?;
        let stride = we / pe;
        let (h, r, e) = wt.split(observed);
        let base = pt.join(h, r, e / stride);
        let belief = ExactBelief::new(planned.as_ref(), base, planned.human().b_x().to_vec())?;
        self.projection = Some(Projection {
            model: planned.clone(),
            stride,
            messages_from: pt.robot_actions(),
            wait,
            belief,
            listen: if self.listen {
                world.responses().cloned()
            } else {
                None
            },
        });
        Ok(())
    }
}

/// R-DESPOT in the loop: the planner lent for the call, its state kept by the caller.
pub struct DespotPolicy<'a> {
    pub planner: &'a mut Despot,
    pub state: &'a mut DespotState,
}

/// The last step in the planner's own model: `(executed, obs, reset)`.
fn last_in(p: &Option<Projection>, last: Option<Seen>) -> Option<(usize, Obs, bool)> {
    last.map(|s| match p {
        None => (s.executed, s.obs, s.reset),
        Some(p) => (p.base_action(s.executed), p.belief.observed(), false),
    })
}

impl Projection {
    fn base_action(&self, executed: usize) -> usize {
        if executed >= self.messages_from {
            self.wait
        } else {
            executed
        }
    }
    /// The world's `(s_H, s_R, s_E)` as the planned model's joint task state.
    fn base_state(&self, (h, r, e): (usize, usize, usize)) -> u64 {
        self.model.task().join(h, r, e / self.stride)
    }
}

/// Bayes' rule with the response model for what the human said unasked or answering
/// (thesis Sec. 6.8), as the hand-crafted robot listens: `like[x] = speak * p_t` for the
/// named intent, `speak * (1 - p_t) / (K - 1)` for the others. `None` when nothing is left.
fn listened(probs: &[f64], said: usize, asked: bool, r: &Responses) -> Option<Vec<f64>> {
    let k = probs.len();
    let speak = if asked { r.p_r } else { r.p_a };
    let other = speak * (1.0 - r.p_t) / (k.saturating_sub(1).max(1)) as f64;
    let post: Vec<f64> = (0..k)
        .map(|x| probs[x] * if x == said { speak * r.p_t } else { other })
        .collect();
    let z = pairwise_sum(&post);
    (z > 0.0).then(|| post.iter().map(|p| p / z).collect())
}

/// The sum in numpy's pairwise order (8 partial sums in blocks of up to 128), so the
/// hand-crafted robot's belief is the one its former Python loop computed, bit for bit.
fn pairwise_sum(a: &[f64]) -> f64 {
    let n = a.len();
    if n < 8 {
        return a.iter().fold(0.0, |s, &x| s + x);
    }
    if n <= 128 {
        let mut r = [0.0; 8];
        r.copy_from_slice(&a[..8]);
        let whole = n - n % 8;
        let mut i = 8;
        while i < whole {
            for j in 0..8 {
                r[j] += a[i + j];
            }
            i += 8;
        }
        let mut s = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for &x in &a[whole..] {
            s += x;
        }
        return s;
    }
    let half = (n / 2) - (n / 2) % 8;
    pairwise_sum(&a[..half]) + pairwise_sum(&a[half..])
}

impl Policy for DespotPolicy<'_> {
    fn decide(&mut self, v: &View, interrupt: &dyn Fn() -> bool) -> Result<usize> {
        let (planner, st) = (&mut *self.planner, &mut *self.state);
        let belief: &dyn Belief = match &st.projection {
            Some(p) => &p.belief,
            None => v.belief.ok_or_else(no_belief)?,
        };
        let action = match last_in(&st.projection, v.last) {
            None => planner.plan(belief, interrupt)?,
            Some((_, obs, _)) if st.interleaved => planner.action_after(obs, belief, interrupt)?,
            Some((_, _, true)) => planner.plan(belief, interrupt)?,
            Some((executed, obs, false)) => {
                // Keeps the subtree under (executed, obs) when `reuse_min` allows it.
                let now = std::time::Instant::now();
                planner.plan_after(now, executed, obs, belief, interrupt)?
            }
        };
        st.stats = planner.last_stats().cloned().unwrap_or_default();
        st.base = Some(action);
        if let (Some((rules, mem)), Some(p), Some(state)) = (&st.rules, &st.projection, v.state) {
            if let Some(m) = rules.choose(state, p.belief.probs(), v.t, mem, v.stop_engaged) {
                return Ok(m);
            }
        }
        Ok(action)
    }

    fn executing(
        &mut self,
        v: &View,
        chosen: usize,
        executed: usize,
        interrupt: &dyn Fn() -> bool,
    ) -> Result<()> {
        let (planner, st) = (&mut *self.planner, &*self.state);
        if !st.interleaved {
            return Ok(());
        }
        let (belief, base): (&dyn Belief, usize) = match &st.projection {
            None => (v.belief.ok_or_else(no_belief)?, executed),
            // A message, or the safety stop: the arm waits.
            Some(p) if chosen >= p.messages_from || executed != chosen => (&p.belief, p.wait),
            Some(p) => (&p.belief, executed),
        };
        planner.plan_during(belief, base, interrupt)
    }

    fn observed(&mut self, _v: &View, seen: &Seen) -> Result<()> {
        let st = &mut *self.state;
        if let (Some((rules, mem)), Some(p)) = (&mut st.rules, &st.projection) {
            rules.heard(seen.t, seen.executed, p.messages_from, mem);
        }
        let (p, state) = match (&mut st.projection, seen.state) {
            (Some(p), Some(s)) => (p, s),
            _ => return Ok(()),
        };
        let base = p.base_state(state);
        let obs = p.model.observe(base, 0);
        let k = p.model.num_latent();
        // The exact update draws no random numbers; the generator is the API's.
        let mut brng = Pcg64::seed_from_u64(0);
        let exec = p.base_action(seen.executed);
        if p.belief
            .update(p.model.as_ref(), exec, obs, &mut brng)
            .is_err()
        {
            // Impossible under the robot's model: start afresh.
            p.belief = ExactBelief::new(p.model.as_ref(), base, vec![1.0 / k as f64; k])?;
        }
        if let (Some(said), Some(resp)) = (seen.said, &p.listen) {
            let asked = resp.asks.get(seen.executed).copied().unwrap_or(false);
            if let Some(post) = listened(p.belief.probs(), said, asked, resp) {
                p.belief = ExactBelief::new(p.model.as_ref(), base, post)?;
            }
        }
        Ok(())
    }

    fn stats(&self) -> SearchStats {
        self.state.stats.clone()
    }
}

fn no_belief() -> CoreError {
    CoreError::model(
        "model",
        "an R-DESPOT robot needs the loop's robot POMDP, not a bare task",
    )
}

/// A robot whose actions come from outside (an environment's agent): [`ExternalPolicy::give`]
/// before each step.
#[derive(Debug, Clone, Default)]
pub struct ExternalPolicy {
    next: Option<usize>,
}

impl ExternalPolicy {
    pub fn give(&mut self, action: usize) {
        self.next = Some(action);
    }
}

impl Policy for ExternalPolicy {
    fn decide(&mut self, _v: &View, _interrupt: &dyn Fn() -> bool) -> Result<usize> {
        self.next.take().ok_or_else(|| {
            CoreError::data(
                "robot_action",
                "an external robot's step needs robot_action",
            )
        })
    }
}

/// A fixed sequence of robot actions; `then` after its end (or an error when `None`).
#[derive(Debug, Clone)]
pub struct ScriptedPolicy {
    pub actions: Vec<usize>,
    pub then: Option<usize>,
}

impl Policy for ScriptedPolicy {
    fn decide(&mut self, v: &View, _interrupt: &dyn Fn() -> bool) -> Result<usize> {
        match self.actions.get(v.t).copied().or(self.then) {
            Some(a) => Ok(a),
            None => Err(CoreError::data(
                "actions",
                format!(
                    "the script ends after {} steps; the episode needs step {} (give then=)",
                    self.actions.len(),
                    v.t
                ),
            )),
        }
    }
}

#[cfg(test)]
pub(super) fn listened_for_tests(
    probs: &[f64],
    said: usize,
    asked: bool,
    r: &Responses,
) -> Option<Vec<f64>> {
    listened(probs, said, asked, r)
}

#[cfg(test)]
pub(super) fn pairwise_sum_for_tests(a: &[f64]) -> f64 {
    pairwise_sum(a)
}
