//! What the closed loop steps (thesis Sec. 5.6): a [`World`] holds the true state, executes
//! the robot's action beside its teammate's and shows the robot an observation of its
//! model.
//!
//! * [`TaskWorld`]: a factored task with a [`Teammate`] on the human side and the world's
//!   safety stop (Sec. 5.6.1: the robot is held with its no-op while within the safety
//!   radius of the human, so it stays halted until the human leaves). The robot plans on a
//!   robot POMDP of the task; the world is never that model: the human's actions come from
//!   the teammate.
//! * [`ModelWorld`]: a POMDP simulating itself (Tiger, RockSample, ...): the model with its
//!   own seeded generator samples the true outcome.

use super::policy::Seen;
use super::teammate::Teammate;
use super::traces::check_actions;
use crate::error::{CoreError, Result};
use crate::planning::belief::{Belief, BeliefFallback, ExactBelief, ParticleBelief};
use crate::planning::pomdp::{draw_with_rest, Obs, Pomdp, State};
use crate::robot::{ObservedMap, RobotPomdp};
use crate::task::FactoredTask;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::sync::Arc;

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// The robot's action as executed (its no-op under the safety stop).
    pub executed: usize,
    pub stopped: bool,
    /// The teammate's action (task worlds).
    pub human_action: Option<usize>,
    /// The teammate said "I am going to `<intent>`".
    pub said: Option<usize>,
    pub reward: f64,
    pub terminal: bool,
    /// The robot's observation in the world's model.
    pub obs: Obs,
}

/// The belief the loop keeps: exact over `x_H` (task worlds, mixed observability) or
/// particles.
#[derive(Debug, Clone)]
pub enum RobotBelief {
    Exact(ExactBelief),
    Particle(ParticleBelief),
    /// A task world without a robot model keeps none.
    None,
}

impl RobotBelief {
    pub fn as_dyn(&self) -> Option<&dyn Belief> {
        match self {
            RobotBelief::Exact(b) => Some(b),
            RobotBelief::Particle(b) => Some(b),
            RobotBelief::None => None,
        }
    }
    fn update(
        &mut self,
        model: &dyn Pomdp,
        action: usize,
        obs: Obs,
        rng: &mut dyn rand::RngCore,
    ) -> Result<BeliefFallback> {
        match self {
            RobotBelief::Exact(b) => b.update(model, action, obs, rng),
            RobotBelief::Particle(b) => b.update(model, action, obs, rng),
            RobotBelief::None => Ok(BeliefFallback::None),
        }
    }
    /// The exact belief's probabilities over the hidden part.
    pub fn probs(&self) -> Option<&[f64]> {
        match self {
            RobotBelief::Exact(b) => Some(b.probs()),
            RobotBelief::Particle(_) | RobotBelief::None => None,
        }
    }
}

/// The world side of the loop (module docs).
pub trait World: Send + Sync {
    /// The model whose belief the loop keeps (none for a bare task).
    fn model(&self) -> Option<Arc<dyn Pomdp>>;
    /// The loop's initial belief (drawn once, before the first step).
    fn initial_belief(&mut self) -> Result<RobotBelief>;
    /// The true state's index: the joint task state, or the POMDP's state.
    fn state_index(&self) -> u64;
    /// `(s_H, s_R, s_E)` of a task world.
    fn task_state(&self) -> Option<(usize, usize, usize)> {
        None
    }
    /// The teammate's observable state if the robot did `action` now.
    fn human_view(&self, _action: usize) -> Result<Option<usize>> {
        Ok(None)
    }
    fn latent(&self) -> Option<usize> {
        None
    }
    fn teammate(&mut self) -> Option<&mut dyn Teammate> {
        None
    }
    /// The teammate's actions (task worlds).
    fn human_actions(&self) -> Option<usize> {
        None
    }
    fn stop_engaged(&self) -> bool {
        false
    }
    fn wait(&self) -> usize {
        0
    }
    fn num_actions(&self) -> usize;
    fn discount(&self) -> f64;
    /// Execute the robot's `action` (held by the safety stop when engaged).
    fn step(&mut self, t: usize, action: usize) -> Result<Outcome>;
    /// Update the loop's belief with the step; `Ok(true)` when it had to be reset.
    fn update(&mut self, belief: &mut RobotBelief, out: &Outcome)
        -> Result<(bool, BeliefFallback)>;
    /// The robot action indices that ask the human.
    fn asks(&self, _action: usize) -> bool {
        false
    }
    /// What the robot saw (for policies).
    fn seen(&self, t: usize, out: &Outcome, reset: bool) -> Seen {
        Seen {
            t,
            executed: out.executed,
            obs: out.obs,
            reset,
            state: self.task_state(),
            said: out.said,
        }
    }
}

/// A factored task with a teammate (module docs). Without a robot model the loop keeps no
/// belief and the robot's observation is the joint task state (an environment's agent).
pub struct TaskWorld {
    model: Option<Arc<RobotPomdp>>,
    task: Arc<FactoredTask>,
    teammate: Box<dyn Teammate>,
    g: ObservedMap,
    safety_stop: bool,
    wait: usize,
    asks: Vec<bool>,
    rng: Pcg64,
    /// The belief's own random numbers (the exact update draws none, kept for the API).
    brng: Pcg64,
    state: (usize, usize, usize),
}

impl TaskWorld {
    /// Check `teammate` and `g` against `model`'s task, draw the initial state from `seed`,
    /// reset the teammate. The robot actions of `model` that ask are its response model's.
    pub fn new(
        model: Arc<RobotPomdp>,
        teammate: Box<dyn Teammate>,
        g: ObservedMap,
        safety_stop: bool,
        seed: u64,
    ) -> Result<Self> {
        let task = model.task().clone();
        Self::build(task, Some(model), teammate, g, safety_stop, seed)
    }

    /// The same world of a bare task: no robot model, no belief, no asks.
    pub fn of_task(
        task: Arc<FactoredTask>,
        teammate: Box<dyn Teammate>,
        g: ObservedMap,
        safety_stop: bool,
        seed: u64,
    ) -> Result<Self> {
        Self::build(task, None, teammate, g, safety_stop, seed)
    }

    fn build(
        task: Arc<FactoredTask>,
        model: Option<Arc<RobotPomdp>>,
        mut teammate: Box<dyn Teammate>,
        g: ObservedMap,
        safety_stop: bool,
        seed: u64,
    ) -> Result<Self> {
        let (sh, _, se) = task.sizes();
        if let Some(n) = teammate.num_actions() {
            check_actions(&task, n)?;
        }
        let gs = g.shape();
        if gs[1] != sh || (gs[0] != 1 && gs[0] != se) {
            return Err(CoreError::model("g", "does not fit the task"));
        }
        let ar = task.robot_actions();
        let asks = model
            .as_ref()
            .and_then(|m| m.responses())
            .map(|r| r.asks.clone())
            .unwrap_or_else(|| vec![false; ar]);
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
        teammate.reset(&mut rng);
        Ok(TaskWorld {
            model,
            task,
            teammate,
            g,
            safety_stop,
            wait,
            asks,
            rng,
            brng: Pcg64::seed_from_u64(seed ^ 0x5EED_BE11_EF00_0001),
            state,
        })
    }

    fn observe(&self, e: usize, h: usize, ar: usize) -> Result<usize> {
        let s_a = self.g.get(e, h, ar);
        match self.teammate.num_states() {
            Some(n) if s_a >= n => Err(CoreError::model(
                "g",
                format!("maps to {s_a}, outside the teammate's 0..{n}"),
            )),
            _ => Ok(s_a),
        }
    }
}

impl World for TaskWorld {
    fn model(&self) -> Option<Arc<dyn Pomdp>> {
        self.model.clone().map(|m| m as Arc<dyn Pomdp>)
    }
    fn initial_belief(&mut self) -> Result<RobotBelief> {
        let Some(m) = &self.model else {
            return Ok(RobotBelief::None);
        };
        let b = ExactBelief::new(m.as_ref(), self.state_index(), m.human().b_x().to_vec())?;
        Ok(RobotBelief::Exact(b))
    }
    fn state_index(&self) -> u64 {
        let (h, r, e) = self.state;
        self.task.join(h, r, e)
    }
    fn task_state(&self) -> Option<(usize, usize, usize)> {
        Some(self.state)
    }
    fn human_view(&self, action: usize) -> Result<Option<usize>> {
        let (h, _, e) = self.state;
        let executed = if self.stop_engaged() {
            self.wait
        } else {
            action
        };
        self.observe(e, h, executed).map(Some)
    }
    fn latent(&self) -> Option<usize> {
        self.teammate.latent()
    }
    fn teammate(&mut self) -> Option<&mut dyn Teammate> {
        Some(self.teammate.as_mut())
    }
    fn human_actions(&self) -> Option<usize> {
        Some(self.task.human_actions())
    }
    fn stop_engaged(&self) -> bool {
        let (h, r, _) = self.state;
        self.safety_stop && self.task.near(h, r)
    }
    fn wait(&self) -> usize {
        self.wait
    }
    fn num_actions(&self) -> usize {
        self.task.robot_actions()
    }
    fn discount(&self) -> f64 {
        self.task.discount()
    }
    fn asks(&self, action: usize) -> bool {
        self.asks.get(action).copied().unwrap_or(false)
    }

    fn step(&mut self, t: usize, action: usize) -> Result<Outcome> {
        let (h, r, e) = self.state;
        if self.task.env_terminal(e) {
            return Err(CoreError::data("action", "the task is already done"));
        }
        let stopped = self.stop_engaged();
        let executed = if stopped { self.wait } else { action };
        let s_a = self.observe(e, h, executed)?;
        let ah = self.teammate.act(t, s_a, &mut self.rng)?;
        let n = self.task.human_actions();
        if ah >= n {
            return Err(CoreError::data(
                "human_action",
                format!(
                    "the {} teammate chose {ah}, outside 0..{n}",
                    self.teammate.kind()
                ),
            ));
        }
        self.teammate.advance(s_a, ah, &mut self.rng);
        let st = self.task.step(h, r, e, ah, executed, self.rng.gen::<f64>());
        let said = self.teammate.say(t, self.asks[executed], &mut self.rng);
        self.state = (st.human as usize, st.robot as usize, st.env as usize);
        let observed = self.state_index();
        Ok(Outcome {
            executed,
            stopped,
            human_action: Some(ah),
            said,
            reward: st.reward,
            terminal: st.terminal,
            obs: match &self.model {
                Some(m) => m.observe(observed, said.map_or(0, |x| x + 1)),
                None => observed,
            },
        })
    }

    fn update(
        &mut self,
        belief: &mut RobotBelief,
        out: &Outcome,
    ) -> Result<(bool, BeliefFallback)> {
        let Some(m) = self.model.as_deref() else {
            return Ok((false, BeliefFallback::None));
        };
        let reset = belief
            .update(m, out.executed, out.obs, &mut self.brng)
            .is_err();
        if reset {
            // The observation had probability 0 under the robot's model: uniform over x_H
            // at the observed state.
            let k = m.num_latent();
            *belief = RobotBelief::Exact(ExactBelief::new(
                m,
                self.state_index(),
                vec![1.0 / k as f64; k],
            )?);
        }
        Ok((reset, BeliefFallback::None))
    }
}

/// Which belief the robot keeps in a [`ModelWorld`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BeliefKind {
    Particle { num_particles: usize },
    Exact,
}

/// A POMDP simulating itself (module docs). One generator, seeded once, draws the initial
/// belief, the true state, each step's outcome and the belief updates, in that order.
pub struct ModelWorld {
    model: Arc<dyn Pomdp>,
    kind: BeliefKind,
    rng: Pcg64,
    state: State,
}

impl ModelWorld {
    pub fn new(model: Arc<dyn Pomdp>, kind: BeliefKind, seed: u64) -> Self {
        ModelWorld {
            model,
            kind,
            rng: Pcg64::seed_from_u64(seed),
            state: 0,
        }
    }
}

impl World for ModelWorld {
    fn model(&self) -> Option<Arc<dyn Pomdp>> {
        Some(self.model.clone())
    }
    fn initial_belief(&mut self) -> Result<RobotBelief> {
        let m = self.model.as_ref();
        let rng = &mut self.rng;
        Ok(match self.kind {
            BeliefKind::Particle { num_particles } => {
                let b = ParticleBelief::initial(m, num_particles, rng)?;
                self.state = b.particles()[rng.gen_range(0..b.particles().len())];
                RobotBelief::Particle(b)
            }
            BeliefKind::Exact => {
                let b = ExactBelief::initial(m, rng)?;
                let table: Vec<(usize, f64)> = b.probs().iter().cloned().enumerate().collect();
                let x = draw_with_rest(&table, rng.gen::<f64>()).0;
                let mixed = m.mixed().ok_or_else(|| {
                    CoreError::model(
                        "model",
                        format!("{} has no mixed-observability part", m.name()),
                    )
                })?;
                self.state = mixed.join(b.observed(), x);
                RobotBelief::Exact(b)
            }
        })
    }
    fn state_index(&self) -> u64 {
        self.state
    }
    fn num_actions(&self) -> usize {
        self.model.num_actions()
    }
    fn discount(&self) -> f64 {
        self.model.discount()
    }
    fn step(&mut self, _t: usize, action: usize) -> Result<Outcome> {
        let st = self.model.step(self.state, action, self.rng.gen::<f64>());
        self.state = st.next;
        Ok(Outcome {
            executed: action,
            stopped: false,
            human_action: None,
            said: None,
            reward: st.reward,
            terminal: st.terminal,
            obs: st.obs,
        })
    }
    fn update(
        &mut self,
        belief: &mut RobotBelief,
        out: &Outcome,
    ) -> Result<(bool, BeliefFallback)> {
        if out.terminal {
            // The episode ends: no belief after the terminal step.
            return Ok((false, BeliefFallback::None));
        }
        let f = belief.update(self.model.as_ref(), out.executed, out.obs, &mut self.rng)?;
        Ok((false, f))
    }
}
