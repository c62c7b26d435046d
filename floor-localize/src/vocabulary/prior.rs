//! What a caller already knows of a frame's pose: a [`Prior`] on its position (restricts the
//! retrieval) and a [`Prediction`] of its camera pose (guides the matching).

use floor_db::Map;
use floor_pose::{Camera, Pose2};

/// A pose prior (tracking mode): only map images whose pose lies within `radius` metres of
/// `(x, y)` are retrieved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prior {
    /// Camera position `x`, metres, map frame.
    pub x: f64,
    /// Camera position `y`, metres, map frame.
    pub y: f64,
    /// Search radius, metres.
    pub radius: f64,
}

impl Prior {
    /// Whether map image `image` has a pose within the radius.
    pub(crate) fn admits(&self, map: &Map<'_>, image: u32) -> bool {
        map.pose(image as usize).is_some_and(|p| {
            let (dx, dy) = (p[0] - self.x, p[1] - self.y);
            dx * dx + dy * dy <= self.radius * self.radius
        })
    }
}

/// A tracker's prediction of the frame's camera pose, for guided matching: each keypoint is
/// compared only with the map image's keypoints near where the prediction puts it, instead of
/// with all of them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prediction {
    /// The predicted camera pose in the map frame.
    pub camera_pose: Pose2,
    /// The largest position error of the prediction the matching allows for, metres.
    pub position_m: f64,
    /// The largest yaw error it allows for, radians.
    pub yaw_rad: f64,
}

impl Prediction {
    /// How far, pixels of `camera`, a keypoint may lie from where the prediction puts it: the
    /// position error over the scale plus the yaw error times the image's half diagonal.
    pub fn radius_px(&self, camera: &Camera) -> f64 {
        let half_diagonal = 0.5 * libm::hypot(f64::from(camera.width), f64::from(camera.height));
        self.position_m / camera.metres_per_pixel + self.yaw_rad.abs() * half_diagonal
    }
}
