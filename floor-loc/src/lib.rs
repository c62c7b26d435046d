//! The std facade of floor-loc: one call from a camera frame to a pose.
//!
//! [`FrameLocalizer`] owns the SIFT detector, the scratch buffers and the Localizer of one
//! map; [`FrameLocalizer::locate`] takes a [`Frame`] (8- or 16-bit grey, RGB or BGR, any
//! stride) and returns a [`Located`]: the fix of the robot's `base_link` in the map frame with
//! its covariance, the time each stage took, and for a frame that cannot be placed the
//! [`Failure`] (bad input, too few keypoints, no verified candidate, ambiguous candidates).
//! [`Tracker`] runs a stream: the previous fix and a constant-velocity prediction pick the
//! map images to verify ([`FrameLocalizer::track`], no embedding and no search), and a frame
//! the prediction does not explain is localized against the whole map in the same call.
//!
//! Diagnostics go to the [`log`] facade (`debug` per frame, `info` on relocalization); the
//! binary chooses the logger.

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
pub use floor_localize::{Config, EstimatorKind, Fix, Prior, Status, Strategy};
