//! OpenCV's brute-force matcher with Lowe's ratio test.

use ::opencv::core::{self as cvcore, DMatch, Mat, Vector};
use ::opencv::features2d::BFMatcher;
use ::opencv::prelude::*;
use floor_graph::{DESCRIPTOR_LEN, Descriptor};

use super::cv_err;
use crate::DataError;

/// One match of [`ratio_match`]: indices into the query and train descriptors, and the L2
/// distance between them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CvMatch {
    /// Index into the query descriptors.
    pub query: usize,
    /// Index into the train descriptors.
    pub train: usize,
    /// L2 distance of the two descriptors.
    pub distance: f32,
}

fn descriptor_floats(descriptors: &[Descriptor]) -> Vec<f32> {
    descriptors
        .iter()
        .flat_map(|d| d.0.iter().map(|&b| f32::from(b)))
        .collect()
}

/// OpenCV's brute-force matcher (`BFMatcher`, `NORM_L2`, no cross-check) with `knnMatch`,
/// k = 2, and Lowe's ratio test: a query descriptor is matched to its nearest train
/// descriptor when that is closer than `ratio` times the second nearest. Descriptors are
/// matched as `CV_32F`, as OpenCV's SIFT computes them (our bytes are its whole-number
/// values). Queries with fewer than two train neighbours (a train set of one) are skipped;
/// an empty side gives no matches.
///
/// # Errors
/// [`DataError::InvalidArgument`] for a `ratio` outside `(0, 1]` or more descriptors than
/// `i32` rows; [`DataError::OpenCv`] if OpenCV throws.
pub fn ratio_match(
    query: &[Descriptor],
    train: &[Descriptor],
    ratio: f32,
) -> Result<Vec<CvMatch>, DataError> {
    if !(ratio > 0.0 && ratio <= 1.0) {
        return Err(DataError::invalid(
            "the ratio test's ratio must be in (0, 1]",
        ));
    }
    if query.is_empty() || train.len() < 2 {
        return Ok(Vec::new());
    }
    let rows = |n: usize| i32::try_from(n).map_err(|_| DataError::invalid("too many descriptors"));
    let (q, t) = (descriptor_floats(query), descriptor_floats(train));
    let cols = DESCRIPTOR_LEN as i32;
    let qm = Mat::new_rows_cols_with_data(rows(query.len())?, cols, &q)
        .map_err(cv_err("Mat from descriptors"))?;
    let tm = Mat::new_rows_cols_with_data(rows(train.len())?, cols, &t)
        .map_err(cv_err("Mat from descriptors"))?;
    let matcher = BFMatcher::create(cvcore::NORM_L2, false).map_err(cv_err("BFMatcher::create"))?;
    let mut knn: Vector<Vector<DMatch>> = Vector::new();
    matcher
        .knn_train_match(&qm, &tm, &mut knn, 2, &cvcore::no_array(), false)
        .map_err(cv_err("BFMatcher::knnMatch"))?;
    let mut out = Vec::new();
    for pair in &knn {
        let (Ok(best), Ok(second)) = (pair.get(0), pair.get(1)) else {
            continue;
        };
        if best.distance < ratio * second.distance {
            let (Ok(query), Ok(train)) = (
                usize::try_from(best.query_idx),
                usize::try_from(best.train_idx),
            ) else {
                continue;
            };
            out.push(CvMatch {
                query,
                train,
                distance: best.distance,
            });
        }
    }
    Ok(out)
}
