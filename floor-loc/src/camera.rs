//! The query camera against the map's: [`check_camera`] refuses another camera,
//! [`rectify_in_place`] moves keypoints into the map's ideal camera.

use floor_db::Map;
use floor_graph::{Camera, Descriptor, Keypoint};

use crate::error::Error;

/// How far a query camera's scale may differ from the map's by default (relative): within
/// it, keypoints are rectified into the map's scale, so a recalibrated camera needs no new map;
/// beyond it, the camera is refused (it is another camera, or a wrong calibration).
pub const SCALE_TOLERANCE: f64 = 0.05;

/// Moves keypoints to where the ideal camera of scale `metres_per_pixel` would see them
/// (floor-graph's `Camera::rectify_to`), keeping their order; those that leave the image or
/// that the lens model cannot invert are dropped with their descriptors.
pub fn rectify_in_place(
    camera: &Camera,
    metres_per_pixel: f64,
    keypoints: &mut Vec<Keypoint>,
    descriptors: &mut Vec<Descriptor>,
) {
    let mut kept = 0;
    for i in 0..keypoints.len().min(descriptors.len()) {
        let k = keypoints[i];
        let Some(uv) = camera.rectify_to(metres_per_pixel, [f64::from(k.x), f64::from(k.y)]) else {
            continue;
        };
        if !camera.contains(uv) {
            continue;
        }
        keypoints[kept] = Keypoint {
            x: uv[0] as f32,
            y: uv[1] as f32,
            ..k
        };
        descriptors[kept] = descriptors[i];
        kept += 1;
    }
    keypoints.truncate(kept);
    descriptors.truncate(kept);
}

/// Refuses a query camera that is not the map's: another image size, or a scale that differs
/// by more than `tolerance` (relative).
///
/// # Errors
/// [`Error::Camera`] naming both cameras.
pub fn check_camera(map: &Map<'_>, camera: &Camera, tolerance: f64) -> Result<(), Error> {
    camera
        .validate()
        .map_err(|e| Error::Camera(format!("query camera: {e}")))?;
    let c = map.camera();
    let tolerance = tolerance.max(1e-9);
    let scale_ok =
        (c.metres_per_pixel - camera.metres_per_pixel).abs() <= tolerance * c.metres_per_pixel;
    if c.width != camera.width || c.height != camera.height || !scale_ok {
        return Err(Error::Camera(format!(
            "the map's camera is {}x{} px at {} m/px, the query camera {}x{} px at {} m/px \
             (the sizes must be equal, the scales within {:.1} %)",
            c.width,
            c.height,
            c.metres_per_pixel,
            camera.width,
            camera.height,
            camera.metres_per_pixel,
            100.0 * tolerance
        )));
    }
    Ok(())
}
