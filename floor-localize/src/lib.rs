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

// The pipeline, in the order a frame goes through it (see the README's module map).
mod arena;
mod error;
mod landmark;
mod localizer;
mod pose;
mod retrieval;
mod scratch;
mod vocabulary;

pub use error::LocalizeError;
pub use floor_graph::names::ParseNameError;
pub use landmark::{
    Consensus, Frame, LandmarkConfig, LandmarkLocalizer, LandmarkScratch, MAX_CORRESPONDENCES,
    MAX_FRAME_KEYPOINTS, MAX_VIEW, for_each_in_view,
};
pub use localizer::{BaselineLocalizer, Localizer};
pub use pose::MAX_NODES;
pub use retrieval::Retrieval;
pub use retrieval::baseline::BaselineScan;
pub use retrieval::embedding::{EmbeddingKnn, EncoderBuffers};
pub use retrieval::nearest::Nearest;
pub use retrieval::voting::VotingBuffers;
pub use scratch::{Scratch, ScratchInner, ScratchView, Slot};
pub use vocabulary::config::{
    Config, EstimatorKind, FeatureVoting, MAX_NEIGHBOURS, MAX_VOTES_PER_NODE, PositionKind,
    RetrievalKind, Strategy,
};
pub use vocabulary::fix::{Fix, Status, base_pose};
pub use vocabulary::prior::{Prediction, Prior};
