//! Global relocalization against the landmarks: each frame keypoint's nearest landmark codes
//! are correspondences, and each correspondence alone proposes a whole camera pose (the
//! landmark's position and orientation against the keypoint's pixel and angle). The pose most
//! correspondences agree with wins and is refined by least squares over them.

use core::f64::consts::TAU;

use floor_db::Landmarks;
use floor_graph::Keypoint;
use floor_pose::{Camera, Pose2};

use super::LandmarkConfig;

/// One frame keypoint against one landmark, and the camera pose they imply.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Correspondence {
    /// The keypoint's offset from the image centre on the floor, camera frame, metres.
    pub(crate) offset: [f64; 2],
    /// The landmark's floor position.
    pub(crate) target: [f64; 2],
    /// The implied camera position and yaw.
    pub(crate) position: [f64; 2],
    pub(crate) yaw: f64,
    /// The frame keypoint.
    pub(crate) query: u16,
}

/// The keypoint's offset from the image centre in the camera's floor frame, metres.
pub(crate) fn offset(camera: &Camera, k: &Keypoint) -> [f64; 2] {
    let s = camera.metres_per_pixel;
    let (cu, cv) = (
        f64::from(camera.width - 1) / 2.0,
        f64::from(camera.height - 1) / 2.0,
    );
    [s * (f64::from(k.x) - cu), -s * (f64::from(k.y) - cv)]
}

/// The shortest angle between two directions, radians in `[0, pi]`.
pub(crate) fn angle_between(a: f64, b: f64) -> f64 {
    let d = libm::fmod(libm::fabs(a - b), TAU);
    if d > TAU / 2.0 { TAU - d } else { d }
}

/// Fills `out` with the correspondences of `keypoints` (the frame's from index `first` on,
/// strongest first) to their nearest landmark codes; returns how many.
pub(crate) fn correspond(
    landmarks: &Landmarks<'_>,
    camera: &Camera,
    (first, keypoints): (usize, &[Keypoint]),
    codes: &[[u8; floor_db::MAX_PCA_DIMS]],
    config: &LandmarkConfig,
    out: &mut [Correspondence],
) -> usize {
    let dims = landmarks.dims();
    let mut count = 0;
    for (q, (k, code)) in (first..).zip(keypoints.iter().zip(codes)) {
        let hits = landmarks
            .tree()
            .nearest(&code[..dims], config.neighbours, config.leaves);
        let offset = offset(camera, k);
        for hit in &hits {
            let Some(l) = landmarks.get(hit.entry as usize) else {
                continue;
            };
            // Sizes of zero are unknown and not compared.
            let ratio = k.size / l.size;
            let known = k.size > 0.0 && l.size > 0.0;
            if known && !(ratio <= config.size_ratio && ratio * config.size_ratio >= 1.0) {
                continue;
            }
            let Some(slot) = out.get_mut(count) else {
                return count;
            };
            let yaw = l.orientation + f64::from(k.angle);
            let (sin, cos) = (libm::sin(yaw), libm::cos(yaw));
            *slot = Correspondence {
                offset,
                target: l.position,
                position: [
                    l.position[0] - (cos * offset[0] - sin * offset[1]),
                    l.position[1] - (sin * offset[0] + cos * offset[1]),
                ],
                yaw,
                query: q as u16,
            };
            count += 1;
        }
    }
    count
}

/// Whether `c` agrees with the camera at `position`, `yaw` (`sin`, `cos` of it): its
/// keypoint lands within `config.consensus_m` of its landmark and its own yaw is within
/// `config.consensus_angle`.
#[inline]
pub(crate) fn agrees_with(
    c: &Correspondence,
    position: [f64; 2],
    sin: f64,
    cos: f64,
    yaw: f64,
    config: &LandmarkConfig,
) -> bool {
    let x = position[0] + cos * c.offset[0] - sin * c.offset[1] - c.target[0];
    let y = position[1] + sin * c.offset[0] + cos * c.offset[1] - c.target[1];
    x * x + y * y <= config.consensus_m * config.consensus_m
        && angle_between(c.yaw, yaw) <= config.consensus_angle
}

/// Frame keypoints (each counted once) whose correspondences agree with the pose.
pub(crate) fn support(
    all: &[Correspondence],
    position: [f64; 2],
    yaw: f64,
    config: &LandmarkConfig,
) -> usize {
    let (sin, cos) = (libm::sin(yaw), libm::cos(yaw));
    let mut count = 0;
    let mut last = u32::MAX;
    // Correspondences come grouped by keypoint.
    for c in all {
        if u32::from(c.query) != last && agrees_with(c, position, sin, cos, yaw, config) {
            count += 1;
            last = u32::from(c.query);
        }
    }
    count
}

/// The camera pose most correspondences agree with, refined by least squares over those that
/// agree, and how many keypoints support it; `None` below `config.min_consensus`.
pub(crate) fn consensus(all: &[Correspondence], config: &LandmarkConfig) -> Option<(Pose2, usize)> {
    let mut best = (0usize, 0usize);
    for (i, h) in all.iter().enumerate() {
        let n = support(all, h.position, h.yaw, config);
        if n > best.0 {
            best = (n, i);
        }
    }
    if best.0 < config.min_consensus.max(2) {
        return None;
    }
    let h = all.get(best.1)?;
    let mut pose = refine(all, h.position, h.yaw, config)?;
    // Once more from the refined pose, which gathers the agreeing correspondences better.
    pose = refine(all, [pose.x, pose.y], pose.yaw, config).unwrap_or(pose);
    let n = support(all, [pose.x, pose.y], pose.yaw, config);
    (n >= config.min_consensus).then_some((pose, n))
}

/// The rigid motion (least squares, 2-D Procrustes) that carries the offsets of the
/// correspondences agreeing with `position`, `yaw` onto their landmarks.
pub(crate) fn refine(
    all: &[Correspondence],
    position: [f64; 2],
    yaw: f64,
    config: &LandmarkConfig,
) -> Option<Pose2> {
    let (sin, cos) = (libm::sin(yaw), libm::cos(yaw));
    let mut n = 0.0;
    let (mut src, mut dst) = ([0.0f64; 2], [0.0f64; 2]);
    let agreeing = || {
        all.iter()
            .filter(|c| agrees_with(c, position, sin, cos, yaw, config))
    };
    for c in agreeing() {
        n += 1.0;
        for a in 0..2 {
            src[a] += c.offset[a];
            dst[a] += c.target[a];
        }
    }
    if n < 2.0 {
        return None;
    }
    for a in 0..2 {
        src[a] /= n;
        dst[a] /= n;
    }
    let (mut dot, mut cross) = (0.0, 0.0);
    for c in agreeing() {
        let (sx, sy) = (c.offset[0] - src[0], c.offset[1] - src[1]);
        let (dx, dy) = (c.target[0] - dst[0], c.target[1] - dst[1]);
        dot += sx * dx + sy * dy;
        cross += sx * dy - sy * dx;
    }
    let yaw = libm::atan2(cross, dot);
    let (sin, cos) = (libm::sin(yaw), libm::cos(yaw));
    let x = dst[0] - (cos * src[0] - sin * src[1]);
    let y = dst[1] - (sin * src[0] + cos * src[1]);
    let pose = Pose2::new(x, y, yaw);
    pose.is_finite().then_some(pose)
}
