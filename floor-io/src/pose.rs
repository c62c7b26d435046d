//! Planar poses and the camera of DESIGN.md: floor-graph's types, which every crate shares.
pub use floor_graph::{Camera, Pose2, wrap_angle};
