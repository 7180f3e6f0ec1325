//! Online POMDP planning (thesis Sec. 5.5): the POMDP interface, beliefs, value iteration
//! for the MDP bounds, R-DESPOT (Ye, Somani, Hsu & Lee, JAIR 2017) with the interleaved
//! variant of Sec. 5.5.2 and reference POMDPs (episodes run in `crate::sim`, the one loop).

pub mod belief;
pub mod bounds;
pub mod csr;
pub mod despot;
pub mod export;
pub mod mdp;
pub mod pomdp;
pub mod problems;
pub mod tabular;
pub mod tree;
pub mod value_iteration;
pub mod workers;

pub use belief::{Belief, BeliefFallback, ExactBelief, ModelTag, ParticleBelief, MAX_PARTICLES};
pub use bounds::{DefaultPolicy, DefaultPolicySpec, UpperBound, UpperBoundSpec};
pub use despot::{Despot, DespotConfig, SearchStats, MAX_DEPTH, MAX_SECONDS, MAX_STREAM_NUMBERS};
pub use pomdp::{
    check_action, check_obs, check_state, Explicit, GroupPolicy, GroupRollout, GroupValue,
    MixedObservability, Obs, Pomdp, State, Step,
};
pub use tabular::TabularPomdp;
pub use value_iteration::{
    policy_iteration, value_iteration, MdpOptions, MdpSolution, ObservationPolicy,
};
