//! Camera sources: anything that yields grey frames with timestamps.
//!
//! A dataset folder ([`DatasetSource`]), a plain folder of images ([`FolderSource`]) and, with
//! the `opencv` feature, a video file or V4L2 device (`cv::VideoSource`).

use std::path::{Path, PathBuf};

use image::GrayImage;

use crate::{Dataset, Error, Pose2};

/// One frame from a source.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Seconds.
    pub timestamp: f64,
    /// The image, 8-bit grey.
    pub image: GrayImage,
    /// Where it came from (file path or device name), for reports.
    pub name: String,
    /// The camera pose in `map`, when the source knows it (a dataset with ground truth).
    pub camera_pose: Option<Pose2>,
}

/// A stream of frames: a dataset folder, a folder of images, a camera.
pub trait FrameSource {
    /// The next frame, `None` at the end, `Some(Err(..))` for a frame that could not be read
    /// (the source may go on after it).
    fn next_frame(&mut self) -> Option<Result<Frame, Error>>;

    /// How many frames remain, if known.
    fn remaining(&self) -> Option<usize> {
        None
    }
}

/// The frames of a dataset folder in `images.csv` order, with camera poses where known.
#[derive(Debug)]
pub struct DatasetSource {
    dataset: Dataset,
    next: usize,
}

impl DatasetSource {
    /// Opens a dataset folder (ground truth optional).
    ///
    /// # Errors
    /// As [`Dataset::open`].
    pub fn open(root: impl AsRef<Path>) -> Result<Self, Error> {
        Ok(Self::new(Dataset::open(root)?))
    }

    /// Streams an already opened dataset.
    pub fn new(dataset: Dataset) -> Self {
        Self { dataset, next: 0 }
    }

    /// The dataset being streamed.
    pub fn dataset(&self) -> &Dataset {
        &self.dataset
    }
}

impl FrameSource for DatasetSource {
    fn next_frame(&mut self) -> Option<Result<Frame, Error>> {
        let i = self.next;
        let rec = self.dataset.frames().get(i)?;
        self.next += 1;
        Some(self.dataset.load_image(i).map(|image| Frame {
            timestamp: rec.timestamp,
            image,
            name: rec.image.clone(),
            camera_pose: self.dataset.camera_pose(i),
        }))
    }

    fn remaining(&self) -> Option<usize> {
        Some(self.dataset.len() - self.next)
    }
}

/// File extensions [`FolderSource`] picks up (case-insensitive).
pub const IMAGE_EXTENSIONS: [&str; 5] = ["png", "jpg", "jpeg", "tif", "tiff"];

/// The images of a plain folder in name order; frame `i` gets timestamp `i / rate`.
/// Every image must have the size of the first.
#[derive(Debug)]
pub struct FolderSource {
    files: Vec<PathBuf>,
    rate_hz: f64,
    next: usize,
    size: Option<(u32, u32)>,
}

impl FolderSource {
    /// Lists `dir` (not recursively).
    ///
    /// # Errors
    /// [`Error::Io`] if it cannot be listed; [`Error::InvalidArgument`] for a rate that is not
    /// finite and positive.
    pub fn open(dir: impl AsRef<Path>, rate_hz: f64) -> Result<Self, Error> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(Error::invalid("frame rate must be finite and > 0 Hz"));
        }
        let dir = dir.as_ref();
        let mut files = Vec::new();
        for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
            let path = entry.map_err(|e| Error::io(dir, e))?.path();
            let ext = path
                .extension()
                .map(|e| e.to_string_lossy().to_ascii_lowercase());
            if path.is_file() && ext.is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.as_str())) {
                files.push(path);
            }
        }
        files.sort();
        Ok(Self {
            files,
            rate_hz,
            next: 0,
            size: None,
        })
    }

    /// The image files, in the order they are streamed.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }
}

impl FrameSource for FolderSource {
    fn next_frame(&mut self) -> Option<Result<Frame, Error>> {
        let i = self.next;
        let path = self.files.get(i)?;
        self.next += 1;
        let result = match self.size {
            Some(size) => crate::image::load_grey_sized(path, size),
            None => crate::image::load_grey(path).inspect(|img| self.size = Some(img.dimensions())),
        };
        Some(result.map(|image| Frame {
            timestamp: i as f64 / self.rate_hz,
            image,
            name: path.display().to_string(),
            camera_pose: None,
        }))
    }

    fn remaining(&self) -> Option<usize> {
        Some(self.files.len() - self.next)
    }
}
