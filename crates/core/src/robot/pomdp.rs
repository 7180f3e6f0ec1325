//! The robot's POMDP, ADACORL step 3 (thesis Sec. 5.4, Eq. 5.1-5.7), computed on the fly.
//!
//! State `s_c = (s, x_H)`: the task state `s = (s_H, s_R, s_E)` and the human's latent state.
//! Actions `A_R`. With `s_A = g(s, a_R)`:
//!
//! * Eq. 5.3-5.4: `T_cs(s' | s, x, a_R) = sum_aH T(s' | s, a_R, a_H) pi(a_H | s_A, x)`;
//! * Eq. 5.5-5.6: `T_cx(x' | s, x, a_R) = sum_aH T_x(x' | s_A, x, a_H) pi(a_H | s_A, x)`;
//!   jointly (Eq. 5.2 factors the two only after summing `a_H`), the model keeps the
//!   coupling through `a_H`: `T_c(s', x' | s, x, a_R) = sum_aH pi T(s'|s,a) T_x(x'|s_A,x,a_H)`;
//! * Eq. 5.7: `R_c(s, x, a_R) = sum_aH R(s, a_H, a_R) pi(a_H | s_A, x)`;
//! * mixed observability: `s` is observed (the observation is the next task state), `x_H`
//!   hidden, so the belief over `x_H` is exact ([`crate::planning::ExactBelief`]).
//!
//! Nothing is tabulated: a step draws `a_H`, the task's factors and `x'` from the tables it
//! was built from, so a 9-million-state model costs the memory of its factors.
//! States are indexed `s * K + x` with `s` the task's joint index.

use super::human::{HumanAmm, ObservedMap, Responses};
use crate::error::{CoreError, Result};
use crate::planning::pomdp::{MixedObservability, Obs, State};
use crate::task::model::FactoredTask;
use std::sync::Arc;

/// The compiled robot POMDP.
#[derive(Debug, Clone)]
pub struct RobotPomdp {
    pub(super) task: Arc<FactoredTask>,
    pub(super) human: Arc<HumanAmm>,
    pub(super) g: ObservedMap,
    pub(super) k: usize,
    /// The human's communication (thesis Sec. 6.8), observed beside the task state.
    pub(super) responses: Option<Responses>,
    /// [`HumanAmm::content_hash`], mixed into the model's fingerprint.
    pub(super) human_hash: u64,
}

impl RobotPomdp {
    /// Combine a task and a human model; `g = None` means `s_A = s_H`. The AMM must act
    /// with the task's human actions and observe `g`'s range.
    pub fn new(
        task: Arc<FactoredTask>,
        human: Arc<HumanAmm>,
        g: Option<ObservedMap>,
    ) -> Result<Self> {
        let (sh, _, _) = task.sizes();
        if human.num_actions() != task.human_actions() {
            return Err(CoreError::model(
                "human",
                format!(
                    "the AMM has {} actions, the task's human factor {}",
                    human.num_actions(),
                    task.human_actions()
                ),
            ));
        }
        let g = match g {
            Some(g) => g,
            None => {
                if human.num_states() != sh {
                    return Err(CoreError::model(
                        "human",
                        format!(
                            "the AMM has {} observable states, the task's human factor {} \
                             (s_A = s_H); give g to map task states to the AMM's",
                            human.num_states(),
                            sh
                        ),
                    ));
                }
                ObservedMap::identity(sh)
            }
        };
        let k = human.num_latent();
        if (task.num_states() as u128) * (k as u128) > (1u128 << 53) {
            return Err(CoreError::model(
                "human",
                format!(
                    "{} task states x {k} latent states do not fit a 53-bit index",
                    task.num_states()
                ),
            ));
        }
        let human_hash = human.content_hash();
        Ok(RobotPomdp {
            task,
            human,
            g,
            k,
            responses: None,
            human_hash,
        })
    }

    /// The same model observing the human's communication too: an observation is then
    /// `observed * (K + 1) + said` with `said` 0 (nothing) or `1 + intent`.
    pub fn with_responses(mut self, responses: Responses) -> Result<Self> {
        responses.validate(self.task.robot_actions(), self.k)?;
        self.responses = Some(responses);
        Ok(self)
    }

    pub fn responses(&self) -> Option<&Responses> {
        self.responses.as_ref()
    }

    /// The observation of landing in `next` after `action` when the human said `said`.
    #[inline]
    pub fn observation(&self, next: State, said: usize) -> Obs {
        let o = next / self.k as u64;
        match self.responses {
            Some(_) => o * (self.k as u64 + 1) + said as u64,
            None => o,
        }
    }

    /// The observation of the observed task state `observed` when the human said `said`.
    #[inline]
    pub fn observe(&self, observed: u64, said: usize) -> Obs {
        self.observation(observed * self.k as u64, said)
    }

    /// The observed task state of an observation.
    #[inline]
    pub fn observed_of(&self, obs: Obs) -> u64 {
        match self.responses {
            Some(_) => obs / (self.k as u64 + 1),
            None => obs,
        }
    }

    pub fn task(&self) -> &Arc<FactoredTask> {
        &self.task
    }
    pub fn human(&self) -> &Arc<HumanAmm> {
        &self.human
    }
    pub fn g(&self) -> &ObservedMap {
        &self.g
    }
    pub fn num_latent(&self) -> usize {
        self.k
    }

    /// `s_A = g(s, a_R)`.
    #[inline]
    pub fn observed_human(&self, h: usize, e: usize, ar: usize) -> usize {
        self.g.get(e, h, ar)
    }

    /// Call `f(next_state, p)` for every successor of `(state, a_R)` (Eq. 5.1-5.6, not
    /// merged: a next state may appear more than once).
    pub(super) fn for_each_transition(
        &self,
        state: State,
        ar: usize,
        mut f: impl FnMut(State, f64),
    ) {
        let (o, x) = self.split(state);
        let (h, r, e) = self.task.split(o);
        if self.task.env_terminal(e) {
            f(state, 1.0);
            return;
        }
        let sa = self.observed_human(h, e, ar);
        let pi = self.human.pi_row(x, sa);
        for (ah, &pa) in pi.iter().enumerate() {
            if pa == 0.0 {
                continue;
            }
            let tx = self.human.t_x_row(x, sa, ah);
            self.task
                .for_each_successor(h, r, e, ah, ar, |h2, r2, e2, p, _| {
                    let o2 = self.task.join(h2 as usize, r2 as usize, e2 as usize);
                    for (x2, &q) in tx.iter().enumerate() {
                        if q > 0.0 {
                            f(self.join(o2, x2), pa * p * q);
                        }
                    }
                });
        }
    }
}
