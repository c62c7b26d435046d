#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

pub mod atomic;
#[cfg(feature = "opencv")]
pub mod calib;
#[cfg(feature = "opencv")]
pub mod cv;
pub mod dataset;
mod error;
pub mod flags;
pub mod image;
pub mod import;
mod pose;
pub mod source;
pub mod space;
pub mod synth;
pub mod tum;

pub use atomic::{StagedDir, write_atomic, write_bytes_atomic};
pub use dataset::{Dataset, DatasetMeta, DatasetWriter, FinishedDataset, FrameRecord};
pub use error::DataError;
pub use pose::{Camera, Pose2, wrap_angle};
pub use source::{DatasetSource, FolderSource, Frame, FrameSource, list_images};

/// Re-exported so callers need not depend on `image` for the frame type.
pub use ::image::GrayImage;
