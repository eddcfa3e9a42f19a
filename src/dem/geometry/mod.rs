//! Geometry of plates in the plane: where two plates face each other and at what gap.

pub mod cells;
pub mod segment;

pub use segment::{closest_points, Facing, Segment};
