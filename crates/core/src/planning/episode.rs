//! Closed-loop episodes: the planner acts on its belief, a simulator (the model itself,
//! with its own seeded generator) samples the true outcome.

use super::belief::{Belief, BeliefFallback, ExactBelief, ParticleBelief};
use super::despot::{Despot, SearchStats};
use super::pomdp::{draw_with_rest, Obs, State};
use crate::error::{CoreError, Result};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// Which belief the agent keeps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BeliefKind {
    Particle { num_particles: usize },
    Exact,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeOptions {
    pub max_steps: usize,
    pub belief: BeliefKind,
    /// Plan the next action while the current one executes (thesis Sec. 5.5.2).
    pub interleaved: bool,
    /// Seed of the simulator and of the belief updates (the planner has its own).
    pub seed: u64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeResult {
    pub states: Vec<State>,
    pub actions: Vec<usize>,
    pub observations: Vec<Obs>,
    pub rewards: Vec<f64>,
    pub discounted_return: f64,
    pub terminated: bool,
    pub search: Vec<SearchStats>,
    pub fallbacks: Vec<BeliefFallback>,
}

/// Run one episode of at most `opts.max_steps` steps.
pub fn run_episode(
    planner: &mut Despot,
    opts: &EpisodeOptions,
    interrupt: &dyn Fn() -> bool,
) -> Result<EpisodeResult> {
    if opts.max_steps == 0 {
        return Err(CoreError::config("max_steps", "must be >= 1, got 0"));
    }
    let model = planner.model().clone();
    let m = model.as_ref();
    let mut rng = Pcg64::seed_from_u64(opts.seed);
    let (mut belief, mut state): (Box<dyn Belief>, State) = match opts.belief {
        BeliefKind::Particle { num_particles } => {
            let b = ParticleBelief::initial(m, num_particles, &mut rng)?;
            let s = b.particles()[rng.gen_range(0..b.particles().len())];
            (Box::new(b), s)
        }
        BeliefKind::Exact => {
            let b = ExactBelief::initial(m, &mut rng)?;
            let table: Vec<(usize, f64)> = b.probs().iter().cloned().enumerate().collect();
            let x = draw_with_rest(&table, rng.gen::<f64>()).0;
            let mixed = m.mixed().ok_or_else(|| {
                CoreError::model(
                    "model",
                    format!("{} has no mixed-observability part", m.name()),
                )
            })?;
            let s = mixed.join(b.observed(), x);
            (Box::new(b), s)
        }
    };
    let g = m.discount();
    let mut out = EpisodeResult {
        states: vec![state],
        actions: Vec::new(),
        observations: Vec::new(),
        rewards: Vec::new(),
        discounted_return: 0.0,
        terminated: false,
        search: Vec::new(),
        fallbacks: Vec::new(),
    };
    let mut action = planner.plan(belief.as_ref(), interrupt)?;
    let mut discount = 1.0;
    for t in 0..opts.max_steps {
        out.search
            .push(planner.last_stats().cloned().unwrap_or_default());
        if opts.interleaved && t + 1 < opts.max_steps {
            planner.plan_during(belief.as_ref(), action, interrupt)?;
        }
        let st = m.step(state, action, rng.gen::<f64>());
        out.actions.push(action);
        out.observations.push(st.obs);
        out.rewards.push(st.reward);
        out.states.push(st.next);
        out.discounted_return += discount * st.reward;
        discount *= g;
        state = st.next;
        if st.terminal {
            out.terminated = true;
            break;
        }
        out.fallbacks
            .push(belief.update(m, action, st.obs, &mut rng)?);
        if t + 1 == opts.max_steps {
            break;
        }
        action = if opts.interleaved {
            planner.action_after(st.obs, belief.as_ref(), interrupt)?
        } else {
            // Keeps the subtree under (action, obs) when `reuse_min` allows it.
            let now = std::time::Instant::now();
            planner.plan_after(now, action, st.obs, belief.as_ref(), interrupt)?
        };
    }
    Ok(out)
}
