#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

pub mod adam;
pub mod data;
mod error;
pub mod eval;
pub mod features;
pub mod graph;
pub mod loss;
pub mod model;
mod train;

pub use error::Error;
pub use train::{
    ActivationKind, EdgeKind, EpochLog, LossKind, OutputKind, PoolingKind, SiftMode, Summary,
    TrainArgs, default_cache_dir, run, validate,
};
