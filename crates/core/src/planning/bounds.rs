//! Bounds of R-DESPOT, resolved once before search (thesis Sec. 5.5.1).
//!
//! * Upper bound on a scenario's value: a constant, per-state values (the MDP value from
//!   value iteration, plus its error bound) or the model's closed-form MDP value.
//! * Default policy for the lower-bound rollouts: a fixed action, or the mode-MDP policy
//!   `pi_0(b) = pi_MDP(argmax_s b(s))` (Ye et al. 2017, Sec. 6.1) from a value-iteration
//!   policy table or the model's closed-form MDP action.
//! * Optionally the per-scenario MDP policy: every scenario follows `pi_MDP` at its own
//!   state. Cheaper (no grouping, no mode), but clairvoyant: its value is not achievable by
//!   a belief-based policy, so it is an optimistic "lower" bound (on RockSample, whose MDP
//!   policy is deterministic, it equals the MDP upper bound and closes every gap at once).

use super::pomdp::{Pomdp, State};
use super::value_iteration::{value_iteration, MdpOptions};
use crate::error::{CoreError, Result};
use std::sync::Arc;

/// The upper bound `U(s)` used at every new tree node (averaged over its scenarios).
#[derive(Debug, Clone)]
pub enum UpperBound {
    Constant(f64),
    /// `values[s]`, shape `(num_states,)`.
    StateValues(Arc<Vec<f64>>),
    /// [`Pomdp::mdp_upper_bound`].
    ModelMdp,
}

/// The default policy of the rollouts.
#[derive(Debug, Clone)]
pub enum DefaultPolicy {
    Fixed(usize),
    /// Mode-MDP with `policy[s]`, shape `(num_states,)`.
    ModeMdp(Arc<Vec<u32>>),
    /// Mode-MDP with [`Pomdp::mdp_action`].
    ModelModeMdp,
    /// Per-scenario MDP with `policy[s]`, shape `(num_states,)` (see the module docs).
    ScenarioMdp(Arc<Vec<u32>>),
    /// Per-scenario MDP with [`Pomdp::mdp_action`].
    ScenarioModelMdp,
    /// A policy of the observed part only, with a lower bound on its value per state
    /// ([`crate::planning::ObservationPolicy`]): a node's default value is the table's
    /// average over its scenarios, no rollout. Its action at a belief is `policy[s]` of the
    /// scenarios' most likely state.
    Tabulated {
        policy: Arc<Vec<u32>>,
        values: Arc<Vec<f64>>,
    },
}

/// The upper bound the user asked for; [`resolve`] turns it into an [`UpperBound`]. A
/// type of its own (not shared with the default policy), so that an option of one bound
/// cannot pass as the other's.
#[derive(Debug, Clone, PartialEq)]
pub enum UpperBoundSpec {
    /// The MDP value (closed form if the model has one, else value iteration).
    Mdp,
    /// `r_max / (1 - gamma)`.
    RewardRange,
    /// A constant (finite).
    Constant(f64),
    /// User-given `U(s)` per state, shape `(num_states,)` (explicit models).
    StateValues(Vec<f64>),
    /// Per-state values computed once (`planning.bounds`) and shared by every planner of
    /// the model, shape `(num_states,)`.
    SharedValues(Arc<Vec<f64>>),
}

/// The default (rollout) policy the user asked for, the lower bound's; [`resolve`] turns
/// it into a [`DefaultPolicy`].
#[derive(Debug, Clone, PartialEq)]
pub enum DefaultPolicySpec {
    /// The MDP action at the scenarios' most likely state (mode-MDP, thesis Sec. 5.5.1).
    ModeMdp,
    /// The per-scenario MDP policy (see the module docs).
    ScenarioMdp,
    /// One action always.
    FixedAction(usize),
    /// A user-given action per state, shape `(num_states,)`, used as mode-MDP is (the
    /// action at the scenarios' most likely state).
    StatePolicy(Vec<u32>),
    /// A shared per-state policy, used as mode-MDP, shape `(num_states,)`.
    SharedPolicy(Arc<Vec<u32>>),
    /// A shared observation-only policy and a lower bound on its value per state
    /// ([`DefaultPolicy::Tabulated`]).
    SharedTabulated {
        policy: Arc<Vec<u32>>,
        values: Arc<Vec<f64>>,
    },
}

/// Every action of a per-state policy must be one of the model's.
fn check_actions(pi: &[u32], na: usize) -> Result<()> {
    if let Some(i) = pi.iter().position(|&a| a as usize >= na) {
        return Err(CoreError::config(
            "default_policy",
            format!("action {} of state {i} is outside 0..{na}", pi[i]),
        ));
    }
    Ok(())
}

/// The state count a per-state table must match: the model's explicit part's.
fn table_len(model: &dyn Pomdp, name: &str, len: usize) -> Result<()> {
    let Some(ns) = model.explicit().map(|e| e.num_states()) else {
        return Err(CoreError::config(
            name,
            "a per-state table needs a model with explicit states",
        ));
    };
    if len != ns {
        return Err(CoreError::config(
            name,
            format!("has {len} entries, the model has {ns} states"),
        ));
    }
    Ok(())
}

impl UpperBound {
    #[inline]
    pub fn value(&self, model: &dyn Pomdp, s: State) -> f64 {
        match self {
            UpperBound::Constant(c) => *c,
            UpperBound::StateValues(v) => v.get(s as usize).copied().unwrap_or(0.0),
            UpperBound::ModelMdp => model.mdp_upper_bound(s).unwrap_or(0.0),
        }
    }
}

impl DefaultPolicy {
    /// The action for a group of scenarios sharing one history (a belief), `states` non-empty.
    #[inline]
    pub fn action(&self, model: &dyn Pomdp, states: &[State]) -> usize {
        self.action_with(model, states, &mut Vec::new())
    }

    /// [`DefaultPolicy::action`] with a scratch buffer for the mode (no allocation). For the
    /// per-scenario policies a group's action is that of its first scenario's state (only
    /// reached at a leaf's final action choice; rollouts use [`DefaultPolicy::state_action`]).
    #[inline]
    pub fn action_with(
        &self,
        model: &dyn Pomdp,
        states: &[State],
        scratch: &mut Vec<State>,
    ) -> usize {
        match self {
            DefaultPolicy::Fixed(a) => *a,
            DefaultPolicy::ModeMdp(pi) | DefaultPolicy::Tabulated { policy: pi, .. } => {
                lookup(pi, model.mode_state_with(states, scratch))
            }
            DefaultPolicy::ModelModeMdp => model
                .mdp_action(model.mode_state_with(states, scratch))
                .unwrap_or(0),
            DefaultPolicy::ScenarioMdp(_) | DefaultPolicy::ScenarioModelMdp => {
                self.state_action(model, model.mode_state_with(states, scratch))
            }
        }
    }

    /// Whether each scenario picks its own action (rollouts then run scenario by scenario).
    pub fn per_scenario(&self) -> bool {
        matches!(
            self,
            DefaultPolicy::ScenarioMdp(_) | DefaultPolicy::ScenarioModelMdp
        )
    }

    /// The MDP action at one state (per-scenario policies; the others act on the state as a
    /// one-particle belief).
    #[inline]
    pub fn state_action(&self, model: &dyn Pomdp, s: State) -> usize {
        match self {
            DefaultPolicy::Fixed(a) => *a,
            DefaultPolicy::ModeMdp(pi)
            | DefaultPolicy::ScenarioMdp(pi)
            | DefaultPolicy::Tabulated { policy: pi, .. } => lookup(pi, s),
            DefaultPolicy::ModelModeMdp | DefaultPolicy::ScenarioModelMdp => {
                model.mdp_action(s).unwrap_or(0)
            }
        }
    }
}

#[inline]
fn lookup(pi: &[u32], s: State) -> usize {
    pi.get(s as usize).map_or(0, |&a| a as usize)
}

/// Resolve the specifications once: runs value iteration at most once for both.
pub fn resolve(
    model: &dyn Pomdp,
    upper: &UpperBoundSpec,
    default: &DefaultPolicySpec,
    interrupt: &dyn Fn() -> bool,
) -> Result<(UpperBound, DefaultPolicy)> {
    let na = model.num_actions();
    let probe = model.initial_particles(1, &mut rand::rngs::mock::StepRng::new(0, 1))[0];
    let closed_value = model.mdp_upper_bound(probe).is_some();
    let closed_action = model.mdp_action(probe).is_some();
    let mdp_default = matches!(
        default,
        DefaultPolicySpec::ModeMdp | DefaultPolicySpec::ScenarioMdp
    );
    let needs_vi =
        (*upper == UpperBoundSpec::Mdp && !closed_value) || (mdp_default && !closed_action);
    let sol = if needs_vi {
        Some(value_iteration(model, &MdpOptions::default(), interrupt)?)
    } else {
        None
    };
    let ub = match upper {
        UpperBoundSpec::Mdp if closed_value => UpperBound::ModelMdp,
        UpperBoundSpec::Mdp => {
            UpperBound::StateValues(Arc::new(sol.as_ref().expect("solved").upper_bound()))
        }
        UpperBoundSpec::Constant(c) if c.is_finite() => UpperBound::Constant(*c),
        UpperBoundSpec::Constant(c) => {
            return Err(CoreError::config(
                "upper_bound",
                format!("a constant bound must be finite, got {c}"),
            ))
        }
        UpperBoundSpec::StateValues(v) => {
            table_len(model, "upper_bound", v.len())?;
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(CoreError::config(
                    "upper_bound",
                    format!("value of state {i} is {}, not finite", v[i]),
                ));
            }
            UpperBound::StateValues(Arc::new(v.clone()))
        }
        UpperBoundSpec::SharedValues(v) => {
            table_len(model, "upper_bound", v.len())?;
            UpperBound::StateValues(v.clone())
        }
        UpperBoundSpec::RewardRange => {
            let g = model.discount();
            if g >= 1.0 {
                return Err(CoreError::config(
                    "upper_bound",
                    "reward-range bound needs discount < 1",
                ));
            }
            UpperBound::Constant(model.reward_range().1.max(0.0) / (1.0 - g))
        }
    };
    let dp = match default {
        DefaultPolicySpec::ModeMdp if closed_action => DefaultPolicy::ModelModeMdp,
        DefaultPolicySpec::ModeMdp => DefaultPolicy::ModeMdp(Arc::new(sol.expect("solved").policy)),
        DefaultPolicySpec::ScenarioMdp if closed_action => DefaultPolicy::ScenarioModelMdp,
        DefaultPolicySpec::ScenarioMdp => {
            DefaultPolicy::ScenarioMdp(Arc::new(sol.expect("solved").policy))
        }
        DefaultPolicySpec::FixedAction(a) if *a < na => DefaultPolicy::Fixed(*a),
        DefaultPolicySpec::FixedAction(a) => {
            return Err(CoreError::config(
                "default_policy",
                format!("action {a} is outside 0..{na}"),
            ))
        }
        DefaultPolicySpec::StatePolicy(pi) => {
            table_len(model, "default_policy", pi.len())?;
            check_actions(pi, na)?;
            DefaultPolicy::ModeMdp(Arc::new(pi.clone()))
        }
        DefaultPolicySpec::SharedTabulated { policy, values } => {
            table_len(model, "default_policy", policy.len())?;
            table_len(model, "default_policy", values.len())?;
            check_actions(policy, na)?;
            DefaultPolicy::Tabulated {
                policy: policy.clone(),
                values: values.clone(),
            }
        }
        DefaultPolicySpec::SharedPolicy(pi) => {
            table_len(model, "default_policy", pi.len())?;
            check_actions(pi, na)?;
            DefaultPolicy::ModeMdp(pi.clone())
        }
    };
    Ok((ub, dp))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::pomdp::{Obs, Step};
    use crate::planning::problems::Tiger;
    use rand::RngCore;

    /// Tiger without its explicit part: per-state tables cannot be checked against it.
    struct Opaque(Tiger);

    impl Pomdp for Opaque {
        fn num_actions(&self) -> usize {
            self.0.num_actions()
        }
        fn discount(&self) -> f64 {
            self.0.discount()
        }
        fn step(&self, s: State, a: usize, u: f64) -> Step {
            self.0.step(s, a, u)
        }
        fn obs_prob(&self, o: Obs, s: State, a: usize) -> f64 {
            self.0.obs_prob(o, s, a)
        }
        fn initial_particles(&self, n: usize, rng: &mut dyn RngCore) -> Vec<State> {
            self.0.initial_particles(n, rng)
        }
        fn is_terminal(&self, s: State) -> bool {
            self.0.is_terminal(s)
        }
        fn reward_range(&self) -> (f64, f64) {
            self.0.reward_range()
        }
        fn name(&self) -> String {
            "opaque tiger".into()
        }
    }

    fn config_error(r: Result<(UpperBound, DefaultPolicy)>) -> (String, String) {
        match r {
            Err(CoreError::InvalidConfig { name, message }) => (name, message),
            Err(e) => panic!("wrong error {e}"),
            Ok(_) => panic!("accepted"),
        }
    }

    #[test]
    fn per_state_tables_need_explicit_states() {
        let fixed = DefaultPolicySpec::FixedAction(0);
        let r = resolve(
            &Opaque(Tiger::default()),
            &UpperBoundSpec::StateValues(vec![0.0; 2]),
            &fixed,
            &|| false,
        );
        let (name, message) = config_error(r);
        assert_eq!(name, "upper_bound");
        assert!(message.contains("explicit states"), "{message}");
        let c = UpperBoundSpec::Constant(1.0);
        let r = resolve(
            &Opaque(Tiger::default()),
            &c,
            &DefaultPolicySpec::StatePolicy(vec![0; 2]),
            &|| false,
        );
        assert_eq!(config_error(r).0, "default_policy");
    }

    #[test]
    fn per_state_tables_are_used_as_given() {
        let tiger = Tiger::default();
        let ns = tiger.explicit().unwrap().num_states();
        let values: Vec<f64> = (0..ns).map(|s| s as f64).collect();
        let (ub, dp) = resolve(
            &tiger,
            &UpperBoundSpec::StateValues(values.clone()),
            &DefaultPolicySpec::StatePolicy(vec![1; ns]),
            &|| false,
        )
        .unwrap();
        for s in 0..ns as State {
            assert_eq!(ub.value(&tiger, s), values[s as usize]);
            assert_eq!(dp.state_action(&tiger, s), 1);
        }
    }
}
