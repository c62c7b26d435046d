#![doc = include_str!("../README.md")]
#![cfg_attr(not(test), no_std)]
#![deny(unsafe_code)]
#![warn(
    clippy::std_instead_of_core,
    clippy::alloc_instead_of_core,
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic
)]
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

extern crate alloc;

mod blur;
mod config;
mod descriptor;
mod detector;
mod error;
mod extrema;
mod fastmath;
mod image;
mod orientation;
mod prefetch;
mod scale_space;

pub use config::SiftConfig;
pub use detector::Sift;
pub use error::SiftError;
pub use floor_graph::{DESCRIPTOR_LEN, Descriptor, Keypoint};
pub use image::{ImageView, Pixel};

/// Shortest accepted image side, pixels.
pub const MIN_SIDE: u32 = 16;
/// Longest accepted image side, pixels.
pub const MAX_SIDE: u32 = 8192;
/// Most pixels accepted in one image, 2048 x 2048. The detector's buffers take about
/// 148 bytes per input pixel with upsampling (0.62 GB at this limit) and 36 without.
pub const MAX_PIXELS: usize = 2048 * 2048;

/// Keypoints and their descriptors, index for index.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Features {
    /// Keypoints, strongest first.
    pub keypoints: alloc::vec::Vec<Keypoint>,
    /// `descriptors[i]` describes `keypoints[i]`.
    pub descriptors: alloc::vec::Vec<Descriptor>,
}

/// One-shot detection with a fresh [`Sift`]; reuse a [`Sift`] to avoid reallocating.
///
/// # Errors
///
/// As [`Sift::new`] and [`Sift::detect_and_compute`].
pub fn detect_and_compute<P: Pixel>(
    image: ImageView<'_, P>,
    config: SiftConfig,
) -> Result<Features, SiftError> {
    let mut sift = Sift::new(config)?;
    let mut out = Features::default();
    sift.detect_and_compute(image, &mut out.keypoints, &mut out.descriptors)?;
    Ok(out)
}
