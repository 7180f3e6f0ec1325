//! The MDP of a POMDP (its states taken as fully observable, thesis Sec. 5.5.1) as the
//! solvers see it: the options of a solve and its solution. Data only: the generic solvers
//! are in `value_iteration.rs`, a model's own structured solver is `Pomdp::solve_mdp`, and
//! both return these types, so the POMDP interface needs no solver.

use crate::error::{CoreError, Result};

/// Progress of a structured solver ([`Pomdp::solve_mdp`](super::pomdp::Pomdp::solve_mdp)) that
/// sweeps the states level by level (the robot POMDP's task progress), once per level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelReport {
    /// Levels done (including this one) and in all.
    pub done: usize,
    pub levels: usize,
    /// Sweeps this level took and its final residual `max |V - T V|`.
    pub sweeps: usize,
    pub residual: f64,
}

#[derive(Debug, Clone, Copy)]
pub struct MdpOptions {
    /// Stop when the largest change of a sweep (Bellman residual) falls below this.
    pub tolerance: f64,
    pub max_iterations: usize,
    /// Also evaluate an observation-only policy for a tabulated lower bound (structured
    /// solvers of mixed-observability models; see [`ObservationPolicy`]).
    pub observation_policy: bool,
}

impl Default for MdpOptions {
    fn default() -> Self {
        MdpOptions {
            tolerance: 1e-8,
            max_iterations: 100_000,
            observation_policy: false,
        }
    }
}

/// A policy that acts on the observed part of the state only, and a lower bound on its
/// value per state, shape `(num_states,)` each. Such a policy can be run from any belief,
/// so `sum_s b(s) values[s]` bounds the belief's optimal value from below: a default-policy
/// value that costs a table lookup instead of a rollout.
#[derive(Debug, Clone)]
pub struct ObservationPolicy {
    pub values: Vec<f64>,
    pub policy: Vec<u32>,
}

/// Result of [`value_iteration`](super::value_iteration::value_iteration) /
/// [`policy_iteration`](super::value_iteration::policy_iteration); arrays have shape `(num_states,)`.
#[derive(Debug, Clone)]
pub struct MdpSolution {
    pub values: Vec<f64>,
    pub policy: Vec<u32>,
    pub iterations: usize,
    pub residual: f64,
    /// `gamma / (1 - gamma) * residual`: `|values - V*| <= error_bound` entrywise
    /// (infinite for gamma = 1). With `one_sided`, only `values - V* <= error_bound`... see
    /// there.
    pub error_bound: f64,
    /// The values were iterated down from a super-solution, so `values >= V*` exactly and
    /// `values - error_bound <= V*` (a structured solver's answer, `Pomdp::solve_mdp`; the
    /// robot POMDP's solver gives the second on the states its initial progress can reach).
    pub one_sided: bool,
    /// With `MdpOptions::observation_policy`, where the solver supports it.
    pub lower: Option<ObservationPolicy>,
}

impl MdpSolution {
    /// An upper bound on the optimal MDP value of each state: `values` when they are one
    /// (`one_sided`), else `values + error_bound`.
    pub fn upper_bound(&self) -> Vec<f64> {
        if self.one_sided {
            return self.values.clone();
        }
        self.values.iter().map(|v| v + self.error_bound).collect()
    }
}

/// Validate the options of any MDP solver.
pub(crate) fn check_options(opts: &MdpOptions) -> Result<()> {
    if !(opts.tolerance > 0.0 && opts.tolerance.is_finite()) {
        return Err(CoreError::config(
            "tolerance",
            format!("must be finite and > 0, got {}", opts.tolerance),
        ));
    }
    if opts.max_iterations == 0 {
        return Err(CoreError::config("max_iterations", "must be >= 1, got 0"));
    }
    Ok(())
}
