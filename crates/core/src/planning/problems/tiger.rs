//! Tiger (Kaelbling, Littman & Cassandra 1998): a tiger hides behind the left or right door.
//! Listening costs 1 and reports the tiger's side correctly with probability 0.85; opening
//! the tiger's door costs 100, the other door pays 10. Discount 0.95.
//!
//! Episodic reading: opening a door ends the episode (absorbing state 2), so that episode
//! returns are finite sums; the classic reset variant differs only after the first opening.
//! States: 0 tiger-left, 1 tiger-right, 2 done. Actions: 0 listen, 1 open-left, 2 open-right.
//! Observations: 0 hear-left, 1 hear-right, 2 none.

use crate::error::{CoreError, Result};
use crate::planning::pomdp::{Explicit, MixedObservability, Obs, Pomdp, State, Step};
use rand::{Rng, RngCore};

pub const LISTEN: usize = 0;
pub const OPEN_LEFT: usize = 1;
pub const OPEN_RIGHT: usize = 2;
const DONE: State = 2;

#[derive(Debug, Clone)]
pub struct Tiger {
    /// Probability that listening reports the correct side.
    pub accuracy: f64,
    pub discount: f64,
}

impl Default for Tiger {
    fn default() -> Self {
        Tiger {
            accuracy: 0.85,
            discount: 0.95,
        }
    }
}

impl Tiger {
    /// Tiger with listening `accuracy` in [0, 1] and `discount` in (0, 1]; either `None`:
    /// the classic value (0.85, 0.95).
    pub fn new(accuracy: Option<f64>, discount: Option<f64>) -> Result<Self> {
        let d = Tiger::default();
        let accuracy = accuracy.unwrap_or(d.accuracy);
        let discount = discount.unwrap_or(d.discount);
        if !(0.0..=1.0).contains(&accuracy) {
            return Err(CoreError::model(
                "accuracy",
                format!("must lie in [0, 1], got {accuracy}"),
            ));
        }
        if !(discount > 0.0 && discount <= 1.0) {
            return Err(CoreError::model(
                "discount",
                format!("must lie in (0, 1], got {discount}"),
            ));
        }
        Ok(Tiger { accuracy, discount })
    }

    fn open_reward(state: State, action: usize) -> f64 {
        // Opening the door the tiger is behind: state 0 (left) with action 1 (open-left).
        if state as usize + 1 == action {
            -100.0
        } else {
            10.0
        }
    }
}

impl Pomdp for Tiger {
    /// The tiger behind either door with equal chance.
    fn initial_distribution(&self) -> Option<Vec<(State, f64)>> {
        Some(vec![(0, 0.5), (1, 0.5)])
    }
    fn num_actions(&self) -> usize {
        3
    }
    fn discount(&self) -> f64 {
        self.discount
    }
    fn step(&self, state: State, action: usize, u: f64) -> Step {
        if state == DONE {
            return Step {
                next: DONE,
                obs: 2,
                reward: 0.0,
                terminal: true,
            };
        }
        if action == LISTEN {
            let obs = if u < self.accuracy { state } else { 1 - state };
            Step {
                next: state,
                obs,
                reward: -1.0,
                terminal: false,
            }
        } else {
            Step {
                next: DONE,
                obs: 2,
                reward: Self::open_reward(state, action),
                terminal: true,
            }
        }
    }
    fn obs_prob(&self, obs: Obs, next: State, action: usize) -> f64 {
        match (action, next) {
            (_, DONE) => (obs == 2) as u8 as f64,
            (LISTEN, s) if obs == s => self.accuracy,
            (LISTEN, _) if obs < 2 => 1.0 - self.accuracy,
            _ => 0.0,
        }
    }
    fn initial_particles(&self, n: usize, rng: &mut dyn RngCore) -> Vec<State> {
        (0..n).map(|_| rng.gen_range(0..2u64)).collect()
    }
    fn is_terminal(&self, state: State) -> bool {
        state == DONE
    }
    fn reward_range(&self) -> (f64, f64) {
        (-100.0, 10.0)
    }
    fn explicit(&self) -> Option<&dyn Explicit> {
        Some(self)
    }
    fn mixed(&self) -> Option<&dyn MixedObservability> {
        Some(self)
    }
    fn name(&self) -> String {
        "Tiger".into()
    }
    fn num_observations(&self) -> Option<u64> {
        Some(3)
    }
    /// The signature and the listening accuracy (the name does not show it).
    fn fingerprint(&self) -> u64 {
        crate::planning::pomdp::signature_hash(self) ^ self.accuracy.to_bits().rotate_left(29)
    }
}

impl Explicit for Tiger {
    fn num_states(&self) -> usize {
        3
    }
    fn transitions(&self, state: State, action: usize, out: &mut Vec<(State, f64)>) {
        out.clear();
        let next = if state == DONE || action != LISTEN {
            DONE
        } else {
            state
        };
        out.push((next, 1.0));
    }
    fn reward(&self, state: State, action: usize) -> f64 {
        match (state, action) {
            (DONE, _) => 0.0,
            (_, LISTEN) => -1.0,
            (s, a) => Self::open_reward(s, a),
        }
    }
}

/// Nothing is observed directly; the hidden factor is the whole state.
impl MixedObservability for Tiger {
    fn num_hidden(&self) -> usize {
        3
    }
    fn split(&self, state: State) -> (u64, usize) {
        (0, state as usize)
    }
    fn join(&self, _observed: u64, hidden: usize) -> State {
        hidden as State
    }
    /// The only observed part is 0.
    fn num_observed(&self) -> Option<u64> {
        Some(1)
    }
    fn initial_hidden(&self, _rng: &mut dyn RngCore) -> (u64, Vec<f64>) {
        (0, vec![0.5, 0.5, 0.0])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn new_checks_accuracy_and_discount_by_name() {
        let t = Tiger::new(None, None).unwrap();
        assert_eq!((t.accuracy, t.discount), (0.85, 0.95));
        assert_eq!(Tiger::new(Some(1.0), Some(1.0)).unwrap().accuracy, 1.0);
        for (a, d, name) in [
            (Some(1.5), None, "accuracy"),
            (Some(f64::NAN), None, "accuracy"),
            (None, Some(0.0), "discount"),
            (None, Some(f64::NAN), "discount"),
        ] {
            let e = Tiger::new(a, d).unwrap_err().to_string();
            assert!(e.starts_with(name) && e.contains("got"), "{e}");
        }
    }

    #[test]
    fn listen_is_noisy_and_opening_ends() {
        let t = Tiger::default();
        assert_eq!(t.step(0, LISTEN, 0.5).obs, 0);
        assert_eq!(t.step(0, LISTEN, 0.9).obs, 1);
        let s = t.step(0, OPEN_LEFT, 0.1);
        assert_eq!((s.reward, s.terminal), (-100.0, true));
        assert_eq!(t.step(1, OPEN_LEFT, 0.1).reward, 10.0);
        assert!((t.obs_prob(1, 0, LISTEN) - 0.15).abs() < 1e-12);
    }
}
