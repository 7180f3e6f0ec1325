//! Reference POMDPs from the literature, used to test and benchmark the planner.

pub mod laser_tag;
pub mod rock_sample;
pub mod tag;
pub mod tiger;

pub use laser_tag::LaserTag;
pub use rock_sample::RockSample;
pub use tag::Tag;
pub use tiger::Tiger;
