//! Camera and video-file capture through OpenCV's `VideoCapture`.

use std::path::Path;

use ::opencv::core::{self as cvcore, Mat};
use ::opencv::imgproc;
use ::opencv::prelude::*;
use ::opencv::videoio::{self, VideoCapture};
use image::GrayImage;

use super::cv_err;
use crate::DataError;
use crate::source::{Frame, FrameSource};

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
    /// [`DataError::Io`] if the file does not exist; [`DataError::OpenCv`] if OpenCV cannot open it.
    pub fn open_file(path: impl AsRef<Path>) -> Result<Self, DataError> {
        let path = path.as_ref();
        if let Err(e) = std::fs::metadata(path) {
            return Err(DataError::io(path, e));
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
    /// [`DataError::OpenCv`] if there is no such device or it cannot be opened.
    pub fn open_device(index: u32) -> Result<Self, DataError> {
        let api = if cfg!(target_os = "linux") {
            videoio::CAP_V4L2
        } else {
            videoio::CAP_ANY
        };
        let name = format!("camera device {index}");
        let operation = format!("open {name}");
        let i = i32::try_from(index).map_err(|_| DataError::invalid("device index too large"))?;
        let capture = VideoCapture::new(i, api).map_err(cv_err(&operation))?;
        Self::from_capture(capture, name, operation)
    }

    /// Opens `spec`: `/dev/videoN` or a bare number is a device, anything else a file.
    ///
    /// # Errors
    /// As [`VideoSource::open_file`] and [`VideoSource::open_device`].
    pub fn open(spec: &str) -> Result<Self, DataError> {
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

    fn from_capture(
        capture: VideoCapture,
        name: String,
        operation: String,
    ) -> Result<Self, DataError> {
        if !capture.is_opened().map_err(cv_err(&operation))? {
            return Err(DataError::OpenCv {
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

    fn read(&mut self) -> Result<Option<Frame>, DataError> {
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
                return Err(DataError::OpenCv {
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
                return Err(DataError::OpenCv {
                    operation: what(),
                    message: format!("frame depth {d} is not 8 or 16 bit"),
                });
            }
        };
        let (w, h) = (grey.cols() as u32, grey.rows() as u32);
        if let Some(size) = self.size {
            if size != (w, h) {
                return Err(DataError::OpenCv {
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
        let image = GrayImage::from_raw(w, h, bytes).ok_or_else(|| DataError::OpenCv {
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
    fn next_frame(&mut self) -> Option<Result<Frame, DataError>> {
        self.read().transpose()
    }

    fn remaining(&self) -> Option<usize> {
        self.remaining
    }
}
