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

mod error;
mod localizer;
mod retrieval;
mod stage;

pub use error::LocalizeError;
pub use localizer::{BaselineLocalizer, Localizer};
pub use retrieval::{
    BaselineScan, EmbeddingKnn, FeatureVoting, MAX_VOTES_PER_NODE, Nearest, Prior, Retrieval,
};
pub use stage::{
    Config, EstimatorKind, Fix, MAX_NEIGHBOURS, Prediction, Scratch, Status, Strategy, base_pose,
};
