//! Overcooked-AI (Carroll et al., NeurIPS 2019) in Rust: the five kitchens of the human
//! study, the package's cooking rules, a greedy chef, the features of behaviour cloning and
//! the robot partner's POMDP over the human's hidden subtask.
//!
//! * [`layout`]: grids, floor cells, counters and pots.
//! * [`game`]: the state and one step of the rules (checked against the `overcooked-ai`
//!   package on the human games by `tests/test_overcooked_dynamics.py`).
//! * [`chef`]: shortest paths and the greedy chef (the search's default policy).
//! * [`features`]: one chef's view for behaviour cloning.
//! * [`partner`]: [`PartnerPomdp`], for R-DESPOT.

pub mod chef;
pub mod features;
pub mod game;
pub mod layout;
pub mod partner;

pub use game::{step, Chef, Events, GameState, Pot, Rules};
pub use layout::{Layout, LAYOUTS};
pub use partner::PartnerPomdp;

#[cfg(test)]
mod tests;
