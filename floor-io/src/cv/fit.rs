//! OpenCV's robust 2-D estimators (`estimateAffinePartial2D`, `findHomography`) on plain
//! point pairs.

use ::opencv::calib3d;
use ::opencv::core::{self as cvcore, Mat, Point2d, Vector};
use ::opencv::prelude::*;

use super::cv_err;
use crate::DataError;

/// A 2-D transform fitted by OpenCV, as a 3x3 matrix mapping `src` to `dst` (the last row is
/// `[0, 0, 1]` for `estimateAffinePartial2D`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CvFit {
    /// Row-major.
    pub matrix: [[f64; 3]; 3],
    /// Pairs OpenCV marked as inliers.
    pub inliers: usize,
}

impl CvFit {
    /// Applies the transform to a point.
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let m = &self.matrix;
        let x = m[0][0] * p[0] + m[0][1] * p[1] + m[0][2];
        let y = m[1][0] * p[0] + m[1][1] * p[1] + m[1][2];
        let z = m[2][0] * p[0] + m[2][1] * p[1] + m[2][2];
        [x / z, y / z]
    }
}

/// RANSAC settings for the OpenCV estimators, with OpenCV's defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CvRansac {
    /// Reprojection threshold, pixels. Default 3.
    pub threshold_px: f64,
    /// Maximum iterations. Default 2000.
    pub max_iterations: u32,
    /// Confidence. Default 0.99 for the affine fit (OpenCV's default), used for both.
    pub confidence: f64,
    /// Levenberg-Marquardt refinement iterations (affine fit only). Default 10.
    pub refine_iterations: u32,
}

impl Default for CvRansac {
    fn default() -> Self {
        Self {
            threshold_px: 3.0,
            max_iterations: 2000,
            confidence: 0.99,
            refine_iterations: 10,
        }
    }
}

fn points(p: &[[f64; 2]]) -> Vector<Point2d> {
    p.iter().map(|q| Point2d::new(q[0], q[1])).collect()
}

fn check_pairs(src: &[[f64; 2]], dst: &[[f64; 2]], minimum: usize) -> Result<(), DataError> {
    if src.len() != dst.len() {
        return Err(DataError::invalid(format!(
            "{} source points but {} destination points",
            src.len(),
            dst.len()
        )));
    }
    if src.iter().chain(dst).flatten().any(|v| !v.is_finite()) {
        return Err(DataError::invalid("points must be finite"));
    }
    if src.len() < minimum {
        return Err(DataError::invalid(format!(
            "{} pairs given, at least {minimum} needed",
            src.len()
        )));
    }
    Ok(())
}

fn fit_from(m: &Mat, mask: &Mat, rows: usize) -> Result<Option<CvFit>, DataError> {
    if m.empty() {
        return Ok(None);
    }
    if m.rows() as usize != rows || m.cols() != 3 || m.typ() != cvcore::CV_64F {
        return Err(DataError::OpenCv {
            operation: "robust fit".into(),
            message: format!("model is {}x{} of type {}", m.rows(), m.cols(), m.typ()),
        });
    }
    let mut matrix = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
    for (r, row) in matrix.iter_mut().enumerate().take(rows) {
        for (c, v) in row.iter_mut().enumerate() {
            *v = *m
                .at_2d::<f64>(r as i32, c as i32)
                .map_err(cv_err("Mat::at"))?;
        }
    }
    let inliers = cvcore::count_non_zero(mask).map_err(cv_err("countNonZero"))? as usize;
    Ok(Some(CvFit { matrix, inliers }))
}

/// OpenCV's `estimateAffinePartial2D` (rotation, uniform scale, translation; RANSAC then
/// Levenberg-Marquardt), mapping `src[i]` to `dst[i]`. `None` when OpenCV finds no model.
///
/// # Errors
/// [`DataError::InvalidArgument`] for slices of different length, fewer than 2 pairs or
/// non-finite points; [`DataError::OpenCv`] if OpenCV throws.
pub fn estimate_affine_partial_2d(
    src: &[[f64; 2]],
    dst: &[[f64; 2]],
    ransac: &CvRansac,
) -> Result<Option<CvFit>, DataError> {
    check_pairs(src, dst, 2)?;
    let mut mask = Mat::default();
    let m = calib3d::estimate_affine_partial_2d(
        &points(src),
        &points(dst),
        &mut mask,
        calib3d::RANSAC,
        ransac.threshold_px,
        usize::try_from(ransac.max_iterations).unwrap_or(usize::MAX),
        ransac.confidence,
        usize::try_from(ransac.refine_iterations).unwrap_or(usize::MAX),
    )
    .map_err(cv_err("estimateAffinePartial2D"))?;
    fit_from(&m, &mask, 2)
}

/// OpenCV's `findHomography` with RANSAC, mapping `src[i]` to `dst[i]`. `None` when OpenCV
/// finds no model.
///
/// # Errors
/// [`DataError::InvalidArgument`] for slices of different length, fewer than 4 pairs or
/// non-finite points; [`DataError::OpenCv`] if OpenCV throws.
pub fn find_homography(
    src: &[[f64; 2]],
    dst: &[[f64; 2]],
    ransac: &CvRansac,
) -> Result<Option<CvFit>, DataError> {
    check_pairs(src, dst, 4)?;
    let mut mask = Mat::default();
    let iterations = i32::try_from(ransac.max_iterations).unwrap_or(i32::MAX);
    let m = calib3d::find_homography_ext(
        &points(src),
        &points(dst),
        calib3d::RANSAC,
        ransac.threshold_px,
        &mut mask,
        iterations,
        ransac.confidence,
    )
    .map_err(cv_err("findHomography"))?;
    fit_from(&m, &mask, 3)
}
