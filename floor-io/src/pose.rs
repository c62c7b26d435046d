//! Planar poses and the camera (docs/ARCHITECTURE.md, "Frames and units"): floor-graph's
//! types, which every crate shares.
pub use floor_graph::{Camera, Pose2, wrap_angle};
