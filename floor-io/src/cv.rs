//! The OpenCV backend (feature `opencv`): OpenCV's SIFT with our output types, its robust
//! 2-D estimators on plain point pairs, and camera capture through `VideoCapture`.
//!
//! OpenCV is the yardstick the pure-Rust stages are compared with, and a capture layer for
//! cameras that have no other driver. Nothing in the inference path needs it.
//!
//! Everything here takes a process-wide OpenCV; call [`single_thread`] first when timing
//! against one-core code. One module per OpenCV stage: `cv/sift.rs` (detection and
//! description, [`OpenCvSift`]), `cv/matching.rs` ([`ratio_match`]), `cv/fit.rs` (robust
//! estimators, [`estimate_affine_partial_2d`], [`find_homography`]), `cv/video.rs`
//! ([`VideoSource`]).

use ::opencv::boxed_ref::BoxedRef;
use ::opencv::core::{self as cvcore, Mat};
use image::GrayImage;

use crate::DataError;

mod fit;
mod matching;
mod sift;
mod video;

pub use fit::{CvFit, CvRansac, estimate_affine_partial_2d, find_homography};
pub use matching::{CvMatch, ratio_match};
pub use sift::{OpenCvSift, OpenCvSiftConfig};
pub use video::VideoSource;

/// Maps an OpenCV error to [`DataError::OpenCv`] naming `operation`.
pub(crate) fn cv_err(operation: impl Into<String>) -> impl FnOnce(::opencv::Error) -> DataError {
    let operation = operation.into();
    move |e| DataError::OpenCv {
        operation,
        message: e.message,
    }
}

/// Makes OpenCV run every later call on the calling thread only (for one-core comparisons).
///
/// # Errors
/// [`DataError::OpenCv`] if OpenCV refuses.
pub fn single_thread() -> Result<(), DataError> {
    cvcore::set_num_threads(1).map_err(cv_err("setNumThreads(1)"))
}

/// The OpenCV version the backend was built against, e.g. `"4.6.0"`.
pub fn version() -> String {
    format!(
        "{}.{}.{}",
        cvcore::CV_VERSION_MAJOR,
        cvcore::CV_VERSION_MINOR,
        cvcore::CV_VERSION_REVISION
    )
}

/// `image` as an OpenCV matrix borrowing its pixels (8-bit, one channel).
pub(crate) fn grey_mat(image: &GrayImage) -> Result<BoxedRef<'_, Mat>, DataError> {
    let (w, h) = image.dimensions();
    if w == 0 || h == 0 {
        return Err(DataError::invalid("image is empty"));
    }
    let rows = i32::try_from(h).map_err(|_| DataError::invalid("image too tall for OpenCV"))?;
    Mat::new_rows_cols_with_data(rows, w as i32, image.as_raw()).map_err(cv_err("Mat from image"))
}
