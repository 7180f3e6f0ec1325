//! Beliefs the planner starts its searches from.
//!
//! * [`ParticleBelief`]: equally weighted particles, updated by stepping each particle with a
//!   fresh random number, weighting by `Pr(obs | next, action)` and resampling (systematic).
//!   It never empties: when every weight is zero it repairs the propagated particles with the
//!   model's [`Pomdp::proposal`]; when the model has none (or no repair is consistent) it keeps
//!   the propagated particles unweighted. Which fallback ran is returned (and reported in the
//!   episode statistics) so a depleted filter is never silent.
//! * [`ExactBelief`]: for mixed-observability models (thesis Sec. 5.4: task state observed,
//!   human latent hidden) a known observed part plus an exact distribution over the hidden
//!   factor, updated by Bayes' rule over the explicit transitions.

use super::pomdp::{draw_with_rest, Obs, Pomdp, State};
use crate::error::{CoreError, Result};
use rand::{Rng, RngCore};

/// How a belief update coped with the observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BeliefFallback {
    /// Ordinary Bayes update.
    None,
    /// No particle was consistent; propagated particles were repaired by the model's proposal.
    Proposal,
    /// No particle was consistent and no repair was possible; propagated particles kept as is.
    Unweighted,
}

impl BeliefFallback {
    pub fn as_str(&self) -> &'static str {
        match self {
            BeliefFallback::None => "none",
            BeliefFallback::Proposal => "proposal",
            BeliefFallback::Unweighted => "unweighted",
        }
    }
}

/// A belief the planner can draw scenarios from and update with `(action, obs)`.
pub trait Belief: Send + Sync {
    /// `n` states drawn from the belief (with replacement).
    fn sample(&self, model: &dyn Pomdp, n: usize, rng: &mut dyn RngCore) -> Vec<State>;
    /// Bayes update after taking `action` and seeing `obs`.
    fn update(
        &mut self,
        model: &dyn Pomdp,
        action: usize,
        obs: Obs,
        rng: &mut dyn RngCore,
    ) -> Result<BeliefFallback>;
}

/// Equally weighted particles.
#[derive(Debug, Clone)]
pub struct ParticleBelief {
    particles: Vec<State>,
}

impl ParticleBelief {
    pub fn new(particles: Vec<State>) -> Result<Self> {
        if particles.is_empty() {
            return Err(CoreError::data(
                "particles",
                "a particle belief needs >= 1 particle",
            ));
        }
        Ok(ParticleBelief { particles })
    }
    /// `n` particles of the model's initial belief.
    pub fn initial(model: &dyn Pomdp, n: usize, rng: &mut dyn RngCore) -> Result<Self> {
        if n == 0 {
            return Err(CoreError::config("num_particles", "must be >= 1, got 0"));
        }
        Self::new(model.initial_particles(n, rng))
    }
    pub fn particles(&self) -> &[State] {
        &self.particles
    }
}

/// Systematic resampling of `n` items from `(item, weight)` with total weight `total > 0`.
fn systematic(items: &[(State, f64)], total: f64, n: usize, rng: &mut dyn RngCore) -> Vec<State> {
    let step = total / n as f64;
    let mut u = rng.gen::<f64>() * step;
    let (mut acc, mut i) = (items[0].1, 0);
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        while u > acc && i + 1 < items.len() {
            i += 1;
            acc += items[i].1;
        }
        out.push(items[i].0);
        u += step;
    }
    out
}

impl Belief for ParticleBelief {
    fn sample(&self, _model: &dyn Pomdp, n: usize, rng: &mut dyn RngCore) -> Vec<State> {
        (0..n)
            .map(|_| self.particles[rng.gen_range(0..self.particles.len())])
            .collect()
    }

    fn update(
        &mut self,
        model: &dyn Pomdp,
        action: usize,
        obs: Obs,
        rng: &mut dyn RngCore,
    ) -> Result<BeliefFallback> {
        check_action(model, action)?;
        let n = self.particles.len();
        let propagated: Vec<State> = self
            .particles
            .iter()
            .map(|&s| model.step(s, action, rng.gen::<f64>()).next)
            .collect();
        let weighted: Vec<(State, f64)> = propagated
            .iter()
            .map(|&s| (s, model.obs_prob(obs, s, action)))
            .collect();
        let total: f64 = weighted.iter().map(|x| x.1).sum();
        if total > 0.0 {
            self.particles = systematic(&weighted, total, n, rng);
            return Ok(BeliefFallback::None);
        }
        let repaired: Vec<(State, f64)> = propagated
            .iter()
            .filter_map(|&s| model.proposal(s, action, obs, rng))
            .map(|s| (s, model.obs_prob(obs, s, action)))
            .filter(|x| x.1 > 0.0)
            .collect();
        if !repaired.is_empty() {
            let total: f64 = repaired.iter().map(|x| x.1).sum();
            self.particles = systematic(&repaired, total, n, rng);
            return Ok(BeliefFallback::Proposal);
        }
        self.particles = propagated;
        Ok(BeliefFallback::Unweighted)
    }
}

/// Exact belief of a mixed-observability model: the observed part and `Pr(hidden)`.
#[derive(Debug, Clone)]
pub struct ExactBelief {
    observed: u64,
    probs: Vec<f64>,
}

impl ExactBelief {
    /// Validate `probs` (shape `(num_hidden,)`, finite, >= 0, sums to 1 within 1e-6).
    pub fn new(model: &dyn Pomdp, observed: u64, probs: Vec<f64>) -> Result<Self> {
        let mixed = model.mixed().ok_or_else(|| {
            CoreError::model(
                "model",
                format!("{} has no mixed-observability part", model.name()),
            )
        })?;
        if let Some(n) = mixed.num_observed() {
            if observed >= n {
                return Err(CoreError::data(
                    "observed",
                    format!("{observed} is outside the model's observed parts 0..{n}"),
                ));
            }
        }
        if probs.len() != mixed.num_hidden() {
            return Err(CoreError::data(
                "probs",
                format!(
                    "expected {} entries, got {}",
                    mixed.num_hidden(),
                    probs.len()
                ),
            ));
        }
        if let Some((i, p)) = probs
            .iter()
            .enumerate()
            .find(|(_, p)| !p.is_finite() || **p < 0.0)
        {
            return Err(CoreError::data("probs", format!("entry {i} is {p}")));
        }
        let z: f64 = probs.iter().sum();
        if (z - 1.0).abs() > 1e-6 {
            return Err(CoreError::data("probs", format!("sums to {z:.9}, not 1")));
        }
        Ok(ExactBelief { observed, probs })
    }
    /// The model's exact initial belief.
    pub fn initial(model: &dyn Pomdp, rng: &mut dyn RngCore) -> Result<Self> {
        let mixed = model.mixed().ok_or_else(|| {
            CoreError::model(
                "model",
                format!("{} has no mixed-observability part", model.name()),
            )
        })?;
        let (observed, probs) = mixed.initial_hidden(rng);
        Self::new(model, observed, probs)
    }
    pub fn observed(&self) -> u64 {
        self.observed
    }
    pub fn probs(&self) -> &[f64] {
        &self.probs
    }
    /// Exact update; needs the explicit part. b'(x') is proportional to
    /// sum_x b(x) T(s', x' | s, x, a) O(obs | s', x', a); the observation must pin the new
    /// observed part s' (mixed observability), otherwise the model is rejected.
    fn bayes(&self, model: &dyn Pomdp, action: usize, obs: Obs) -> Result<(u64, Vec<f64>)> {
        let mixed = model
            .mixed()
            .ok_or_else(|| CoreError::model("model", "no mixed-observability part"))?;
        let ex = model.explicit().ok_or_else(|| {
            CoreError::model("model", "the exact belief needs explicit transitions")
        })?;
        let mut out: Vec<(u64, Vec<f64>)> = Vec::with_capacity(1);
        let mut row = Vec::new();
        for (x, &p) in self.probs.iter().enumerate() {
            if p == 0.0 {
                continue;
            }
            ex.transitions(mixed.join(self.observed, x), action, &mut row);
            for &(s2, pt) in &row {
                let w = p * pt * model.obs_prob(obs, s2, action);
                if w == 0.0 {
                    continue;
                }
                let (o2, x2) = mixed.split(s2);
                let slot = match out.iter().position(|e| e.0 == o2) {
                    Some(i) => i,
                    None => {
                        out.push((o2, vec![0.0; self.probs.len()]));
                        out.len() - 1
                    }
                };
                out[slot].1[x2] += w;
            }
        }
        match out.len() {
            0 => Err(CoreError::data(
                "obs",
                format!(
                    "observation {obs} after action {action} has probability 0 under the belief"
                ),
            )),
            1 => {
                let (o2, mut probs) = out.pop().expect("one entry");
                let z: f64 = probs.iter().sum();
                probs.iter_mut().for_each(|q| *q /= z);
                Ok((o2, probs))
            }
            _ => Err(CoreError::model(
                "model",
                format!("observation {obs} does not determine the observed part of the state"),
            )),
        }
    }
}

impl Belief for ExactBelief {
    fn sample(&self, model: &dyn Pomdp, n: usize, rng: &mut dyn RngCore) -> Vec<State> {
        let Some(mixed) = model.mixed() else {
            return Vec::new(); // a model without the factorisation: the planner reports it
        };
        let table: Vec<(usize, f64)> = self.probs.iter().cloned().enumerate().collect();
        (0..n)
            .map(|_| mixed.join(self.observed, draw_with_rest(&table, rng.gen::<f64>()).0))
            .collect()
    }
    fn update(
        &mut self,
        model: &dyn Pomdp,
        action: usize,
        obs: Obs,
        _rng: &mut dyn RngCore,
    ) -> Result<BeliefFallback> {
        check_action(model, action)?;
        let (o2, probs) = self.bayes(model, action, obs)?;
        self.observed = o2;
        self.probs = probs;
        Ok(BeliefFallback::None)
    }
}

/// Belief updates take an action index of the model; anything else is bad input.
fn check_action(model: &dyn Pomdp, action: usize) -> Result<()> {
    if action >= model.num_actions() {
        return Err(CoreError::data(
            "action",
            format!("{action} is outside 0..{}", model.num_actions()),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::problems::Tiger;
    use rand::SeedableRng;
    use rand_pcg::Pcg64;

    #[test]
    fn exact_tiger_update_matches_bayes() {
        let t = Tiger::default();
        let mut rng = Pcg64::seed_from_u64(1);
        let mut b = ExactBelief::initial(&t, &mut rng).unwrap();
        b.update(&t, 0, 0, &mut rng).unwrap();
        assert!((b.probs()[0] - 0.85).abs() < 1e-12);
        b.update(&t, 0, 0, &mut rng).unwrap();
        let want = 0.85f64.powi(2) / (0.85f64.powi(2) + 0.15f64.powi(2));
        assert!((b.probs()[0] - want).abs() < 1e-12);
    }

    #[test]
    fn particle_belief_never_empties() {
        let t = Tiger::default();
        let mut rng = Pcg64::seed_from_u64(2);
        let mut b = ParticleBelief::new(vec![0; 10]).unwrap();
        // Observation 2 ("none") is impossible after listening: no particle is consistent.
        let fb = b.update(&t, 0, 2, &mut rng).unwrap();
        assert_eq!(fb, BeliefFallback::Unweighted);
        assert_eq!(b.particles().len(), 10);
        let fb = b.update(&t, 0, 1, &mut rng).unwrap();
        assert_eq!(fb, BeliefFallback::None);
    }
}
