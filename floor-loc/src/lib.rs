#![doc = include_str!("../README.md")]

mod frame;
mod localizer;
mod tracker;

pub use frame::{Encoding, Frame, FrameError, Pixels};
pub use localizer::{
    Error, Failure, FrameLocalizer, Located, NODE_COUNTS, Options, SCALE_TOLERANCE, Search,
    Timings, check_camera, rectify_in_place,
};
pub use tracker::{Mode, Tracked, Tracker, TrackingConfig};

pub use floor_graph::{Camera, Lens, Mount, Pose2};
pub use floor_localize::{Config, EstimatorKind, Fix, Prediction, Prior, Status, Strategy};
