//! adacorl-core: the hot loops of adacorl, in pure Rust (no Python).
//!
//! * [`amm`]: Agent Markov Model kernels over many traces at once (forward-backward with
//!   change-points and clamped labels, expected counts, decoding, FFBS, sampling).
//! * [`overcooked`]: the Overcooked-AI kitchens, cooking rules and the robot partner POMDP.
//! * [`planning`]: POMDP trait, R-DESPOT, value iteration, reference problems.
//! * [`task`]: the factored multi-agent MDP of a collaborative task (ADACORL step 1).
//! * [`robot`]: the robot's POMDP from a task and a human AMM, and its MDP bounds
//!   (ADACORL steps 3-4).
//! * [`sim`]: the world: a task stepped with a simulated human and a planning robot.

pub mod amm;
mod bigbuf;
pub mod error;
pub mod overcooked;
mod par;
pub mod planning;
pub mod prob;
pub mod robot;
pub mod sim;
pub mod task;

pub use error::{CoreError, Result};
