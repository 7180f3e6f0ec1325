//! The robot's decision problem, ADACORL steps 3-4 (thesis Sec. 5.4-5.5): the task and the
//! human's AMM combined into a POMDP computed on the fly, and its MDP solved by sweeping
//! the task's progress levels.

mod chain;
pub mod human;
mod interface;
pub mod mdp;
pub mod pomdp;
mod relaxed;
#[cfg(test)]
mod tests;

pub use crate::planning::mdp::LevelReport;
pub use human::{HumanAmm, ObservedMap, Responses};
pub use mdp::solve as solve_mdp;
pub use pomdp::RobotPomdp;
