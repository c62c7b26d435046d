#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
#![warn(
    clippy::std_instead_of_core,
    clippy::alloc_instead_of_core,
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic
)]
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

#[cfg(any(feature = "alloc", test))]
extern crate alloc;

mod config;
mod encoder;
mod error;
mod format;
mod layer;
mod pool;
mod writer;

pub use config::{
    Activation, EMBEDDING_CAPACITY, MAX_LAYERS, MAX_WIDTH, ModelConfig, Output, Pooling,
};
pub use encoder::{Embedding, Scratch, embed, embed_rows};
pub use error::{ContainerError, EmbedError, FormatError, Tag, tag};
pub use format::{
    Layer, MAGIC, MAX_SECTIONS, Tensor, VERSION_MAJOR, VERSION_MINOR, Weights, identity,
};
pub use writer::{WeightsRepr, init_glorot};
