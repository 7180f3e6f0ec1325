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
//!
//! Both remember the model they were built for (its [`Pomdp::fingerprint`] and name): an
//! update with another model, or a planner of another model, is refused. Updates refuse
//! an action or an observation outside the model's ranges (`InvalidData` naming `action`
//! or `obs`); an observation in range that no particle explains is not an error for the
//! particle belief (it falls back as above and says so), while the exact belief, which
//! cannot fall back, refuses it.

use super::pomdp::{check_action, check_obs, draw_with_rest, Obs, Pomdp, State};
use crate::error::{CoreError, Result};
use crate::prob::{self, Kind};
use rand::{Rng, RngCore};

/// The most particles a belief holds (and the most states a planner draws): 2^24, so that
/// a belief's particles take at most 128 MiB; larger counts are refused before allocating.
pub const MAX_PARTICLES: usize = 1 << 24;

/// The model a belief was built for: its fingerprint (compared) and name (for messages).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelTag {
    pub fingerprint: u64,
    pub name: String,
}

impl ModelTag {
    pub fn of(model: &dyn Pomdp) -> Self {
        ModelTag {
            fingerprint: model.fingerprint(),
            name: model.name(),
        }
    }
    /// `model` must be the model this tag was made of (`name` for the error).
    pub fn check(&self, name: &str, model: &dyn Pomdp) -> Result<()> {
        if self.fingerprint != model.fingerprint() {
            let other = model.name();
            let what = if other == self.name {
                format!("another model named {other} (same name, other content)")
            } else {
                other
            };
            return Err(CoreError::data(
                name,
                format!(
                    "was built for {}, not for {what}; build the belief from the planner's model",
                    self.name
                ),
            ));
        }
        Ok(())
    }
}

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
    /// The model the belief was built for.
    fn model_tag(&self) -> &ModelTag;
    /// Refuse a model other than the one the belief was built for.
    fn check_model(&self, model: &dyn Pomdp) -> Result<()> {
        self.model_tag().check("belief", model)
    }
}

/// The checks every update runs first: the belief's own model, an action and an
/// observation of it.
fn check_update(tag: &ModelTag, model: &dyn Pomdp, action: usize, obs: Obs) -> Result<()> {
    tag.check("model", model)?;
    check_action(model, "action", action)?;
    check_obs(model, "obs", obs)
}

/// Equally weighted particles.
#[derive(Debug, Clone)]
pub struct ParticleBelief {
    particles: Vec<State>,
    model: ModelTag,
}

impl ParticleBelief {
    /// Particles given explicitly: 1 to [`MAX_PARTICLES`] states of `model`.
    pub fn new(model: &dyn Pomdp, particles: Vec<State>) -> Result<Self> {
        if particles.is_empty() {
            return Err(CoreError::data(
                "particles",
                "a particle belief needs >= 1 particle",
            ));
        }
        if particles.len() > MAX_PARTICLES {
            return Err(CoreError::data(
                "particles",
                format!(
                    "{} particles exceed the maximum {MAX_PARTICLES}",
                    particles.len()
                ),
            ));
        }
        if let Some((i, s)) = particles
            .iter()
            .enumerate()
            .find(|(_, &s)| !model.contains_state(s))
        {
            return Err(CoreError::data(
                "particles",
                format!("entry {i} is {s}, not a state of {}", model.name()),
            ));
        }
        Ok(ParticleBelief {
            particles,
            model: ModelTag::of(model),
        })
    }
    /// `n` particles of the model's initial belief, `1 <= n <= MAX_PARTICLES`.
    pub fn initial(model: &dyn Pomdp, n: usize, rng: &mut dyn RngCore) -> Result<Self> {
        check_particle_count("num_particles", n)?;
        Self::new(model, model.initial_particles(n, rng))
    }
    pub fn particles(&self) -> &[State] {
        &self.particles
    }
}

/// A particle count must lie in `1..=MAX_PARTICLES` (checked before allocating).
pub fn check_particle_count(name: &str, n: usize) -> Result<()> {
    if n == 0 || n > MAX_PARTICLES {
        return Err(CoreError::config(
            name,
            format!("must lie in 1..={MAX_PARTICLES}, got {n}"),
        ));
    }
    Ok(())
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
        check_update(&self.model, model, action, obs)?;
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
            .filter(|&s| model.contains_state(s))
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
    fn model_tag(&self) -> &ModelTag {
        &self.model
    }
}

/// Exact belief of a mixed-observability model: the observed part and `Pr(hidden)`.
#[derive(Debug, Clone)]
pub struct ExactBelief {
    observed: u64,
    probs: Vec<f64>,
    model: ModelTag,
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
                    format!(
                        "{observed} is outside the observed parts 0..{n} of {}",
                        model.name()
                    ),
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
        prob::check_distribution(Kind::Data, "probs", &probs)?;
        // Every hidden value the belief gives mass must make a state with `observed`.
        if let Some(x) = (0..probs.len())
            .find(|&x| probs[x] > 0.0 && !model.contains_state(mixed.join(observed, x)))
        {
            return Err(CoreError::data(
                "observed",
                format!(
                    "{observed} with hidden value {x} (probs[{x}] = {}) is not a state of {}",
                    probs[x],
                    model.name()
                ),
            ));
        }
        Ok(ExactBelief {
            observed,
            probs,
            model: ModelTag::of(model),
        })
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
                let (o2, mut probs) = out
                    .pop()
                    .ok_or_else(|| CoreError::Internal("exact update lost its one entry".into()))?;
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
        check_update(&self.model, model, action, obs)?;
        let (o2, probs) = self.bayes(model, action, obs)?;
        self.observed = o2;
        self.probs = probs;
        Ok(BeliefFallback::None)
    }
    fn model_tag(&self) -> &ModelTag {
        &self.model
    }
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

    fn data_name(r: Result<BeliefFallback>) -> String {
        match r {
            Err(CoreError::InvalidData { name, .. }) => name,
            other => panic!("expected InvalidData, got {other:?}"),
        }
    }

    #[test]
    fn updates_refuse_out_of_range_actions_and_observations() {
        use crate::planning::problems::{RockSample, Tag};
        let mut rng = Pcg64::seed_from_u64(3);
        let tag = Tag::default();
        let mut b = ParticleBelief::initial(&tag, 20, &mut rng).unwrap();
        assert_eq!(data_name(b.update(&tag, 0, 100, &mut rng)), "obs");
        assert_eq!(data_name(b.update(&tag, 5, 0, &mut rng)), "action");
        // The particles are untouched and still states of the model.
        assert!(b.particles().iter().all(|&s| tag.contains_state(s)));
        let rs = RockSample::new(7, 8).unwrap();
        let mut b = ParticleBelief::initial(&rs, 20, &mut rng).unwrap();
        assert_eq!(data_name(b.update(&rs, 5, 3, &mut rng)), "obs");
        assert_eq!(data_name(b.update(&rs, 5, 1_000_000_000, &mut rng)), "obs");
        // In range but impossible ("good" after a move): the documented fallback.
        assert_eq!(
            b.update(&rs, 0, 1, &mut rng).unwrap(),
            BeliefFallback::Unweighted
        );
        let t = Tiger::default();
        let mut e = ExactBelief::initial(&t, &mut rng).unwrap();
        assert_eq!(data_name(e.update(&t, 0, 3, &mut rng)), "obs");
    }

    #[test]
    fn a_belief_refuses_another_model() {
        use crate::planning::problems::{RockSample, Tag};
        let mut rng = Pcg64::seed_from_u64(4);
        let tag = Tag::default();
        let rs = RockSample::new(11, 11).unwrap();
        let mut b = ParticleBelief::initial(&tag, 10, &mut rng).unwrap();
        // Tag's states are all states of RockSample(11, 11): only the identity tells.
        assert!(b.particles().iter().all(|&s| rs.contains_state(s)));
        assert!(b.check_model(&rs).is_err());
        assert_eq!(data_name(b.update(&rs, 0, 0, &mut rng)), "model");
        // A model built alike is the same model.
        assert!(b.check_model(&Tag::default()).is_ok());
    }

    #[test]
    fn constructors_check_sizes_and_states() {
        use crate::planning::problems::Tag;
        let mut rng = Pcg64::seed_from_u64(5);
        let tag = Tag::default();
        for n in [0, MAX_PARTICLES + 1, usize::MAX] {
            let e = ParticleBelief::initial(&tag, n, &mut rng).unwrap_err();
            assert!(
                matches!(&e, CoreError::InvalidConfig { name, .. } if name == "num_particles"),
                "{e}"
            );
        }
        let e = ParticleBelief::new(&tag, vec![0, 870]).unwrap_err();
        assert!(e.to_string().contains("entry 1 is 870"), "{e}");
        let t = Tiger::default();
        let e = ExactBelief::new(&t, 1, vec![0.5, 0.5, 0.0]).unwrap_err();
        assert!(matches!(&e, CoreError::InvalidData { name, .. } if name == "observed"));
        let e = ExactBelief::new(&tag, 29, vec![1.0 / 30.0; 30]).unwrap_err();
        assert!(matches!(&e, CoreError::InvalidData { name, .. } if name == "observed"));
        assert!(ExactBelief::new(&tag, 28, vec![1.0 / 30.0; 30]).is_ok());
    }

    #[test]
    fn particle_belief_never_empties() {
        let t = Tiger::default();
        let mut rng = Pcg64::seed_from_u64(2);
        let mut b = ParticleBelief::new(&t, vec![0; 10]).unwrap();
        // Observation 2 ("none") is impossible after listening: no particle is consistent.
        let fb = b.update(&t, 0, 2, &mut rng).unwrap();
        assert_eq!(fb, BeliefFallback::Unweighted);
        assert_eq!(b.particles().len(), 10);
        let fb = b.update(&t, 0, 1, &mut rng).unwrap();
        assert_eq!(fb, BeliefFallback::None);
    }
}
