//! The one error type of this crate.

use core::fmt;

/// Which argument or configuration field was out of range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Parameter {
    /// `MatchConfig::ratio`: must be in `(0, 1]`.
    Ratio,
    /// `RansacConfig::threshold_px`: must be finite and positive.
    Threshold,
    /// `RansacConfig::confidence`: must be in `(0, 1)`.
    Confidence,
    /// `RansacConfig::max_iterations`: must be at least 1.
    MaxIterations,
    /// A scale range: both ends finite, `0 < min <= max`.
    ScaleRange,
    /// `Camera::metres_per_pixel`: must be finite and positive.
    MetresPerPixel,
    /// `Camera` width or height: must be at least 1.
    ImageSize,
    /// A pose with a non-finite field.
    Pose,
    /// DBSCAN's `eps`: must be finite and non-negative.
    Eps,
    /// DBSCAN's `min_points`: must be at least 1.
    MinPoints,
    /// `AutoConfig`'s spread and perspective limits: finite and non-negative.
    AutoLimits,
    /// A camera's lens or mount (see floor-graph's `CameraError`).
    Camera,
    /// A matching `Guide`: finite coefficients and a finite, positive radius.
    Guide,
}

impl fmt::Display for Parameter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Ratio => "ratio (must be in (0, 1])",
            Self::Threshold => "inlier threshold (must be finite and positive, pixels)",
            Self::Confidence => "confidence (must be in (0, 1))",
            Self::MaxIterations => "maximum iteration count (must be at least 1)",
            Self::ScaleRange => "scale range (finite, 0 < min <= max)",
            Self::MetresPerPixel => "metres per pixel (must be finite and positive)",
            Self::ImageSize => "image size (width and height at least 1)",
            Self::Pose => "pose (every field must be finite)",
            Self::Eps => "eps (must be finite and non-negative, metres)",
            Self::MinPoints => "min_points (must be at least 1)",
            Self::Camera => "camera lens or mount (floor-graph's Camera::validate refuses it)",
            Self::Guide => "matching guide (finite coefficients, a finite radius > 0 px)",
            Self::AutoLimits => {
                "automatic estimator limits (spread and perspective finite and non-negative)"
            }
        })
    }
}

/// Whether an error means "bad input" or "the solver could not decide".
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The caller passed something unusable: fix the call.
    InvalidInput,
    /// The input was valid but gives no trustworthy answer: report the frame as `failed`.
    Failed,
}

/// Why a matching, fitting or fusion call gave no result.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum PoseError {
    /// A configuration value or argument is out of range.
    BadParameter(Parameter),
    /// An input value is NaN or infinite.
    NonFinite {
        /// Index of the offending element in the input slice.
        index: usize,
    },
    /// Two slices that must have equal length do not.
    LengthMismatch {
        /// Length of the first slice (keypoints).
        left: usize,
        /// Length of the second slice (descriptors).
        right: usize,
    },
    /// More input elements than the fixed capacity holds.
    CapacityExceeded {
        /// Number of elements given.
        found: usize,
        /// The capacity (a const generic of the call).
        capacity: usize,
    },
    /// A match refers to a keypoint that does not exist.
    IndexOutOfRange {
        /// Index of the offending match.
        index: usize,
    },
    /// Fewer correspondences than the model needs (or than the minimum inlier count).
    TooFewCorrespondences {
        /// Number given.
        found: usize,
        /// Number required.
        required: usize,
    },
    /// No sample gave a usable model (coincident or collinear points, reflections).
    Degenerate,
    /// The best model has fewer inliers than required.
    NoConsensus {
        /// Inliers of the best model.
        inliers: usize,
        /// The minimum inlier count.
        required: usize,
    },
    /// Fusion was given no candidate.
    NoCandidates,
    /// DBSCAN found no cluster (every candidate is noise).
    NoCluster,
}

impl PoseError {
    /// Whether this is bad input or a legitimate `failed` outcome.
    pub const fn kind(&self) -> ErrorKind {
        match self {
            Self::BadParameter(_)
            | Self::NonFinite { .. }
            | Self::LengthMismatch { .. }
            | Self::CapacityExceeded { .. }
            | Self::IndexOutOfRange { .. } => ErrorKind::InvalidInput,
            Self::TooFewCorrespondences { .. }
            | Self::Degenerate
            | Self::NoConsensus { .. }
            | Self::NoCandidates
            | Self::NoCluster => ErrorKind::Failed,
        }
    }
}

impl fmt::Display for PoseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::BadParameter(p) => write!(f, "parameter out of range: {p}"),
            Self::NonFinite { index } => write!(f, "input element {index} is not finite"),
            Self::LengthMismatch { left, right } => {
                write!(
                    f,
                    "{left} keypoints but {right} descriptors: lengths must be equal"
                )
            }
            Self::CapacityExceeded { found, capacity } => {
                write!(f, "{found} elements, the capacity is {capacity}")
            }
            Self::IndexOutOfRange { index } => {
                write!(f, "match {index} refers to a keypoint that does not exist")
            }
            Self::TooFewCorrespondences { found, required } => {
                write!(f, "{found} correspondences, at least {required} needed")
            }
            Self::Degenerate => f.write_str(
                "no sample gave a usable model (coincident, collinear or mirrored points)",
            ),
            Self::NoConsensus { inliers, required } => {
                write!(
                    f,
                    "best model has {inliers} inliers, at least {required} needed"
                )
            }
            Self::NoCandidates => f.write_str("no pose candidate to fuse"),
            Self::NoCluster => f.write_str("no cluster of position candidates (all noise)"),
        }
    }
}

impl core::error::Error for PoseError {}
