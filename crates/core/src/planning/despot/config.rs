//! The planner's options ([`DespotConfig`], named as in Ye et al. 2017) and their one check.

use crate::error::{CoreError, Result};
use crate::planning::belief::MAX_PARTICLES;
use crate::planning::bounds::{DefaultPolicySpec, UpperBoundSpec};

/// Options of R-DESPOT, named as in the paper.
#[derive(Debug, Clone, PartialEq)]
pub struct DespotConfig {
    /// K: number of sampled scenarios.
    pub k: usize,
    /// D: maximum search (and rollout) depth.
    pub depth: usize,
    /// lambda: regularisation, charged per belief node of the policy.
    pub lambda: f64,
    /// epsilon_0: stop when the root gap is at most this.
    pub epsilon_0: f64,
    /// xi: fraction of the root gap a node must exceed to be explored, in (0, 1].
    pub xi: f64,
    /// Wall-clock seconds per decision (> 0); `None`: no time limit (needs `max_trials`).
    pub time_budget: Option<f64>,
    /// Cap on trials per decision; gives machine-independent searches.
    pub max_trials: Option<u64>,
    /// Seconds the search stops before `time_budget`, so that a decision (belief sampling,
    /// search, clearing the last tree) returns within the budget. `None`: adaptive,
    /// [`MARGIN_FACTOR`] times a high quantile of the overruns of the last [`MARGIN_WINDOW`] clock-ended
    /// decisions (see [`margin_rank`]), at most half the budget; [`MARGIN_PRIOR`] of the
    /// budget before the first.
    pub time_margin: Option<f64>,
    pub upper_bound: UpperBoundSpec,
    pub default_policy: DefaultPolicySpec,
    pub seed: u64,
    /// Search threads; 0: one per core. With more than one, that many trials run at once
    /// (their expansions in parallel, see `run_parallel`): the same seed, trial cap and
    /// thread count give the same decisions.
    pub threads: usize,
    /// Keep the last decision's subtree under the executed action and the observation
    /// ([`Despot::plan_after`]) when it holds at least this share of the K scenarios, in
    /// (0, 1]; `None`: every decision searches afresh from the belief.
    pub reuse_min: Option<f64>,
}

impl Default for DespotConfig {
    fn default() -> Self {
        DespotConfig {
            k: 500,
            depth: 90,
            lambda: 0.0,
            epsilon_0: 1e-3,
            xi: 0.95,
            time_budget: Some(0.3),
            max_trials: None,
            time_margin: None,
            upper_bound: UpperBoundSpec::Mdp,
            default_policy: DefaultPolicySpec::ModeMdp,
            seed: 0,
            threads: 1,
            reuse_min: None,
        }
    }
}

/// A number for a message: scientific notation when very large or small.
pub(super) fn short(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// The deepest search allowed (D): 2^16 levels.
pub const MAX_DEPTH: usize = 1 << 16;
/// The most random numbers a search draws, `K * (D + 1)`: 2^26 (512 MiB).
pub const MAX_STREAM_NUMBERS: usize = 1 << 26;
/// The most search threads.
pub const MAX_THREADS: usize = 256;
/// The longest time budget or margin, in seconds (about 11.6 days).
pub const MAX_SECONDS: f64 = 1e6;

impl DespotConfig {
    /// The one check of the planner's options (each error `name: must ..., got value`):
    /// the Python package passes the numbers through unchecked and the binding maps the
    /// error to `InvalidConfigError` (`python/adacorl/planning/despot.py`).
    pub fn validate(&self) -> Result<()> {
        if self.k == 0 || self.k > MAX_PARTICLES {
            return Err(CoreError::config(
                "K",
                format!("must lie in 1..={MAX_PARTICLES}, got {}", self.k),
            ));
        }
        if self.depth == 0 || self.depth > MAX_DEPTH {
            return Err(CoreError::config(
                "D",
                format!("must lie in 1..={MAX_DEPTH}, got {}", self.depth),
            ));
        }
        if self.k.saturating_mul(self.depth + 1) > MAX_STREAM_NUMBERS {
            return Err(CoreError::config(
                "D",
                format!(
                    "K * (D + 1) = {} * {} random numbers a search exceed the maximum \
                     {MAX_STREAM_NUMBERS}; lower K or D",
                    self.k,
                    self.depth + 1
                ),
            ));
        }
        if !(self.lambda >= 0.0 && self.lambda.is_finite()) {
            return Err(CoreError::config(
                "lambda",
                format!("must be finite and >= 0, got {}", self.lambda),
            ));
        }
        if !(self.epsilon_0 >= 0.0 && self.epsilon_0.is_finite()) {
            return Err(CoreError::config(
                "epsilon_0",
                format!("must be finite and >= 0, got {}", self.epsilon_0),
            ));
        }
        if !(self.xi > 0.0 && self.xi <= 1.0) {
            return Err(CoreError::config(
                "xi",
                format!("must lie in (0, 1], got {}", self.xi),
            ));
        }
        match self.time_budget {
            Some(t) if !(t > 0.0 && t <= MAX_SECONDS) => {
                return Err(CoreError::config(
                    "time_budget",
                    format!("must lie in (0, {MAX_SECONDS:e}] seconds, got {}", short(t)),
                ))
            }
            None if self.max_trials.is_none() => {
                return Err(CoreError::config(
                    "time_budget",
                    "None needs max_trials to bound the search",
                ))
            }
            _ => {}
        }
        if let Some(m) = self.time_margin {
            let budget = self.time_budget.unwrap_or(MAX_SECONDS);
            if !(m >= 0.0 && m < budget) {
                return Err(CoreError::config(
                    "time_margin",
                    format!(
                        "must be >= 0 and below time_budget ({}), got {}",
                        short(budget),
                        short(m)
                    ),
                ));
            }
        }
        if self.max_trials == Some(0) {
            return Err(CoreError::config("max_trials", "must be >= 1, got 0"));
        }
        if let Some(r) = self.reuse_min {
            if !(r > 0.0 && r <= 1.0) {
                return Err(CoreError::config(
                    "reuse_min",
                    format!("must lie in (0, 1] (a share of K), got {}", short(r)),
                ));
            }
        }
        if self.threads > MAX_THREADS {
            return Err(CoreError::config(
                "threads",
                format!(
                    "must lie in 0..={MAX_THREADS} (0: one per core), got {}",
                    self.threads
                ),
            ));
        }
        Ok(())
    }
}
