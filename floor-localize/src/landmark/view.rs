//! The landmarks a camera at a pose would see, as the keypoints of a virtual map image taken
//! at that pose: the pose stage then matches and fits the frame against them as against a
//! stored image.

use core::f64::consts::TAU;

use floor_db::{Landmark, Landmarks};
use floor_graph::{Descriptor, Keypoint};
use floor_pose::{Camera, Pose2};

/// Fills `keypoints` and `descriptors` (codes padded with zeros) with the landmarks within
/// `margin_px` of the footprint of a camera at `pose`, in its pixels; returns how many. When
/// more would fit than the buffers hold, the landmarks seen by the most map images are kept
/// (all of those seen as often as the least kept one, while they fit).
pub(crate) fn gather(
    landmarks: &Landmarks<'_>,
    camera: &Camera,
    pose: &Pose2,
    margin_px: f64,
    keypoints: &mut [Keypoint],
    descriptors: &mut [Descriptor],
) -> usize {
    let capacity = keypoints.len().min(descriptors.len());
    // How many landmarks in view were seen at least `s` times, for each `s`.
    let mut by_seen = [0usize; 256];
    for_each_in_view(landmarks, camera, pose, margin_px, |_, _, l| {
        by_seen[usize::from(l.seen)] += 1;
    });
    let mut floor = 1u8;
    let mut total: usize = by_seen.iter().sum();
    while total > capacity && floor < u8::MAX {
        total -= by_seen[usize::from(floor)];
        floor += 1;
    }
    let dims = landmarks.dims();
    let mut n = 0;
    for_each_in_view(landmarks, camera, pose, margin_px, |i, [u, v], l| {
        if l.seen < floor || n >= capacity {
            return;
        }
        let Some(code) = landmarks.code(i) else {
            return;
        };
        let angle = pose.yaw - l.orientation;
        keypoints[n] = Keypoint {
            x: u as f32,
            y: v as f32,
            size: l.size,
            angle: (angle - TAU * libm::floor(angle / TAU)) as f32,
            response: f32::from(l.seen),
            octave: 0,
        };
        let mut d = Descriptor::ZERO;
        d.0[..dims].copy_from_slice(code);
        descriptors[n] = d;
        n += 1;
    });
    n
}

/// Calls `visit(index, pixel, landmark)` for every landmark within `margin_px` of the
/// footprint of a camera at `pose` (a negative margin keeps only those at least that far
/// inside the image), cell by cell.
pub fn for_each_in_view(
    landmarks: &Landmarks<'_>,
    camera: &Camera,
    pose: &Pose2,
    margin_px: f64,
    mut visit: impl FnMut(usize, [f64; 2], &Landmark),
) {
    let (w, h) = (f64::from(camera.width - 1), f64::from(camera.height - 1));
    let reach = (0.5 * libm::hypot(w, h) + margin_px) * camera.metres_per_pixel;
    let Some(([c0, c1], [r0, r1])) = landmarks.cover([pose.x, pose.y], reach) else {
        return;
    };
    for row in r0..=r1 {
        for column in c0..=c1 {
            for (i, l) in landmarks.in_cell(column, row) {
                let Some([u, v]) = camera.world_to_pixel(pose, l.position) else {
                    continue;
                };
                if u >= -margin_px && u <= w + margin_px && v >= -margin_px && v <= h + margin_px {
                    visit(i, [u, v], &l);
                }
            }
        }
    }
}
