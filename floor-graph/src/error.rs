//! The one error type of this crate.

use core::fmt;

/// Why a graph or an adjacency operation was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum GraphError {
    /// The keypoint and descriptor slices differ in length.
    LengthMismatch {
        /// Number of keypoints given.
        keypoints: usize,
        /// Number of descriptors given.
        descriptors: usize,
    },
    /// Fewer keypoints than a graph needs.
    TooFewNodes {
        /// Number of keypoints given.
        found: usize,
        /// The minimum, [`MIN_NODES`](crate::MIN_NODES).
        required: usize,
    },
    /// More keypoints than a `u32` can index.
    TooManyKeypoints {
        /// Number of keypoints given.
        found: usize,
    },
    /// A keypoint field is NaN or infinite.
    NonFinite {
        /// Index of the keypoint in the input slice.
        index: usize,
    },
    /// A keypoint lies outside the image.
    OutOfImage {
        /// Index of the keypoint in the input slice.
        index: usize,
    },
    /// The image has a zero side.
    EmptyImage,
    /// The edge-weight parameters are not usable (non-positive or non-finite `sigma`, `k = 0`).
    BadEdgeWeight,
    /// A graph capacity below [`MIN_NODES`](crate::MIN_NODES) or above its storage.
    BadCapacity {
        /// The capacity asked for.
        capacity: usize,
        /// The storage's capacity `N`.
        storage: usize,
    },
    /// A feature matrix or output buffer is too small for the graph, or its stride is smaller
    /// than its column count.
    BadMatrix {
        /// Elements needed.
        needed: usize,
        /// Elements given.
        given: usize,
    },
}

impl fmt::Display for GraphError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::LengthMismatch { keypoints, descriptors } => write!(
                f,
                "{keypoints} keypoints but {descriptors} descriptors: the slices must have equal length"
            ),
            Self::TooFewNodes { found, required } => {
                write!(f, "{found} keypoints, a graph needs at least {required}")
            }
            Self::TooManyKeypoints { found } => {
                write!(f, "{found} keypoints, more than a u32 can index")
            }
            Self::NonFinite { index } => write!(f, "keypoint {index} has a non-finite field"),
            Self::OutOfImage { index } => write!(f, "keypoint {index} lies outside the image"),
            Self::EmptyImage => f.write_str("the image has a zero width or height"),
            Self::BadEdgeWeight => f.write_str(
                "edge-weight parameters out of range (sigma must be finite and positive, k at least 1)",
            ),
            Self::BadCapacity { capacity, storage } => write!(
                f,
                "graph capacity {capacity} not in {}..={storage} (the storage holds {storage} nodes)",
                crate::MIN_NODES
            ),
            Self::BadMatrix { needed, given } => write!(
                f,
                "matrix buffer holds {given} elements, {needed} needed (or stride below column count)"
            ),
        }
    }
}

impl core::error::Error for GraphError {}
