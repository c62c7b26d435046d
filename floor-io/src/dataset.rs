//! The dataset folder (docs/formats.md, "The dataset folder"): `dataset.toml`, `images.csv`,
//! `groundtruth.tum`, `images/`.
//!
//! Each file of the folder has its own module: `dataset/meta.rs` reads and writes
//! `dataset.toml`, `dataset/images.rs` the image list `images.csv`; `dataset/reader.rs` opens
//! a whole folder ([`Dataset`]) and `dataset/writer.rs` writes one ([`DatasetWriter`]). The
//! TUM pose files are [`crate::tum`].

use std::path::Path;

use crate::DataError;

mod images;
mod meta;
mod reader;
mod writer;

pub use images::{ImageRow, parse_images_csv, write_images_csv_lines};
pub use meta::{DatasetMeta, SCALE_TOLERANCE, meta_to_string, parse_meta, read_meta};
pub use reader::{Dataset, FrameRecord};
pub use writer::{DatasetWriter, FinishedDataset};

/// The `format` value of `dataset.toml` this crate reads and writes.
pub const FORMAT: &str = "floor-dataset/1";
/// Images and poses are joined when their timestamps differ by at most this, seconds.
pub const TIMESTAMP_TOLERANCE: f64 = 1e-6;
/// File names inside a dataset folder.
pub const META_FILE: &str = "dataset.toml";
/// The image list.
pub const IMAGES_FILE: &str = "images.csv";
/// The ground truth (`base_link` in `map`).
pub const GROUNDTRUTH_FILE: &str = "groundtruth.tum";
/// The folder the writer puts images in.
pub const IMAGES_DIR: &str = "images";

/// The entries a dataset folder may hold (the writer replaces such a folder whole).
pub const DATASET_ENTRIES: [&str; 5] = [
    META_FILE,
    IMAGES_FILE,
    GROUNDTRUTH_FILE,
    ODOMETRY_FILE,
    IMAGES_DIR,
];

/// Wheel odometry beside `images.csv` (optional; floor-survey reads it).
pub const ODOMETRY_FILE: &str = "odometry.tum";

/// Fails on the first pair of timestamps within [`TIMESTAMP_TOLERANCE`].
pub(crate) fn check_unique(
    path: &Path,
    items: impl Iterator<Item = (f64, usize)>,
) -> Result<(), DataError> {
    let mut v: Vec<(f64, usize)> = items.collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for w in v.windows(2) {
        if w[1].0 - w[0].0 <= TIMESTAMP_TOLERANCE {
            let (first, second) = if w[0].1 < w[1].1 {
                (w[0], w[1])
            } else {
                (w[1], w[0])
            };
            return Err(DataError::DuplicateTimestamp {
                path: path.into(),
                line: second.1,
                first_line: first.1,
                timestamp: second.0,
            });
        }
    }
    Ok(())
}
