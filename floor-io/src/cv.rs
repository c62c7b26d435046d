//! The OpenCV backend (feature `opencv`): OpenCV's SIFT with our output types, its robust
//! 2-D estimators on plain point pairs, and camera capture through `VideoCapture`.
//!
//! OpenCV is the yardstick the pure-Rust stages are measured against, and a capture layer
//! for cameras that have no other driver. Nothing in the inference path needs it.
//!
//! Everything here takes a process-wide OpenCV; call [`single_thread`] first when timing
//! against one-core code.

use std::path::Path;

use ::opencv::boxed_ref::BoxedRef;
use ::opencv::calib3d;
use ::opencv::core::{self as cvcore, DMatch, KeyPoint, Mat, Point2d, Vector};
use ::opencv::features2d::{BFMatcher, SIFT};
use ::opencv::imgproc;
use ::opencv::prelude::*;
use ::opencv::videoio::{self, VideoCapture};
use floor_graph::{DESCRIPTOR_LEN, Descriptor, Keypoint};
use image::GrayImage;

use crate::Error;
use crate::source::{Frame, FrameSource};

pub(crate) fn cv_err(operation: impl Into<String>) -> impl FnOnce(::opencv::Error) -> Error {
    let operation = operation.into();
    move |e| Error::OpenCv {
        operation,
        message: e.message,
    }
}

/// Makes OpenCV run every later call on the calling thread only (for one-core comparisons).
///
/// # Errors
/// [`Error::OpenCv`] if OpenCV refuses.
pub fn single_thread() -> Result<(), Error> {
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
    /// [`Error::InvalidArgument`] for non-finite or non-positive thresholds or sigma, or a
    /// count beyond `i32`; [`Error::OpenCv`] if OpenCV refuses.
    pub fn new(config: OpenCvSiftConfig) -> Result<Self, Error> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !(positive(config.contrast_threshold)
            && positive(config.edge_threshold)
            && positive(config.sigma))
        {
            return Err(Error::invalid(
                "SIFT contrast threshold, edge threshold and sigma must be finite and > 0",
            ));
        }
        let nfeatures = i32::try_from(config.nfeatures)
            .map_err(|_| Error::invalid("SIFT nfeatures must fit in i32"))?;
        let layers = i32::try_from(config.octave_layers)
            .ok()
            .filter(|&l| l >= 1)
            .ok_or_else(|| Error::invalid("SIFT octave layers must be at least 1"))?;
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
    /// [`Error::InvalidArgument`] for an empty image; [`Error::OpenCv`] if OpenCV fails or
    /// returns descriptors of an unexpected shape.
    pub fn detect_and_compute(
        &mut self,
        image: &GrayImage,
        keypoints: &mut Vec<Keypoint>,
        descriptors: &mut Vec<Descriptor>,
    ) -> Result<(), Error> {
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
            return Err(Error::OpenCv {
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

pub(crate) fn grey_mat(image: &GrayImage) -> Result<BoxedRef<'_, Mat>, Error> {
    let (w, h) = image.dimensions();
    if w == 0 || h == 0 {
        return Err(Error::invalid("image is empty"));
    }
    let rows = i32::try_from(h).map_err(|_| Error::invalid("image too tall for OpenCV"))?;
    Mat::new_rows_cols_with_data(rows, w as i32, image.as_raw()).map_err(cv_err("Mat from image"))
}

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
/// [`Error::InvalidArgument`] for a `ratio` outside `(0, 1]` or more descriptors than
/// `i32` rows; [`Error::OpenCv`] if OpenCV throws.
pub fn ratio_match(
    query: &[Descriptor],
    train: &[Descriptor],
    ratio: f32,
) -> Result<Vec<CvMatch>, Error> {
    if !(ratio > 0.0 && ratio <= 1.0) {
        return Err(Error::invalid("the ratio test's ratio must be in (0, 1]"));
    }
    if query.is_empty() || train.len() < 2 {
        return Ok(Vec::new());
    }
    let rows = |n: usize| i32::try_from(n).map_err(|_| Error::invalid("too many descriptors"));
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

fn check_pairs(src: &[[f64; 2]], dst: &[[f64; 2]], minimum: usize) -> Result<(), Error> {
    if src.len() != dst.len() {
        return Err(Error::invalid(format!(
            "{} source points but {} destination points",
            src.len(),
            dst.len()
        )));
    }
    if src.iter().chain(dst).flatten().any(|v| !v.is_finite()) {
        return Err(Error::invalid("points must be finite"));
    }
    if src.len() < minimum {
        return Err(Error::invalid(format!(
            "{} pairs given, at least {minimum} needed",
            src.len()
        )));
    }
    Ok(())
}

fn fit_from(m: &Mat, mask: &Mat, rows: usize) -> Result<Option<CvFit>, Error> {
    if m.empty() {
        return Ok(None);
    }
    if m.rows() as usize != rows || m.cols() != 3 || m.typ() != cvcore::CV_64F {
        return Err(Error::OpenCv {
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
/// [`Error::InvalidArgument`] for slices of different length, fewer than 2 pairs or
/// non-finite points; [`Error::OpenCv`] if OpenCV throws.
pub fn estimate_affine_partial_2d(
    src: &[[f64; 2]],
    dst: &[[f64; 2]],
    ransac: &CvRansac,
) -> Result<Option<CvFit>, Error> {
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
/// [`Error::InvalidArgument`] for slices of different length, fewer than 4 pairs or
/// non-finite points; [`Error::OpenCv`] if OpenCV throws.
pub fn find_homography(
    src: &[[f64; 2]],
    dst: &[[f64; 2]],
    ransac: &CvRansac,
) -> Result<Option<CvFit>, Error> {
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

/// Frames from a video file or a camera device through OpenCV's `VideoCapture`, converted
/// to 8-bit grey.
///
/// Timestamps are the capture's position (`CAP_PROP_POS_MSEC`) when it reports an
/// increasing one, otherwise frame index over the stream's frame rate (30 Hz if unknown).
/// Every frame must have the size of the first.
pub struct VideoSource {
    capture: VideoCapture,
    name: String,
    index: u64,
    rate_hz: f64,
    last_timestamp: f64,
    size: Option<(u32, u32)>,
    remaining: Option<usize>,
    mat: Mat,
    grey: Mat,
}

impl std::fmt::Debug for VideoSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VideoSource")
            .field("name", &self.name)
            .field("index", &self.index)
            .field("rate_hz", &self.rate_hz)
            .finish_non_exhaustive()
    }
}

impl VideoSource {
    /// Opens a video file (any container and codec this OpenCV build can decode).
    ///
    /// # Errors
    /// [`Error::Io`] if the file does not exist; [`Error::OpenCv`] if OpenCV cannot open it.
    pub fn open_file(path: impl AsRef<Path>) -> Result<Self, Error> {
        let path = path.as_ref();
        if let Err(e) = std::fs::metadata(path) {
            return Err(Error::io(path, e));
        }
        let name = path.display().to_string();
        let operation = format!("open video {name}");
        let capture =
            VideoCapture::from_file(&name, videoio::CAP_ANY).map_err(cv_err(&operation))?;
        Self::from_capture(capture, name, operation)
    }

    /// Opens camera device `index` (`/dev/video<index>` on Linux, through V4L2 there).
    ///
    /// # Errors
    /// [`Error::OpenCv`] if there is no such device or it cannot be opened.
    pub fn open_device(index: u32) -> Result<Self, Error> {
        let api = if cfg!(target_os = "linux") {
            videoio::CAP_V4L2
        } else {
            videoio::CAP_ANY
        };
        let name = format!("camera device {index}");
        let operation = format!("open {name}");
        let i = i32::try_from(index).map_err(|_| Error::invalid("device index too large"))?;
        let capture = VideoCapture::new(i, api).map_err(cv_err(&operation))?;
        Self::from_capture(capture, name, operation)
    }

    /// Opens `spec`: `/dev/videoN` or a bare number is a device, anything else a file.
    ///
    /// # Errors
    /// As [`VideoSource::open_file`] and [`VideoSource::open_device`].
    pub fn open(spec: &str) -> Result<Self, Error> {
        let device = spec
            .strip_prefix("/dev/video")
            .unwrap_or(spec)
            .parse::<u32>()
            .ok();
        match device {
            Some(i) => Self::open_device(i),
            None => Self::open_file(spec),
        }
    }

    fn from_capture(capture: VideoCapture, name: String, operation: String) -> Result<Self, Error> {
        if !capture.is_opened().map_err(cv_err(&operation))? {
            return Err(Error::OpenCv {
                operation,
                message: "no backend could open it".into(),
            });
        }
        let fps = capture.get(videoio::CAP_PROP_FPS).unwrap_or(0.0);
        let rate_hz = if fps.is_finite() && fps > 0.0 {
            fps
        } else {
            30.0
        };
        let count = capture.get(videoio::CAP_PROP_FRAME_COUNT).unwrap_or(-1.0);
        let remaining = (count.is_finite() && count >= 1.0).then_some(count as usize);
        Ok(Self {
            capture,
            name,
            index: 0,
            rate_hz,
            last_timestamp: f64::NEG_INFINITY,
            size: None,
            remaining,
            mat: Mat::default(),
            grey: Mat::default(),
        })
    }

    /// The stream's frame rate, Hz (30 when the capture does not say).
    pub fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn read(&mut self) -> Result<Option<Frame>, Error> {
        let index = self.index;
        let what = || format!("read frame {index} of {}", self.name);
        if !self.capture.read(&mut self.mat).map_err(cv_err(what()))? || self.mat.empty() {
            return Ok(None);
        }
        self.index += 1;
        if let Some(r) = self.remaining.as_mut() {
            *r = r.saturating_sub(1);
        }
        let code = match self.mat.channels() {
            1 => None,
            3 => Some(imgproc::COLOR_BGR2GRAY),
            4 => Some(imgproc::COLOR_BGRA2GRAY),
            c => {
                return Err(Error::OpenCv {
                    operation: what(),
                    message: format!("frame has {c} channels, expected 1, 3 or 4"),
                });
            }
        };
        let grey = match code {
            Some(code) => {
                imgproc::cvt_color_def(&self.mat, &mut self.grey, code).map_err(cv_err(what()))?;
                &self.grey
            }
            None => &self.mat,
        };
        let grey = match grey.depth() {
            cvcore::CV_8U => grey.try_clone().map_err(cv_err(what()))?,
            cvcore::CV_16U => {
                let mut out = Mat::default();
                grey.convert_to(&mut out, cvcore::CV_8U, 1.0 / 257.0, 0.0)
                    .map_err(cv_err(what()))?;
                out
            }
            d => {
                return Err(Error::OpenCv {
                    operation: what(),
                    message: format!("frame depth {d} is not 8 or 16 bit"),
                });
            }
        };
        let (w, h) = (grey.cols() as u32, grey.rows() as u32);
        if let Some(size) = self.size {
            if size != (w, h) {
                return Err(Error::OpenCv {
                    operation: what(),
                    message: format!(
                        "frame is {w}x{h} px, the stream's first frame was {}x{}",
                        size.0, size.1
                    ),
                });
            }
        } else {
            self.size = Some((w, h));
        }
        let bytes = grey.data_bytes().map_err(cv_err(what()))?.to_vec();
        let image = GrayImage::from_raw(w, h, bytes).ok_or_else(|| Error::OpenCv {
            operation: what(),
            message: "frame buffer has the wrong size".into(),
        })?;
        let pos = self.capture.get(videoio::CAP_PROP_POS_MSEC).unwrap_or(-1.0) / 1e3;
        let timestamp = if pos.is_finite() && pos > self.last_timestamp && pos >= 0.0 {
            pos
        } else {
            index as f64 / self.rate_hz
        };
        self.last_timestamp = timestamp;
        Ok(Some(Frame {
            timestamp,
            image,
            name: format!("{}#{index}", self.name),
            camera_pose: None,
        }))
    }
}

impl FrameSource for VideoSource {
    fn next_frame(&mut self) -> Option<Result<Frame, Error>> {
        self.read().transpose()
    }

    fn remaining(&self) -> Option<usize> {
        self.remaining
    }
}
