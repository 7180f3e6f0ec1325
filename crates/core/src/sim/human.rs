//! Simulated humans: what acts in the world, which need not be the model the robot plans
//! with (thesis Sec. 5.6.3: the ground truth is not Markovian).
//!
//! * [`AmmHuman`]: a human that follows an Agent Markov Model exactly (Markovian).
//! * [`IntentHuman`]: the ground truth of Ch. 5: intent-driven, bounded-rational motion
//!   `pi(a | s_A, x)`; at its intent's landmark it works for a duration drawn uniformly from
//!   the intent's interval `[lo, hi]` (steps at the landmark, whatever the action), then the
//!   next intent follows the task's structure `next[x, x']`. Its time at a landmark is
//!   bounded, so its behaviour is not Markovian; the hand-crafted AMM is its Markovian
//!   version (a geometric stay with the same mean). With communication (thesis Sec. 6.7-6.8)
//!   it observes `s_A = s_H * C + c` with `c` the context of the robot's latest message:
//!   finishing an activity, it follows a command or avoids the robot's announced subgoal
//!   with its compliance, and it answers questions ([`Talk`]).

use crate::error::{CoreError, Result};
use crate::robot::human::check_rows;
use crate::robot::HumanAmm;
use crate::task::model::draw_dense;
use rand::{Rng, RngCore};
use std::sync::Arc;

/// A human acting in the world: observes its decision factor `s_A`, acts, keeps its own
/// latent state.
pub trait SimHuman: Send + Sync {
    /// Start an episode; returns the initial latent state.
    fn reset(&mut self, rng: &mut dyn RngCore) -> usize;
    /// The action at observable state `s_a`.
    fn act(&mut self, s_a: usize, rng: &mut dyn RngCore) -> usize;
    /// After acting `a` at `s_a`: update the latent state (before the next `act`).
    fn advance(&mut self, s_a: usize, a: usize, rng: &mut dyn RngCore);
    /// The current latent state.
    fn latent(&self) -> usize;
    /// Completed activities that count towards `finish_after` (intent humans), else 0.
    fn finished(&self) -> usize {
        0
    }
    /// After a step in which the robot asked (`asked`) or not: `Some(intent)` when the human
    /// says "I am going to `<intent>`".
    fn say(&mut self, _asked: bool, _rng: &mut dyn RngCore) -> Option<usize> {
        None
    }
    fn num_states(&self) -> usize;
    fn num_actions(&self) -> usize;
    fn num_latent(&self) -> usize;
}

/// How a simulated human talks (thesis Sec. 6.8): answers a question with probability
/// `p_r`, tells unasked with `p_a`, truthfully (its current intent) with `p_t`, else names
/// another intent uniformly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Talk {
    pub p_r: f64,
    pub p_t: f64,
    pub p_a: f64,
}

impl Talk {
    fn check(&self) -> Result<()> {
        for (name, p) in [("p_r", self.p_r), ("p_t", self.p_t), ("p_a", self.p_a)] {
            if !(0.0..=1.0).contains(&p) {
                return Err(CoreError::model(
                    format!("talk.{name}"),
                    format!("must lie in [0, 1], got {p}"),
                ));
            }
        }
        Ok(())
    }

    fn say(&self, x: usize, k: usize, asked: bool, rng: &mut dyn RngCore) -> Option<usize> {
        let speak = if asked { self.p_r } else { self.p_a };
        if rng.gen::<f64>() >= speak {
            return None;
        }
        if k < 2 || rng.gen::<f64>() < self.p_t {
            return Some(x);
        }
        let other = (rng.gen::<f64>() * (k - 1) as f64).floor() as usize;
        Some(if other >= x { other + 1 } else { other }.min(k - 1))
    }
}

/// A human sampled from an AMM.
#[derive(Debug, Clone)]
pub struct AmmHuman {
    amm: Arc<HumanAmm>,
    x: usize,
    talk: Option<Talk>,
}

impl AmmHuman {
    pub fn new(amm: Arc<HumanAmm>) -> Self {
        AmmHuman {
            amm,
            x: 0,
            talk: None,
        }
    }
    /// The same human, talking as `talk` says.
    pub fn with_talk(mut self, talk: Talk) -> Result<Self> {
        talk.check()?;
        self.talk = Some(talk);
        Ok(self)
    }
}

impl SimHuman for AmmHuman {
    fn reset(&mut self, rng: &mut dyn RngCore) -> usize {
        self.x = draw_dense(self.amm.b_x(), rng.gen::<f64>()).0;
        self.x
    }
    fn act(&mut self, s_a: usize, rng: &mut dyn RngCore) -> usize {
        draw_dense(self.amm.pi_row(self.x, s_a), rng.gen::<f64>()).0
    }
    fn advance(&mut self, s_a: usize, a: usize, rng: &mut dyn RngCore) {
        self.x = draw_dense(self.amm.t_x_row(self.x, s_a, a), rng.gen::<f64>()).0;
    }
    fn latent(&self) -> usize {
        self.x
    }
    fn say(&mut self, asked: bool, rng: &mut dyn RngCore) -> Option<usize> {
        let k = self.amm.num_latent();
        self.talk.and_then(|t| t.say(self.x, k, asked, rng))
    }
    fn num_states(&self) -> usize {
        self.amm.num_states()
    }
    fn num_actions(&self) -> usize {
        self.amm.num_actions()
    }
    fn num_latent(&self) -> usize {
        self.amm.num_latent()
    }
}

/// The parameters of an [`IntentHuman`].
#[derive(Debug, Clone)]
pub struct IntentSpec {
    /// `(K, S_A, A_H)`.
    pub sizes: (usize, usize, usize),
    /// `pi[x, s_A, a]`, shape `(K, S_A, A_H)`.
    pub pi: Vec<f64>,
    /// `b_x[x]`: the first intent, shape `(K,)`.
    pub b_x: Vec<f64>,
    /// The observable state where each intent's activity happens, shape `(K,)`.
    pub landmark: Vec<u32>,
    /// `(lo, hi)` steps of each intent's activity, `1 <= lo <= hi`, shape `(K,)`.
    pub duration: Vec<(u32, u32)>,
    /// `next[x, x']`: the next intent once `x` is finished, shape `(K, K)`.
    pub next: Vec<f64>,
    /// Intents whose completion counts towards [`SimHuman::finished`], shape `(K,)`.
    pub counts: Vec<bool>,
    /// Communication contexts `C` (1 without communication): the human observes
    /// `s_A = s * C + c`, `pi` and `landmark` refer to `s`.
    pub contexts: usize,
    /// What each context does when an activity ends, length `C`.
    pub effects: Vec<Effect>,
    pub talk: Option<Talk>,
}

/// A communication's effect on the intent that follows a finished activity (thesis Sec.
/// 6.7.2, indirect compliance).
#[derive(Debug, Clone, PartialEq)]
pub enum Effect {
    None,
    /// Commanded: go to `target` next with probability `p`, where `when[s]` holds.
    Redirect {
        target: usize,
        when: Vec<bool>,
        p: f64,
    },
    /// Informed of the robot's subgoal: with probability `p` pick the next intent among
    /// those not in `avoid` (the model's choice otherwise, or when all are avoided).
    Avoid {
        avoid: Vec<bool>,
        p: f64,
    },
}

/// The non-Markovian ground-truth human (module docs).
#[derive(Debug, Clone)]
pub struct IntentHuman {
    spec: Arc<IntentSpec>,
    x: usize,
    work: u32,
    need: u32,
    finished: usize,
}

impl IntentHuman {
    pub fn new(spec: IntentSpec) -> Result<Self> {
        let (k, s, a) = spec.sizes;
        if k == 0 || s == 0 || a == 0 {
            return Err(CoreError::model(
                "human",
                format!("sizes (K, S, A) = ({k}, {s}, {a}) must all be >= 1"),
            ));
        }
        for (name, len, want) in [
            ("pi", spec.pi.len(), k * s * a),
            ("b_x", spec.b_x.len(), k),
            ("landmark", spec.landmark.len(), k),
            ("duration", spec.duration.len(), k),
            ("next", spec.next.len(), k * k),
            ("counts", spec.counts.len(), k),
        ] {
            if len != want {
                return Err(CoreError::model(
                    name,
                    format!("expected {want} entries, got {len}"),
                ));
            }
        }
        if spec.contexts == 0 || spec.effects.len() != spec.contexts {
            return Err(CoreError::model(
                "effects",
                format!(
                    "expected one per context ({}), got {}",
                    spec.contexts,
                    spec.effects.len()
                ),
            ));
        }
        for (c, e) in spec.effects.iter().enumerate() {
            let (p, len, want) = match e {
                Effect::None => continue,
                Effect::Redirect { target, when, p } => {
                    if *target >= k {
                        return Err(CoreError::model(
                            "effects",
                            format!("context {c}: target intent {target} is outside 0..{k}"),
                        ));
                    }
                    (*p, when.len(), s)
                }
                Effect::Avoid { avoid, p } => (*p, avoid.len(), k),
            };
            if !(0.0..=1.0).contains(&p) || len != want {
                return Err(CoreError::model(
                    "effects",
                    format!("context {c}: compliance {p} must lie in [0, 1] over {want} entries, got {len}"),
                ));
            }
        }
        if let Some(t) = &spec.talk {
            t.check()?;
        }
        check_rows("pi", &spec.pi, &[k, s, a])?;
        check_rows("b_x", &spec.b_x, &[k])?;
        check_rows("next", &spec.next, &[k, k])?;
        if let Some(x) = spec.landmark.iter().position(|&l| l as usize >= s) {
            return Err(CoreError::model(
                "landmark",
                format!(
                    "intent {x}'s landmark {} is outside 0..{s}",
                    spec.landmark[x]
                ),
            ));
        }
        if let Some(x) = spec
            .duration
            .iter()
            .position(|&(lo, hi)| lo == 0 || hi < lo)
        {
            return Err(CoreError::model(
                "duration",
                format!(
                    "intent {x}: interval {:?} needs 1 <= lo <= hi",
                    spec.duration[x]
                ),
            ));
        }
        Ok(IntentHuman {
            spec: Arc::new(spec),
            x: 0,
            work: 0,
            need: 1,
            finished: 0,
        })
    }

    /// The intent after finishing the current one at `cell`, in communication context `ctx`.
    fn next_intent(&self, cell: usize, ctx: usize, rng: &mut dyn RngCore) -> usize {
        let k = self.spec.sizes.0;
        let row = &self.spec.next[self.x * k..(self.x + 1) * k];
        match &self.spec.effects[ctx] {
            Effect::Redirect { target, when, p } if when[cell] && rng.gen::<f64>() < *p => *target,
            Effect::Avoid { avoid, p } if rng.gen::<f64>() < *p => {
                let kept: Vec<f64> = row
                    .iter()
                    .zip(avoid)
                    .map(|(&q, &no)| if no { 0.0 } else { q })
                    .collect();
                let z: f64 = kept.iter().sum();
                if z > 0.0 {
                    let norm: Vec<f64> = kept.iter().map(|q| q / z).collect();
                    draw_dense(&norm, rng.gen::<f64>()).0
                } else {
                    draw_dense(row, rng.gen::<f64>()).0
                }
            }
            _ => draw_dense(row, rng.gen::<f64>()).0,
        }
    }

    fn draw_need(&self, rng: &mut dyn RngCore) -> u32 {
        let (lo, hi) = self.spec.duration[self.x];
        lo + (rng.gen::<f64>() * f64::from(hi - lo + 1))
            .floor()
            .min(f64::from(hi - lo)) as u32
    }
}

impl SimHuman for IntentHuman {
    fn reset(&mut self, rng: &mut dyn RngCore) -> usize {
        self.x = draw_dense(&self.spec.b_x, rng.gen::<f64>()).0;
        self.work = 0;
        self.finished = 0;
        self.need = self.draw_need(rng);
        self.x
    }
    fn act(&mut self, s_a: usize, rng: &mut dyn RngCore) -> usize {
        let (_, s, a) = self.spec.sizes;
        let lo = (self.x * s + s_a / self.spec.contexts) * a;
        draw_dense(&self.spec.pi[lo..lo + a], rng.gen::<f64>()).0
    }
    fn advance(&mut self, s_a: usize, _a: usize, rng: &mut dyn RngCore) {
        let (cell, ctx) = (s_a / self.spec.contexts, s_a % self.spec.contexts);
        if cell == self.spec.landmark[self.x] as usize {
            self.work += 1;
        }
        if self.work >= self.need {
            if self.spec.counts[self.x] {
                self.finished += 1;
            }
            self.x = self.next_intent(cell, ctx, rng);
            self.work = 0;
            self.need = self.draw_need(rng);
        }
    }
    fn say(&mut self, asked: bool, rng: &mut dyn RngCore) -> Option<usize> {
        let k = self.spec.sizes.0;
        self.spec.talk.and_then(|t| t.say(self.x, k, asked, rng))
    }
    fn latent(&self) -> usize {
        self.x
    }
    fn finished(&self) -> usize {
        self.finished
    }
    fn num_states(&self) -> usize {
        self.spec.sizes.1 * self.spec.contexts
    }
    fn num_actions(&self) -> usize {
        self.spec.sizes.2
    }
    fn num_latent(&self) -> usize {
        self.spec.sizes.0
    }
}
