//! The world of the experiments (thesis Sec. 5.6): simulated humans and closed-loop
//! episodes of a task with a robot planning online.

pub mod human;
#[cfg(test)]
mod tests;
pub mod world;

pub use human::{AmmHuman, Effect, IntentHuman, IntentSpec, SimHuman, Talk};
pub use world::{
    human_traces, run_episode, EpisodeRecord, HumanTraces, Outcome, World, WorldOptions,
};
