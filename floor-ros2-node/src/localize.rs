//! What the node asks of a localizer: one grey frame in, at most one fix out.

use floor_graph::Pose2;
use floor_ros2::GreyImage;

/// A pose prior from `/initialpose` (rviz's "2D Pose Estimate"): `base_link` in the
/// message's frame (the node passes only priors in `map`), `(x, y, yaw)` and its 3x3
/// covariance, with the message's stamp.
pub type Prior = floor_ros2::convert::PlanarPose;

/// A fix: `base_link` in `map` (REP-105), metres and radians, yaw counter-clockwise from
/// `+x` (REP-103), with the 3x3 covariance of `(x, y, yaw)`. The node stamps it with the
/// frame's stamp and publishes it through [`floor_ros2::fix_to_pose_msg`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fix {
    /// `base_link` in `map`.
    pub pose: Pose2,
    /// Row-major covariance of `(x, y, yaw)`, in m^2, m rad and rad^2.
    pub covariance: [[f64; 3]; 3],
}

/// A localizer as the node drives it: called once per usable camera frame, in the order the
/// frames arrive.
///
/// `stamp_ns` is the frame's `header.stamp` in nanoseconds; `image` the frame as
/// [`floor_ros2::image_to_grey`] made it (8-bit, or 16-bit from `mono16`); `prior` the last
/// `/initialpose` received since the previous call, given to exactly one call. `None` means
/// no fix for this frame (nothing is published for it). The trait is object safe, so a
/// `Box<dyn Localize>` or `&mut dyn Localize` works wherever a localizer is expected.
pub trait Localize {
    /// The fix for one frame, or `None`.
    fn locate(&mut self, stamp_ns: i64, image: GreyImage, prior: Option<Prior>) -> Option<Fix>;
}

impl<L: Localize + ?Sized> Localize for &mut L {
    fn locate(&mut self, stamp_ns: i64, image: GreyImage, prior: Option<Prior>) -> Option<Fix> {
        (**self).locate(stamp_ns, image, prior)
    }
}

impl<L: Localize + ?Sized> Localize for Box<L> {
    fn locate(&mut self, stamp_ns: i64, image: GreyImage, prior: Option<Prior>) -> Option<Fix> {
        (**self).locate(stamp_ns, image, prior)
    }
}
