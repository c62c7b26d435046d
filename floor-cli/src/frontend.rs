//! The feature front end: SIFT keypoints of an image, rectified through the camera's lens,
//! and the graph of the strongest of them.

use clap::Args;
use floor_features::{ImageView, Sift, SiftConfig};
use floor_graph::{Camera, Descriptor, Graph, ImageSize, Keypoint};
use floor_io::GrayImage;
use floor_loc::Frame;

use crate::CliError;
use crate::weights::MAX_NODES;

/// Options of the feature front end.
#[derive(Clone, Copy, Debug, Args)]
pub struct FeatureArgs {
    /// SIFT without the initial 2x upsampling (faster; the camera-rate mode).
    #[arg(long)]
    pub fast: bool,
}

impl FeatureArgs {
    /// The detector, keeping the `nodes` strongest keypoints.
    ///
    /// # Errors
    /// floor-features refuses the configuration.
    pub fn sift(&self, nodes: usize) -> Result<Sift, CliError> {
        let config = if self.fast {
            SiftConfig::fast()
        } else {
            SiftConfig::default()
        };
        Ok(Sift::new(config.with_max_features(nodes))?)
    }
}

/// Keypoints and descriptors of one image, index for index (floor-features' type).
pub use floor_features::Features;

/// Runs SIFT on a grey image.
///
/// # Errors
/// floor-features refuses the image (too small, too large).
pub fn features(
    sift: &mut Sift,
    image: &GrayImage,
    camera: Option<&Camera>,
) -> Result<Features, CliError> {
    features_at(sift, image, camera, camera.map(|c| c.metres_per_pixel))
}

/// As [`features`], rectified into the ideal camera of scale `metres_per_pixel` (a map's):
/// a query camera whose scale differs from the map's by a few per cent still matches it.
///
/// # Errors
/// As [`features`].
pub fn features_at(
    sift: &mut Sift,
    image: &GrayImage,
    camera: Option<&Camera>,
    metres_per_pixel: Option<f64>,
) -> Result<Features, CliError> {
    let (w, h) = image.dimensions();
    let view = ImageView::packed(image.as_raw().as_slice(), w, h)?;
    let (mut keypoints, mut descriptors) = (Vec::new(), Vec::new());
    sift.detect_and_compute(view, &mut keypoints, &mut descriptors)?;
    let target = metres_per_pixel.zip(camera);
    match target.filter(|(s, c)| c.optics.is_some() || *s != c.metres_per_pixel) {
        None => Ok(Features {
            keypoints,
            descriptors,
        }),
        Some((s, camera)) => Ok(rectify(camera, s, &keypoints, &descriptors)),
    }
}

/// Keypoints moved to where the ideal camera of scale `metres_per_pixel` would see them
/// (floor-loc's `rectify_in_place`), strongest first as before; those that leave the image or
/// that the lens model cannot invert are dropped with their descriptors.
pub fn rectify(
    camera: &Camera,
    metres_per_pixel: f64,
    keypoints: &[Keypoint],
    descriptors: &[Descriptor],
) -> Features {
    let (mut k, mut d) = (keypoints.to_vec(), descriptors.to_vec());
    floor_loc::rectify_in_place(camera, metres_per_pixel, &mut k, &mut d);
    Features {
        keypoints: k,
        descriptors: d,
    }
}

/// The graph of the `nodes` strongest keypoints (`nodes` at most [`MAX_NODES`], the
/// storage's capacity).
///
/// # Errors
/// Fewer than 3 usable keypoints, keypoints off the image, or `nodes` out of range.
pub fn graph(
    nodes: usize,
    size: (u32, u32),
    features: &Features,
) -> Result<Box<Graph<MAX_NODES>>, CliError> {
    let mut graph = Box::new(Graph::new());
    graph.rebuild_with_capacity(
        nodes,
        ImageSize::new(size.0, size.1),
        &features.keypoints,
        &features.descriptors,
    )?;
    Ok(graph)
}

/// An 8-bit grey image as a frame.
///
/// # Errors
/// Never for an image the `image` crate made; kept fallible so no path can panic.
pub fn grey_frame(image: &GrayImage) -> Result<Frame<'_>, CliError> {
    let (w, h) = image.dimensions();
    Ok(Frame::grey8(image.as_raw(), w, h)?)
}
