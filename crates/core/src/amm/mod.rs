//! Agent Markov Model kernels (thesis Ch. 4). Index order follows DESIGN.md:
//! `b_x[x]`, `T_x[x, s, a, x2]` (size-1 axes broadcast), `pi[x, s, a]`.
//!
//! All kernels take every trace at once (flat arrays + offsets, [`Traces`]) and work on
//! chunks of traces in parallel; results do not depend on the thread count. [`cvi`] is the
//! batched row solver of CVI's global step (Eq. 4.34), rayon over rows.

mod chunks;
pub mod cvi;
pub mod ffbs;
pub mod forward_backward;
mod gather;
pub mod params;
mod rng;
pub mod sample;
pub mod special;
mod vexp;
pub mod viterbi;

#[cfg(test)]
mod tests;

pub use ffbs::ffbs;
pub use forward_backward::{forward_backward, ExpectedCounts, Smoothed};
pub use params::{Dims, LogParams, Traces};
pub use sample::{sample, ModelParams, Sampled};
pub use viterbi::{viterbi, Decoded};
