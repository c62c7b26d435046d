//! Per-frame features in the camera's floor frame.

use floor_features::{ImageView, Sift, SiftConfig};
use floor_graph::{Camera, Descriptor, Keypoint};
use floor_io::GrayImage;

/// The most keypoints a survey frame keeps (the matching capacity).
pub const MAX_KEYPOINTS: usize = 1024;

/// One frame's keypoints as floor offsets from the nadir in pixels with `+y` up (for the
/// ideal camera `[u - c_u, -(v - c_v)]`; metres are these times the scale), and their
/// descriptors.
#[derive(Clone, Debug, Default)]
pub struct FrameFeatures {
    /// Keypoint positions, pixels, `+y` up, origin at the image centre.
    pub points: Vec<[f64; 2]>,
    /// SIFT descriptors, one per point.
    pub descriptors: Vec<Descriptor>,
}

impl FrameFeatures {
    /// The keypoints of `keypoints` (pixel `(u, v)`, `v` down) in the camera's floor frame,
    /// through the camera model (lens and tilt taken out); a keypoint the lens model cannot
    /// invert is dropped with its descriptor.
    pub fn from_keypoints(
        camera: &Camera,
        keypoints: &[Keypoint],
        descriptors: Vec<Descriptor>,
    ) -> Self {
        let s = camera.metres_per_pixel;
        let (points, descriptors) = keypoints
            .iter()
            .zip(descriptors)
            .filter_map(|(k, d)| {
                let p = camera.pixel_to_floor([f64::from(k.x), f64::from(k.y)])?;
                Some(([p[0] / s, p[1] / s], d))
            })
            .unzip();
        Self {
            points,
            descriptors,
        }
    }

    /// Number of keypoints.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// The SIFT detector a survey uses: the upsampled (accurate) mode, `max_keypoints` strongest.
///
/// # Errors
/// floor-features refuses the configuration.
pub fn detector(max_keypoints: usize) -> Result<Sift, floor_features::SiftError> {
    Sift::new(SiftConfig::default().with_max_features(max_keypoints))
}

/// Runs SIFT on one grey frame.
///
/// # Errors
/// floor-features refuses the image (too small, too large).
pub fn extract(
    sift: &mut Sift,
    camera: &Camera,
    image: &GrayImage,
) -> Result<FrameFeatures, floor_features::SiftError> {
    let (w, h) = image.dimensions();
    let view = ImageView::packed(image.as_raw().as_slice(), w, h)?;
    let (mut keypoints, mut descriptors) = (Vec::new(), Vec::new());
    sift.detect_and_compute(view, &mut keypoints, &mut descriptors)?;
    Ok(FrameFeatures::from_keypoints(
        camera,
        &keypoints,
        descriptors,
    ))
}
