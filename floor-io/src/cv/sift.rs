//! OpenCV's SIFT detector and descriptor with our keypoint and descriptor types.

use ::opencv::core::{self as cvcore, KeyPoint, Mat, Vector};
use ::opencv::features2d::SIFT;
use ::opencv::prelude::*;
use floor_graph::{DESCRIPTOR_LEN, Descriptor, Keypoint};
use image::GrayImage;

use super::{cv_err, grey_mat};
use crate::DataError;

/// Settings of OpenCV's `SIFT::create`, with OpenCV's defaults except `nfeatures`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OpenCvSiftConfig {
    /// Keep the this many strongest keypoints (0 keeps all). Default 256, our graph size.
    pub nfeatures: u32,
    /// Scales per octave. Default 3.
    pub octave_layers: u32,
    /// Contrast threshold before division by `octave_layers`. Default 0.04.
    pub contrast_threshold: f64,
    /// Edge (principal curvature ratio) threshold. Default 10.
    pub edge_threshold: f64,
    /// Blur of the base octave. Default 1.6.
    pub sigma: f64,
}

impl Default for OpenCvSiftConfig {
    fn default() -> Self {
        Self {
            nfeatures: 256,
            octave_layers: 3,
            contrast_threshold: 0.04,
            edge_threshold: 10.0,
            sigma: 1.6,
        }
    }
}

/// OpenCV's SIFT, producing the keypoint and descriptor types of floor-graph, as
/// `floor_features::Sift` does.
///
/// OpenCV always upsamples the input 2x first; Debian's OpenCV 4.6 has no
/// `enable_precise_upscale`, so its keypoints are shifted by a fraction of a pixel (see the
/// floor-features README).
pub struct OpenCvSift {
    inner: cvcore::Ptr<SIFT>,
    keypoints: Vector<KeyPoint>,
    descriptors: Mat,
}

impl std::fmt::Debug for OpenCvSift {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OpenCvSift").finish_non_exhaustive()
    }
}

impl OpenCvSift {
    /// Creates the detector.
    ///
    /// # Errors
    /// [`DataError::InvalidArgument`] for non-finite or non-positive thresholds or sigma, or a
    /// count beyond `i32`; [`DataError::OpenCv`] if OpenCV refuses.
    pub fn new(config: OpenCvSiftConfig) -> Result<Self, DataError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !(positive(config.contrast_threshold)
            && positive(config.edge_threshold)
            && positive(config.sigma))
        {
            return Err(DataError::invalid(
                "SIFT contrast threshold, edge threshold and sigma must be finite and > 0",
            ));
        }
        let nfeatures = i32::try_from(config.nfeatures)
            .map_err(|_| DataError::invalid("SIFT nfeatures must fit in i32"))?;
        let layers = i32::try_from(config.octave_layers)
            .ok()
            .filter(|&l| l >= 1)
            .ok_or_else(|| DataError::invalid("SIFT octave layers must be at least 1"))?;
        let inner = SIFT::create(
            nfeatures,
            layers,
            config.contrast_threshold,
            config.edge_threshold,
            config.sigma,
        )
        .map_err(cv_err("SIFT::create"))?;
        Ok(Self {
            inner,
            keypoints: Vector::new(),
            descriptors: Mat::default(),
        })
    }

    /// Detects keypoints and computes their descriptors, replacing the vectors' contents.
    /// Angles are converted from OpenCV's degrees to radians in `[0, 2 pi)`; OpenCV's float
    /// descriptors (whole numbers in 0..=255) become bytes.
    ///
    /// # Errors
    /// [`DataError::InvalidArgument`] for an empty image; [`DataError::OpenCv`] if OpenCV fails or
    /// returns descriptors of an unexpected shape.
    pub fn detect_and_compute(
        &mut self,
        image: &GrayImage,
        keypoints: &mut Vec<Keypoint>,
        descriptors: &mut Vec<Descriptor>,
    ) -> Result<(), DataError> {
        keypoints.clear();
        descriptors.clear();
        let mat = grey_mat(image)?;
        self.inner
            .detect_and_compute(
                &mat,
                &cvcore::no_array(),
                &mut self.keypoints,
                &mut self.descriptors,
                false,
            )
            .map_err(cv_err("SIFT::detectAndCompute"))?;
        let n = self.keypoints.len();
        if n == 0 {
            return Ok(());
        }
        let d = &self.descriptors;
        if d.rows() as usize != n
            || d.cols() as usize != DESCRIPTOR_LEN
            || d.typ() != cvcore::CV_32F
        {
            return Err(DataError::OpenCv {
                operation: "SIFT::detectAndCompute".into(),
                message: format!(
                    "descriptors are {}x{} of type {}, expected {n}x{DESCRIPTOR_LEN} CV_32F",
                    d.rows(),
                    d.cols(),
                    d.typ()
                ),
            });
        }
        let d = if d.is_continuous() {
            d.clone()
        } else {
            d.try_clone().map_err(cv_err("Mat::clone"))?
        };
        let values: &[f32] = d.data_typed().map_err(cv_err("Mat::data_typed"))?;
        keypoints.reserve(n);
        descriptors.reserve(n);
        for (k, row) in self
            .keypoints
            .iter()
            .zip(values.chunks_exact(DESCRIPTOR_LEN))
        {
            let mut angle = k.angle().to_radians();
            if !(0.0..core::f32::consts::TAU).contains(&angle) {
                angle = angle.rem_euclid(core::f32::consts::TAU);
                if angle >= core::f32::consts::TAU {
                    angle = 0.0;
                }
            }
            keypoints.push(Keypoint {
                x: k.pt().x,
                y: k.pt().y,
                size: k.size(),
                angle,
                response: k.response(),
                octave: k.octave(),
            });
            let mut bytes = [0u8; DESCRIPTOR_LEN];
            for (b, &v) in bytes.iter_mut().zip(row) {
                *b = v.round().clamp(0.0, 255.0) as u8;
            }
            descriptors.push(Descriptor(bytes));
        }
        Ok(())
    }
}
