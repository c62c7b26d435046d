#![cfg_attr(not(test), no_std)]
#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
#![warn(
    clippy::std_instead_of_core,
    clippy::alloc_instead_of_core,
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic
)]
#![cfg_attr(
    test,
    allow(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::std_instead_of_core,
        clippy::needless_range_loop
    )
)]

pub mod auto;
pub mod candidate;
pub mod dbscan;
mod error;
pub mod estimator;
pub mod fusion;
pub mod homography;
pub mod matching;
pub mod pose;
pub mod ransac;
pub mod rotation;
pub mod transform;

pub use auto::{AutoConfig, ModelKind, fit_auto};
pub use candidate::{
    Candidate, FeaturesRef, candidate, correspondences, correspondences_into, fit_neighbour,
    fit_neighbour_auto,
};
pub use dbscan::{Clustering, dbscan};
pub use error::{ErrorKind, Parameter, PoseError};
pub use estimator::{Estimator, RigidEstimator, SimilarityEstimator};
pub use fusion::{Estimate, FusionConfig, PositionMode, fuse};
pub use homography::HomographyEstimator;
pub use matching::{
    Guide, Match, MatchConfig, match_descriptors, match_descriptors_into, match_guided_into,
};
pub use pose::{Camera, Pose2, wrap_angle};
pub use ransac::{Fit, RansacConfig, inlier_mask, ransac};
pub use rotation::{angle_distance, circular_median};
pub use transform::{Correspondence, Homography, Rigid, Similarity, Transform2};
