//! The one error type of this crate.

use core::fmt;

/// Why an image or a configuration was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum SiftError {
    /// The image has a zero width or height.
    EmptyImage,
    /// The row stride is smaller than the width.
    BadStride {
        /// Image width, pixels.
        width: u32,
        /// Row stride given, pixels.
        stride: usize,
    },
    /// The pixel buffer is shorter than `stride * (height - 1) + width`.
    BufferTooShort {
        /// Pixels needed.
        needed: usize,
        /// Pixels given.
        given: usize,
    },
    /// A side is shorter than [`MIN_SIDE`](crate::MIN_SIDE).
    TooSmall {
        /// Image width, pixels.
        width: u32,
        /// Image height, pixels.
        height: u32,
    },
    /// A side is longer than [`MAX_SIDE`](crate::MAX_SIDE) or the image has more than
    /// [`MAX_PIXELS`](crate::MAX_PIXELS) pixels.
    TooLarge {
        /// Image width, pixels.
        width: u32,
        /// Image height, pixels.
        height: u32,
    },
    /// An `f32` pixel is NaN or infinite.
    NonFinitePixel {
        /// Column of the first such pixel.
        x: u32,
        /// Row of the first such pixel.
        y: u32,
    },
    /// A configuration value is out of its documented range.
    BadConfig {
        /// Name of the [`SiftConfig`](crate::SiftConfig) field.
        field: &'static str,
    },
}

impl fmt::Display for SiftError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::EmptyImage => f.write_str("the image has a zero width or height"),
            Self::BadStride { width, stride } => {
                write!(f, "row stride {stride} is smaller than the width {width}")
            }
            Self::BufferTooShort { needed, given } => {
                write!(f, "pixel buffer holds {given} pixels, {needed} needed")
            }
            Self::TooSmall { width, height } => write!(
                f,
                "image {width}x{height} is too small: each side must be at least {}",
                crate::MIN_SIDE
            ),
            Self::TooLarge { width, height } => write!(
                f,
                "image {width}x{height} is too large: at most {} per side and {} pixels",
                crate::MAX_SIDE,
                crate::MAX_PIXELS
            ),
            Self::NonFinitePixel { x, y } => write!(f, "pixel ({x}, {y}) is NaN or infinite"),
            Self::BadConfig { field } => write!(f, "configuration field `{field}` is out of range"),
        }
    }
}

impl core::error::Error for SiftError {}
