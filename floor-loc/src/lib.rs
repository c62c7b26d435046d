#![doc = include_str!("../README.md")]

// From a camera frame to a pose, in the order a frame goes (see the README's module map).
mod camera;
mod engine;
mod error;
mod frame;
mod localizer;
mod located;
mod tracker;

pub use camera::{SCALE_TOLERANCE, check_camera, rectify_in_place};
pub use engine::NODE_COUNTS;
pub use error::Error;
pub use frame::{Encoding, Frame, FrameError, Pixels};
pub use localizer::{FrameLocalizer, Options};
pub use located::{Failure, Located, Search, Timings};
pub use tracker::{Mode, Tracked, Tracker, TrackingConfig};

pub use floor_graph::{Camera, Lens, Mount, Pose2};
pub use floor_localize::{
    Config, EstimatorKind, Fix, ParseNameError, PositionKind, Prediction, Prior, RetrievalKind,
    Status, Strategy,
};
