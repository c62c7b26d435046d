//! The localizer's results: one [`Fix`] per frame, its [`Status`], and the composition of a
//! camera pose with a camera mount.

use floor_pose::{ModelKind, Pose2};
use heapless::Vec as HVec;

use super::config::MAX_NEIGHBOURS;

/// Whether a fix is usable and, if not, why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// The pose is the fused estimate.
    Ok,
    /// No retrieved map image gave a verified fit (too few inlier matches to any of them): the
    /// frame shows a part of the floor the map does not hold, or too little of it. The pose is
    /// not set.
    NoVerifiedCandidate,
    /// Verified fits exist but disagree: no two candidate positions lie within the fusion
    /// radius of each other, so no place is supported twice. The pose is not set.
    Ambiguous,
}

impl Status {
    /// Whether the pose is set.
    pub const fn is_ok(self) -> bool {
        matches!(self, Self::Ok)
    }

    /// A short lower-case name: `ok`, `no verified candidate`, `ambiguous candidates`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::NoVerifiedCandidate => "no verified candidate",
            Self::Ambiguous => "ambiguous candidates",
        }
    }
}

impl core::fmt::Display for Status {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One frame's answer.
#[derive(Clone, Debug, PartialEq)]
pub struct Fix {
    /// `Ok`, or why the frame was not placed.
    pub status: Status,
    /// Pose of `base_link` in the map frame (the camera pose composed with the inverse of
    /// the camera mount); zero when failed.
    pub pose: Pose2,
    /// Pose of the camera (image centre, `+u` direction) in the map frame.
    pub camera_pose: Pose2,
    /// Covariance of `pose`, the `base_link` pose `(x, y, yaw)`, square metres and radians.
    pub covariance: [[f64; 3]; 3],
    /// Covariance of `camera_pose`.
    pub camera_covariance: [[f64; 3]; 3],
    /// Inliers summed over the neighbours that form the answer.
    pub inliers: usize,
    /// Neighbours whose candidates form the answer.
    pub used: usize,
    /// The transform fitted to most of the neighbours matched (ties: the richer one): with
    /// [`EstimatorKind::Auto`](crate::EstimatorKind::Auto), what the frame was judged to need.
    pub model: ModelKind,
    /// The retrieved map images, best first.
    pub neighbours: HVec<u32, MAX_NEIGHBOURS>,
}

impl Fix {
    /// Puts `pose` and `covariance` on another `base_link`: the camera pose composed with the
    /// inverse of `mount` (`T_base_camera`), the covariance carried through that composition
    /// to first order. The localizer uses the map's mount; a query from another robot (or
    /// another mounting) rebases on its own.
    pub fn rebase(&mut self, mount: &Pose2) {
        if self.status != Status::Ok {
            return;
        }
        let (pose, covariance) = base_pose(&self.camera_pose, &self.camera_covariance, mount);
        self.pose = pose;
        self.covariance = covariance;
    }

    /// A fix without a pose: `status` says why.
    pub(crate) fn failed(status: Status, neighbours: HVec<u32, MAX_NEIGHBOURS>) -> Self {
        let zero = Pose2::new(0.0, 0.0, 0.0);
        Self {
            status,
            pose: zero,
            camera_pose: zero,
            covariance: [[0.0; 3]; 3],
            camera_covariance: [[0.0; 3]; 3],
            inliers: 0,
            used: 0,
            model: ModelKind::Rigid,
            neighbours,
        }
    }
}

/// The `base_link` pose `camera * mount^-1` and its covariance `J C J^T`, with `J` the
/// Jacobian of that composition with respect to the camera pose: the base sits at the camera
/// position plus the rotated lever arm, so a yaw uncertainty moves it sideways.
pub fn base_pose(
    camera: &Pose2,
    covariance: &[[f64; 3]; 3],
    mount: &Pose2,
) -> (Pose2, [[f64; 3]; 3]) {
    let inverse = mount.inverse();
    let base = camera.compose(&inverse);
    let arm = Pose2::new(0.0, 0.0, camera.yaw).transform_point([inverse.x, inverse.y]);
    let j = [[1.0, 0.0, -arm[1]], [0.0, 1.0, arm[0]], [0.0, 0.0, 1.0]];
    let mut jc = [[0.0; 3]; 3];
    for (r, row) in jc.iter_mut().enumerate() {
        for (k, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|m| j[r][m] * covariance[m][k]).sum();
        }
    }
    let mut out = [[0.0; 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for (k, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|m| jc[r][m] * j[k][m]).sum();
        }
    }
    (base, out)
}
