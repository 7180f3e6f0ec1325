//! The world of the experiments (thesis Sec. 5.6): simulated humans and the one closed loop
//! in which any teammate (simulated, replayed, a person) and any robot policy (R-DESPOT,
//! silent or with messages, the hand-crafted rules, a script) run.

pub mod closed_loop;
pub mod human;
pub mod policy;
pub mod rules;
pub mod teammate;
#[cfg(test)]
mod tests;
pub mod traces;
pub mod worlds;

pub use closed_loop::{run, EpisodeRecord, Loop, StepOutcome};
pub use human::{AmmHuman, Effect, IntentHuman, IntentSpec, SimHuman, Talk};
pub use policy::{DespotPolicy, DespotState, ExternalPolicy, Policy, ScriptedPolicy, Seen, View};
pub use rules::{CommRules, RuleCommand, RulesMemory};
pub use teammate::{External, ReplayedTrace, Simulated, Teammate};
pub use traces::{human_traces, HumanTraces};
pub use worlds::{BeliefKind, ModelWorld, Outcome, RobotBelief, TaskWorld, World};
