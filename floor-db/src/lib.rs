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
mod builder;
mod cells;
mod error;
mod format;
mod index;
mod info;
mod ivf;
mod pca;
#[cfg(feature = "alloc")]
mod train;
mod vote;

#[cfg(feature = "alloc")]
pub use builder::{CompressOptions, MapBuilder, MapImage, REPEAT_DISTANCE, Selection, VoteOptions};
pub use cells::Cells;
pub use error::MapError;
pub use format::{FORMAT, ImageKeypoints, Map, Quantization, VERSION_MINOR, tag};
pub use index::{Hit, MAX_K, search_exact};
pub use ivf::{InvertedFile, MAX_PROBES, RERANK};
pub use pca::{MAX_PCA_DIMS, Pca, Projector};
pub use vote::{MAX_VOTE_NEIGHBOURS, VoteHit, VoteIndex};
