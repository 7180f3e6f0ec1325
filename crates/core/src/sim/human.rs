//! Simulated humans: what acts in the world, which need not be the model the robot plans
//! with (thesis Sec. 5.6.3: the ground truth is not Markovian).
//!
//! * [`AmmHuman`]: a human that follows an Agent Markov Model exactly (Markovian).
//! * [`IntentHuman`]: the ground truth of Ch. 5: intent-driven, bounded-rational motion
//!   `pi(a | s_A, x)`; at its intent's landmark it works for a duration drawn uniformly from
//!   the intent's interval `[lo, hi]` (steps at the landmark, whatever the action), then the
//!   next intent follows the task's structure `next[x, x']`. Its time at a landmark is
//!   bounded, so its behaviour is not Markovian; the hand-crafted AMM is its Markovian
//!   version (a geometric stay with the same mean).

use crate::error::{CoreError, Result};
use crate::robot::human::check_rows;
use crate::robot::HumanAmm;
use crate::task::model::draw_dense;
use rand::{Rng, RngCore};
use std::sync::Arc;

/// A human acting in the world: observes its decision factor `s_A`, acts, keeps its own
/// latent state.
pub trait SimHuman: Send {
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
    fn num_states(&self) -> usize;
    fn num_actions(&self) -> usize;
    fn num_latent(&self) -> usize;
}

/// A human sampled from an AMM.
#[derive(Debug, Clone)]
pub struct AmmHuman {
    amm: Arc<HumanAmm>,
    x: usize,
}

impl AmmHuman {
    pub fn new(amm: Arc<HumanAmm>) -> Self {
        AmmHuman { amm, x: 0 }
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
        let lo = (self.x * s + s_a) * a;
        draw_dense(&self.spec.pi[lo..lo + a], rng.gen::<f64>()).0
    }
    fn advance(&mut self, s_a: usize, _a: usize, rng: &mut dyn RngCore) {
        if s_a == self.spec.landmark[self.x] as usize {
            self.work += 1;
        }
        if self.work >= self.need {
            if self.spec.counts[self.x] {
                self.finished += 1;
            }
            let k = self.spec.sizes.0;
            let row = &self.spec.next[self.x * k..(self.x + 1) * k];
            self.x = draw_dense(row, rng.gen::<f64>()).0;
            self.work = 0;
            self.need = self.draw_need(rng);
        }
    }
    fn latent(&self) -> usize {
        self.x
    }
    fn finished(&self) -> usize {
        self.finished
    }
    fn num_states(&self) -> usize {
        self.spec.sizes.1
    }
    fn num_actions(&self) -> usize {
        self.spec.sizes.2
    }
    fn num_latent(&self) -> usize {
        self.spec.sizes.0
    }
}
