#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

pub mod bench;
pub mod generate;
pub mod model;
pub mod stats;

pub use generate::{Query, QueryModel, ScaleError, map_file};
pub use stats::{Stats, TruthFrame, calibrate};
