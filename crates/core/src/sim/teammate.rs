//! The human side of the closed loop: a [`Teammate`] acts on its observable state
//! `s_A = g(s, a_R)` (thesis Sec. 5.4.1) and may say its intent after a step (Sec. 6.8).
//!
//! * [`Simulated`]: a simulated human ([`SimHuman`]: an AMM, or the non-Markovian
//!   [`crate::sim::IntentHuman`] of Ch. 5, with or without communication responses, which is
//!   the simulated study participant).
//! * [`ReplayedTrace`]: a recorded trace of actions (and what was said) replayed step by step.
//! * [`External`]: a person (a browser, a game partner): each step's action is pushed from
//!   outside with [`Teammate::give`] before the loop steps.
//!
//! The simulated human draws from the world's one generator in the order act, advance (then
//! the task's outcome, then say), so a seed gives the same episode as the world always did.

use super::human::SimHuman;
use crate::error::{CoreError, Result};
use rand::RngCore;

/// What a teammate does in the loop (module docs).
pub trait Teammate: Send + Sync {
    /// Start an episode.
    fn reset(&mut self, rng: &mut dyn RngCore);
    /// The action at step `t` from observable state `s_a`.
    fn act(&mut self, t: usize, s_a: usize, rng: &mut dyn RngCore) -> Result<usize>;
    /// After acting `a` at `s_a`: update the latent state before the next step.
    fn advance(&mut self, _s_a: usize, _a: usize, _rng: &mut dyn RngCore) {}
    /// After step `t`, in which the robot asked (`asked`) or not: `Some(intent)` when the
    /// teammate says "I am going to `<intent>`".
    fn say(&mut self, _t: usize, _asked: bool, _rng: &mut dyn RngCore) -> Option<usize> {
        None
    }
    /// The latent state (intent) when known (simulated humans, annotated traces).
    fn latent(&self) -> Option<usize> {
        None
    }
    /// Observable states it acts on, when it has a fixed number.
    fn num_states(&self) -> Option<usize> {
        None
    }
    /// Its actions, when it has a fixed number (else the task's human actions).
    fn num_actions(&self) -> Option<usize> {
        None
    }
    /// Whether its actions are pushed from outside ([`Teammate::give`]).
    fn external(&self) -> bool {
        false
    }
    /// Push the coming step's action and what the teammate said after it.
    fn give(&mut self, _action: usize, _said: Option<usize>) -> Result<()> {
        Err(CoreError::data(
            "human_action",
            "this teammate chooses its own actions; only an external teammate takes them",
        ))
    }
    /// A short name for messages and records ("simulated", "replayed", "external").
    fn kind(&self) -> &'static str;
}

/// A simulated human in the loop.
pub struct Simulated(pub Box<dyn SimHuman>);

impl Teammate for Simulated {
    fn reset(&mut self, rng: &mut dyn RngCore) {
        self.0.reset(rng);
    }
    fn act(&mut self, _t: usize, s_a: usize, rng: &mut dyn RngCore) -> Result<usize> {
        Ok(self.0.act(s_a, rng))
    }
    fn advance(&mut self, s_a: usize, a: usize, rng: &mut dyn RngCore) {
        self.0.advance(s_a, a, rng);
    }
    fn say(&mut self, _t: usize, asked: bool, rng: &mut dyn RngCore) -> Option<usize> {
        self.0.say(asked, rng)
    }
    fn latent(&self) -> Option<usize> {
        Some(self.0.latent())
    }
    fn num_states(&self) -> Option<usize> {
        Some(self.0.num_states())
    }
    fn num_actions(&self) -> Option<usize> {
        Some(self.0.num_actions())
    }
    fn kind(&self) -> &'static str {
        "simulated"
    }
}

/// A recorded trace: step `t` replays `actions[t]`, then says `said[t]` (if recorded).
#[derive(Debug, Clone)]
pub struct ReplayedTrace {
    actions: Vec<usize>,
    said: Vec<Option<usize>>,
    latent: Vec<Option<usize>>,
    t: usize,
}

impl ReplayedTrace {
    /// `said` and `latent` are empty or one entry per action (`latent` may have one more:
    /// the state after the last step).
    pub fn new(
        actions: Vec<usize>,
        said: Vec<Option<usize>>,
        latent: Vec<Option<usize>>,
    ) -> Result<Self> {
        if actions.is_empty() {
            return Err(CoreError::data("actions", "the trace holds no steps"));
        }
        let n = actions.len();
        if !said.is_empty() && said.len() != n {
            return Err(CoreError::data(
                "said",
                format!("has {} entries, the trace {n} actions", said.len()),
            ));
        }
        if !latent.is_empty() && latent.len() != n && latent.len() != n + 1 {
            return Err(CoreError::data(
                "latent",
                format!("has {} entries, the trace {n} actions", latent.len()),
            ));
        }
        Ok(ReplayedTrace {
            actions,
            said,
            latent,
            t: 0,
        })
    }
    pub fn len(&self) -> usize {
        self.actions.len()
    }
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }
}

impl Teammate for ReplayedTrace {
    fn reset(&mut self, _rng: &mut dyn RngCore) {
        self.t = 0;
    }
    fn act(&mut self, t: usize, _s_a: usize, _rng: &mut dyn RngCore) -> Result<usize> {
        self.t = t;
        self.actions.get(t).copied().ok_or_else(|| {
            CoreError::data(
                "trace",
                format!(
                    "ends after {} steps; the episode needs step {t} (give max_steps)",
                    self.actions.len()
                ),
            )
        })
    }
    fn advance(&mut self, _s_a: usize, _a: usize, _rng: &mut dyn RngCore) {
        self.t += 1;
    }
    fn say(&mut self, t: usize, _asked: bool, _rng: &mut dyn RngCore) -> Option<usize> {
        self.said.get(t).copied().flatten()
    }
    fn latent(&self) -> Option<usize> {
        self.latent.get(self.t).copied().flatten()
    }
    fn kind(&self) -> &'static str {
        "replayed"
    }
}

/// A teammate whose actions come from outside, one step at a time.
#[derive(Debug, Clone, Default)]
pub struct External {
    next: Option<(usize, Option<usize>)>,
}

impl Teammate for External {
    fn reset(&mut self, _rng: &mut dyn RngCore) {
        self.next = None;
    }
    fn act(&mut self, _t: usize, _s_a: usize, _rng: &mut dyn RngCore) -> Result<usize> {
        self.next.map(|(a, _)| a).ok_or_else(|| {
            CoreError::data(
                "human_action",
                "an external teammate's step needs its action",
            )
        })
    }
    fn say(&mut self, _t: usize, _asked: bool, _rng: &mut dyn RngCore) -> Option<usize> {
        self.next.take().and_then(|(_, s)| s)
    }
    fn external(&self) -> bool {
        true
    }
    fn give(&mut self, action: usize, said: Option<usize>) -> Result<()> {
        self.next = Some((action, said));
        Ok(())
    }
    fn kind(&self) -> &'static str {
        "external"
    }
}
