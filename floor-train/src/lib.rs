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
mod options;
mod run;

pub use error::TrainError;
pub use options::{EdgeKind, LossKind, SiftMode, TrainOptions, default_cache_dir};
pub use run::{EpochLog, Summary, run, validate};
