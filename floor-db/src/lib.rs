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
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

#[cfg(feature = "alloc")]
extern crate alloc;

#[cfg(feature = "alloc")]
mod build;
mod error;
mod fmap;
mod limits;
mod map;
mod search;
mod section;

#[cfg(feature = "alloc")]
pub use build::{
    CompressOptions, DirectLandmarkMap, LandmarkOptions, MapBuilder, MapImage, REPEAT_DISTANCE,
    Selection, VoteOptions, write_landmark_map,
};
pub use error::MapError;
pub use fmap::{FORMAT, Quantization, VERSION_MINOR, tag};
pub use limits::{MAX_K, MAX_PROBES};
pub use map::Map;
pub use search::exact::{Hit, search_exact};
pub use search::ivf::RERANK;
pub use search::kd::{KdHit, MAX_NEIGHBOURS as MAX_KD_NEIGHBOURS};
pub use search::vote::{MAX_VOTE_NEIGHBOURS, VoteHit};
pub use section::cells::Cells;
pub use section::ivf::InvertedFile;
pub use section::kd::KdTree;
pub use section::keypoints::ImageKeypoints;
pub use section::landmarks::{Landmark, Landmarks};
pub use section::pca::{MAX_PCA_DIMS, Pca, Projector};
pub use section::vote::VoteIndex;
