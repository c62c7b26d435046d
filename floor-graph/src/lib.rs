#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![doc = include_str!("../README.md")]
// Only `cpu` (run-time instruction-set dispatch) has `unsafe`.
#![deny(unsafe_code)]
#![warn(
    clippy::std_instead_of_core,
    clippy::alloc_instead_of_core,
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic
)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

mod adjacency;
mod camera;
pub mod container;
pub mod cpu;
mod edge;
mod error;
mod graph;
mod keypoint;
pub mod math;
pub mod names;
mod pose;
mod propagate;
pub mod random;
pub mod stats;
mod view;
pub mod wire;

pub use adjacency::NormalizedAdjacency;
pub use camera::{Camera, CameraError, Lens, Mount, RELEVANT_OVERLAP};
pub use edge::EdgeWeight;
pub use error::GraphError;
pub use graph::{Graph, MIN_NODES};
pub use keypoint::{DESCRIPTOR_LEN, Descriptor, ImageSize, Keypoint};
pub use pose::{Pose2, wrap_angle};
pub use view::GraphView;
