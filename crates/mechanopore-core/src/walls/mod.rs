//! Walls: polylines that bound the fluid in y (physics.md §4). `geometry.rs` finds the nearest
//! point of each polyline and the fluid side; `crossing.rs` is the rule for a particle that the
//! drift carried into a wall. The force of a wall is `forces/wall.rs`.

pub(crate) mod crossing;
pub mod geometry;

pub use geometry::{Nearest, Segment, Walls};
