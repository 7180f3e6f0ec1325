//! Human-only traces for learning (thesis Sec. 5.6.3): the simulated human acting with the
//! robot idle.

use super::human::SimHuman;
use crate::error::{CoreError, Result};
use crate::robot::ObservedMap;
use crate::task::FactoredTask;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// A teammate with `n` actions must act with the task's human actions.
pub(crate) fn check_actions(task: &FactoredTask, n: usize) -> Result<()> {
    if n != task.human_actions() {
        return Err(CoreError::model(
            "human",
            format!(
                "the simulated human has {n} actions, the task's human factor {}",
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
    check_actions(task, human.num_actions())?;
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
