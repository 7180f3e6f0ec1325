//! The collaborative task, ADACORL step 1 (thesis Sec. 5.2): a factored multi-agent MDP held
//! as factor tables plus their coupling, never as an enumerated joint table.

pub mod factor;
pub mod model;
#[cfg(test)]
pub(crate) mod testing;

pub use factor::{FactorDims, FactorTable, Names};
pub use model::{FactoredTask, Rewards, TaskParts, TaskStep};
