//! The POMDP interface shared by every model and solver.
//!
//! A model is generative: [`Pomdp::step`] maps `(state, action, u)` with `u` uniform in
//! `[0, 1)` to the next state, observation, reward and a terminal flag. It is a pure
//! function of its arguments, so a scenario (a start state plus one random number per
//! depth) fixes a whole simulated history: DESPOT's determinised scenarios (Ye et al. 2017,
//! Sec. 3) rest on this.
//!
//! Optional parts, reached through methods returning `Option`:
//! * [`Explicit`]: state indexing `0..num_states`, transition distributions and expected
//!   rewards, for value iteration (Sec. 5.5.1 of the thesis: the MDP bounds).
//! * [`MixedObservability`]: the state is "observed part + hidden factor" (thesis Sec. 5.4:
//!   task state `s` observed, human latent `x_H` hidden); enables the exact belief.
//! * problem-specific MDP values and actions ([`Pomdp::mdp_upper_bound`],
//!   [`Pomdp::mdp_action`]) where a closed form beats value iteration (RockSample).

use super::mdp::{LevelReport, MdpOptions, MdpSolution};
use crate::error::{CoreError, Result};
use rand::RngCore;
use std::hash::{Hash, Hasher};

/// A state, encoded as an integer. Explicit models use `0..num_states`.
pub type State = u64;
/// An observation, encoded as an integer.
pub type Obs = u64;

/// One scenario of a search (a tree node's, or a rollout's): its index (which random stream) and its current state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Particle {
    pub scenario: u32,
    pub state: State,
}

/// The outcome of one generative step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    pub next: State,
    pub obs: Obs,
    pub reward: f64,
    /// `next` is terminal: no reward accrues after it.
    pub terminal: bool,
}

/// A discrete-action POMDP with a determinised generative model.
pub trait Pomdp: Send + Sync {
    /// Number of actions; actions are `0..num_actions()`.
    fn num_actions(&self) -> usize;
    /// Discount factor gamma in `(0, 1]`.
    fn discount(&self) -> f64;
    /// `(state, action, u) -> (next, obs, reward, terminal)`, deterministic given `u` in `[0, 1)`.
    fn step(&self, state: State, action: usize, u: f64) -> Step;
    /// `Pr(obs | next, action)`; used to weight particles in the belief update.
    fn obs_prob(&self, obs: Obs, next: State, action: usize) -> f64;
    /// Draw `n` particles of the initial belief. A model whose initial belief fixes an
    /// observed part (Tag: the robot knows its own cell) draws that part once per call.
    fn initial_particles(&self, n: usize, rng: &mut dyn RngCore) -> Vec<State>;
    /// Whether `state` is terminal (absorbing, zero reward).
    fn is_terminal(&self, state: State) -> bool;
    /// `(min, max)` immediate reward; gives the constant bounds `r / (1 - gamma)`.
    fn reward_range(&self) -> (f64, f64);
    /// Repair a propagated particle `next` into a state consistent with `obs` after
    /// `action`; used when no particle survives a belief update. `None`: no repair known
    /// (the belief then keeps the propagated particles, see `belief.rs`).
    fn proposal(
        &self,
        _next: State,
        _action: usize,
        _obs: Obs,
        _rng: &mut dyn RngCore,
    ) -> Option<State> {
        None
    }
    /// The most likely state among `particles` (non-empty), for the mode-MDP default policy.
    /// Default: the most frequent particle, ties to the smallest state.
    fn mode_state(&self, particles: &[State]) -> State {
        self.mode_state_with(particles, &mut Vec::new())
    }
    /// [`Pomdp::mode_state`] with a caller-owned scratch buffer, so the rollouts of the
    /// default policy allocate nothing per step. Models with a cheaper mode override both.
    fn mode_state_with(&self, particles: &[State], scratch: &mut Vec<State>) -> State {
        mode_by_sort(particles, scratch)
    }
    /// The explicit part, if the model has one.
    fn explicit(&self) -> Option<&dyn Explicit> {
        None
    }
    /// The mixed-observability factorisation, if the model has one.
    fn mixed(&self) -> Option<&dyn MixedObservability> {
        None
    }
    /// A closed-form upper bound on the optimal MDP value of `state` (fully observable).
    fn mdp_upper_bound(&self, _state: State) -> Option<f64> {
        None
    }
    /// A closed-form optimal MDP action at `state`.
    fn mdp_action(&self, _state: State) -> Option<usize> {
        None
    }
    /// A solver of the fully observable MDP that exploits the model's structure (the robot
    /// POMDP sweeps its task progress in order). `None`: value iteration flattens the model
    /// into a transition table. `report` hears of each level solved.
    fn solve_mdp(
        &self,
        _opts: &MdpOptions,
        _interrupt: &dyn Fn() -> bool,
        _report: &mut dyn FnMut(LevelReport),
    ) -> Option<Result<MdpSolution>> {
        None
    }
    /// The value of a belief-level default policy run on one group of scenarios that share
    /// a history (a tree node), when the model can compute it faster than the planner's
    /// generic rollout (which steps every scenario through `step` and regroups them by
    /// observation after each step). The result must equal that rollout's, up to the
    /// rounding of a different summation order: the sum over the group of
    /// `sum_{t = depth}^{end - 1} gamma^t r_t` (absolute discount `discount_pow[t]`), the
    /// policy choosing its action from the group's [`Pomdp::mode_state`] at every step,
    /// scenarios that observe differently splitting into groups, terminated scenarios
    /// dropping out, scenario `i` reading `streams.u(i, t)` at depth `t`.
    /// [`GroupValue::Unsupported`]: use the generic rollout; [`GroupValue::Cut`]: `cut()`
    /// said the deadline passed.
    fn group_rollout(&self, _rollout: &GroupRollout<'_>, _group: &[Particle]) -> GroupValue {
        GroupValue::Unsupported
    }
    /// The exact initial belief as `(state, probability)` pairs of positive mass, when the
    /// model can list it (the exporters write it; `None`: the model cannot, e.g. its initial
    /// states are drawn by a sampler only).
    fn initial_distribution(&self) -> Option<Vec<(State, f64)>> {
        None
    }
    /// Append `(obs, Pr(obs | next, action))` of positive mass to `out` (cleared first) and
    /// return true, when the model knows its observation support; false: the exporters scan
    /// `obs_prob` over every observation `0..num_observations`.
    fn observation_distribution(
        &self,
        _next: State,
        _action: usize,
        _out: &mut Vec<(Obs, f64)>,
    ) -> bool {
        false
    }
    /// A short human-readable name.
    fn name(&self) -> String;
    /// Number of observations (`0..num_observations`), when the model knows it: beliefs
    /// and planners refuse an observation outside this range. `None`: not checked.
    fn num_observations(&self) -> Option<u64> {
        None
    }
    /// Whether `state` is a state of this model. Default: below the explicit part's
    /// `num_states` (every state of a model without one).
    fn contains_state(&self, state: State) -> bool {
        match self.explicit() {
            Some(e) => u128::from(state) < e.num_states() as u128,
            None => true,
        }
    }
    /// The model's identity, recorded by the beliefs built for it and compared by the
    /// planner: a belief of another model is refused. Default: a hash of the model's
    /// signature (name, sizes, discount), so two equal models built twice agree; models
    /// whose signature does not pin their content (tabular ones) add a hash of their tables.
    fn fingerprint(&self) -> u64 {
        signature_hash(self)
    }
}

/// A belief-level default policy, as [`Pomdp::group_rollout`] sees it.
#[derive(Debug, Clone, Copy)]
pub enum GroupPolicy<'a> {
    /// The same action at every step.
    Fixed(usize),
    /// [`Pomdp::mdp_action`] of the group's mode state.
    ModelMdp,
    /// `table[mode state]` (a value-iteration or user policy, shape `(num_states,)`).
    Table(&'a [u32]),
}

impl GroupPolicy<'_> {
    /// The action at a group whose mode state is `mode` (0 for a state outside a table).
    #[inline]
    pub fn action(&self, model: &dyn Pomdp, mode: State) -> usize {
        match *self {
            GroupPolicy::Fixed(a) => a,
            GroupPolicy::ModelMdp => model.mdp_action(mode).unwrap_or(0),
            GroupPolicy::Table(t) => t.get(mode as usize).map_or(0, |&a| a as usize),
        }
    }
    /// Whether the action depends on the group's mode (else it is fixed).
    pub fn needs_mode(&self) -> bool {
        !matches!(self, GroupPolicy::Fixed(_))
    }
}

/// One default-policy rollout request: the policy, the depths, the scenarios' random numbers
/// and the search's clock.
pub struct GroupRollout<'a> {
    pub policy: GroupPolicy<'a>,
    /// Depth of the group's node (the first step is taken at this depth).
    pub depth: usize,
    /// D: no step is taken at this depth or deeper.
    pub end: usize,
    /// `discount_pow[t] = gamma^t`, at least `end + 1` entries.
    pub discount_pow: &'a [f64],
    /// `streams[t * k + scenario]`, depths `0..=end`.
    pub streams: &'a [f64],
    pub k: usize,
    /// True once the search's deadline passed; poll it every few depths.
    pub cut: &'a dyn Fn() -> bool,
}

impl GroupRollout<'_> {
    /// The random number of `scenario` at `depth` (depths past `end` read `end`'s).
    #[inline]
    pub fn u(&self, scenario: u32, depth: usize) -> f64 {
        self.streams[depth.min(self.end) * self.k + scenario as usize]
    }
}

/// What [`Pomdp::group_rollout`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GroupValue {
    /// The summed discounted rewards of the group (not divided by K).
    Value(f64),
    /// The model has no faster way for this policy or group.
    Unsupported,
    /// The deadline passed before the value was known.
    Cut,
}

/// The default [`Pomdp::fingerprint`]: name, action, state, observation and hidden counts
/// and the discount's bits.
pub fn signature_hash<M: Pomdp + ?Sized>(model: &M) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    model.name().hash(&mut h);
    model.num_actions().hash(&mut h);
    model.explicit().map(|e| e.num_states()).hash(&mut h);
    model.mixed().map(|m| m.num_hidden()).hash(&mut h);
    model.num_observations().hash(&mut h);
    model.discount().to_bits().hash(&mut h);
    h.finish()
}

/// `action` must be one of the model's actions (`name` for the error).
pub fn check_action(model: &dyn Pomdp, name: &str, action: usize) -> Result<()> {
    if action >= model.num_actions() {
        return Err(CoreError::data(
            name,
            format!(
                "{action} is outside the actions 0..{} of {}",
                model.num_actions(),
                model.name()
            ),
        ));
    }
    Ok(())
}

/// `state` must be one of the model's states (`name` for the error).
pub fn check_state(model: &dyn Pomdp, name: &str, state: State) -> Result<()> {
    if !model.contains_state(state) {
        let range = model
            .explicit()
            .map_or(String::new(), |e| format!(" 0..{}", e.num_states()));
        return Err(CoreError::data(
            name,
            format!("{state} is outside the states{range} of {}", model.name()),
        ));
    }
    Ok(())
}

/// `obs` must be one of the model's observations, when it knows how many it has.
pub fn check_obs(model: &dyn Pomdp, name: &str, obs: Obs) -> Result<()> {
    if let Some(n) = model.num_observations() {
        if obs >= n {
            return Err(CoreError::data(
                name,
                format!(
                    "{obs} is outside the observations 0..{n} of {}",
                    model.name()
                ),
            ));
        }
    }
    Ok(())
}

/// The explicit part of a model, over states `0..num_states()`.
pub trait Explicit: Send + Sync {
    fn num_states(&self) -> usize;
    /// Append `(next, probability)` pairs of `T(. | state, action)` to `out` (cleared first).
    fn transitions(&self, state: State, action: usize, out: &mut Vec<(State, f64)>);
    /// Expected immediate reward `R(state, action)`.
    fn reward(&self, state: State, action: usize) -> f64;
}

/// A state that factors as `(observed, hidden)` with the hidden factor in `0..num_hidden()`.
pub trait MixedObservability: Send + Sync {
    fn num_hidden(&self) -> usize;
    /// `state -> (observed part, hidden value)`.
    fn split(&self, state: State) -> (u64, usize);
    /// `(observed part, hidden value) -> state`.
    fn join(&self, observed: u64, hidden: usize) -> State;
    /// Number of observed parts (`0..num_observed`), when the model knows it; beliefs check
    /// an observed part against it.
    fn num_observed(&self) -> Option<u64> {
        None
    }
    /// The exact initial belief: its observed part and `Pr(hidden)`, shape `(num_hidden,)`.
    /// Like [`Pomdp::initial_particles`], the observed part may be drawn from `rng`.
    fn initial_hidden(&self, rng: &mut dyn RngCore) -> (u64, Vec<f64>);
}

/// The most frequent of `particles` (non-empty), ties to the smallest state, sorting a copy
/// in `scratch`: the default [`Pomdp::mode_state_with`].
pub fn mode_by_sort(particles: &[State], scratch: &mut Vec<State>) -> State {
    if particles.len() == 1 {
        return particles[0];
    }
    scratch.clear();
    scratch.extend_from_slice(particles);
    scratch.sort_unstable();
    let sorted = &scratch[..];
    let (mut best, mut best_n, mut i) = (sorted[0], 0, 0);
    while i < sorted.len() {
        let j = i + sorted[i..].partition_point(|&s| s == sorted[i]);
        if j - i > best_n {
            best = sorted[i];
            best_n = j - i;
        }
        i = j;
    }
    best
}

/// Inverse-CDF draw from `(value, probability)` pairs with one uniform `u`; also returns the
/// uniform rescaled within the chosen bin, so one number can drive a second, independent
/// draw (transition then observation) without breaking determinism.
pub fn draw_with_rest<T: Copy>(items: &[(T, f64)], u: f64) -> (T, f64) {
    let mut acc = 0.0;
    for &(v, p) in items {
        if p > 0.0 && u < acc + p {
            return (v, ((u - acc) / p).clamp(0.0, 1.0 - f64::EPSILON));
        }
        acc += p;
    }
    // Rounding: u above the accumulated mass picks the last item with positive mass.
    let last = items
        .iter()
        .rev()
        .find(|(_, p)| *p > 0.0)
        .unwrap_or(&items[items.len() - 1]);
    (last.0, 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_of_the_reference_models() {
        use crate::planning::problems::{RockSample, Tag, Tiger};
        let models: Vec<(Box<dyn Pomdp>, u64, u64)> = vec![
            (Box::new(Tiger::default()), 3, 3),
            (Box::new(Tag::default()), 870, 58),
            (Box::new(RockSample::new(7, 8).unwrap()), (49 << 8) + 1, 3),
        ];
        for (m, states, obs) in models {
            assert!(m.contains_state(states - 1) && !m.contains_state(states));
            assert!(!m.contains_state(u64::MAX));
            assert_eq!(m.num_observations(), Some(obs));
            assert!(check_obs(m.as_ref(), "obs", obs - 1).is_ok());
            let e = check_obs(m.as_ref(), "obs", obs).unwrap_err();
            assert!(matches!(e, CoreError::InvalidData { ref name, .. } if name == "obs"));
            let e = check_state(m.as_ref(), "state", states).unwrap_err();
            assert!(matches!(e, CoreError::InvalidData { ref name, .. } if name == "state"));
            let e = check_action(m.as_ref(), "action", m.num_actions()).unwrap_err();
            assert!(matches!(e, CoreError::InvalidData { ref name, .. } if name == "action"));
        }
        // Fingerprints tell models apart and agree for models built alike.
        let a = RockSample::new(7, 8).unwrap().fingerprint();
        assert_eq!(a, RockSample::new(7, 8).unwrap().fingerprint());
        assert_ne!(a, RockSample::new(7, 7).unwrap().fingerprint());
        assert_ne!(Tag::default().fingerprint(), Tiger::default().fingerprint());
    }

    #[test]
    fn draw_with_rest_is_inverse_cdf_and_rest_is_uniform_in_bin() {
        let items = [(0u64, 0.25), (1, 0.0), (2, 0.75)];
        assert_eq!(draw_with_rest(&items, 0.1).0, 0);
        assert_eq!(draw_with_rest(&items, 0.25).0, 2);
        let (v, rest) = draw_with_rest(&items, 0.625);
        assert_eq!(v, 2);
        assert!((rest - 0.5).abs() < 1e-12);
        assert_eq!(draw_with_rest(&items, 0.999_999_999_999).0, 2);
    }
}
