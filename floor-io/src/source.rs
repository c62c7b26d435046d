//! Camera sources: anything that yields grey frames with timestamps.
//!
//! A dataset folder ([`DatasetSource`]), a plain folder of images ([`FolderSource`]) and, with
//! the `opencv` feature, a video file or V4L2 device (`cv::VideoSource`).

use std::path::{Path, PathBuf};

use image::GrayImage;

use crate::{DataError, Dataset, Pose2};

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
    fn next_frame(&mut self) -> Option<Result<Frame, DataError>>;

    /// How many frames remain, if known.
    fn remaining(&self) -> Option<usize> {
        None
    }

    /// The timestamp (seconds) and name of the frame the last [`next_frame`](Self::next_frame)
    /// returned or could not read, if the source knows them: what a failed frame's record
    /// names.
    fn last_frame(&self) -> Option<(f64, String)> {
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
    pub fn open(root: impl AsRef<Path>) -> Result<Self, DataError> {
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
    fn next_frame(&mut self) -> Option<Result<Frame, DataError>> {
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

    fn last_frame(&self) -> Option<(f64, String)> {
        let rec = self.dataset.frames().get(self.next.checked_sub(1)?)?;
        Some((rec.timestamp, rec.image.clone()))
    }
}

/// File extensions [`FolderSource`] and [`list_images`] pick up in a folder (case-insensitive).
pub const IMAGE_EXTENSIONS: [&str; 5] = ["png", "jpg", "jpeg", "tif", "tiff"];

/// The frames `spec` names, in name order: a folder's image files ([`IMAGE_EXTENSIONS`], not
/// recursively), or the files matching a glob pattern (`frames/cam0_*.png`,
/// `run/**/[0-9]*.tif`: `*`, `?`, `[...]` and `**` as a shell with `globstar` reads them).
///
/// # Errors
/// [`DataError::Io`] if the folder cannot be listed or a match cannot be read;
/// [`DataError::InvalidArgument`] for a path that is neither a folder nor a valid pattern, or
/// that names no image.
pub fn list_images(spec: impl AsRef<Path>) -> Result<Vec<PathBuf>, DataError> {
    let spec = spec.as_ref();
    let mut files = Vec::new();
    if spec.is_dir() {
        for entry in std::fs::read_dir(spec).map_err(|e| DataError::io(spec, e))? {
            let path = entry.map_err(|e| DataError::io(spec, e))?.path();
            let ext = path
                .extension()
                .map(|e| e.to_string_lossy().to_ascii_lowercase());
            if path.is_file() && ext.is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.as_str())) {
                files.push(path);
            }
        }
        if files.is_empty() {
            return Err(DataError::invalid(format!(
                "{}: no image files ({}) in the folder",
                spec.display(),
                IMAGE_EXTENSIONS.join(", ")
            )));
        }
    } else {
        let pattern = spec.to_str().ok_or_else(|| {
            DataError::invalid(format!("{}: a pattern must be UTF-8", spec.display()))
        })?;
        if !pattern.contains(['*', '?', '[']) {
            return Err(DataError::invalid(format!(
                "{pattern}: neither a folder nor a pattern with *, ? or [...]"
            )));
        }
        let matches = glob::glob(pattern).map_err(|e| {
            DataError::invalid(format!(
                "{pattern}: bad pattern at character {}: {}",
                e.pos, e.msg
            ))
        })?;
        for m in matches {
            let path = m.map_err(|e| DataError::io(e.path().to_path_buf(), e.into()))?;
            if path.is_file() {
                files.push(path);
            }
        }
        if files.is_empty() {
            return Err(DataError::invalid(format!("{pattern}: no file matches")));
        }
    }
    files.sort();
    Ok(files)
}

/// Images in name order; frame `i` gets timestamp `i / rate`. Every image must have the size
/// of the first.
#[derive(Debug)]
pub struct FolderSource {
    files: Vec<PathBuf>,
    rate_hz: f64,
    next: usize,
    size: Option<(u32, u32)>,
}

impl FolderSource {
    /// The images [`list_images`] finds for `spec` (a folder or a glob pattern).
    ///
    /// # Errors
    /// As [`list_images`]; [`DataError::InvalidArgument`] for a rate that is not finite and
    /// positive.
    pub fn open(spec: impl AsRef<Path>, rate_hz: f64) -> Result<Self, DataError> {
        Self::from_files(list_images(spec)?, rate_hz)
    }

    /// These files, in this order.
    ///
    /// # Errors
    /// [`DataError::InvalidArgument`] for a rate that is not finite and positive.
    pub fn from_files(files: Vec<PathBuf>, rate_hz: f64) -> Result<Self, DataError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(DataError::invalid(format!(
                "frame rate {rate_hz} Hz: must be finite and > 0"
            )));
        }
        Ok(Self {
            files,
            rate_hz,
            next: 0,
            size: None,
        })
    }

    /// Every frame must be `width x height` px (the camera's size): a frame of another size
    /// is an error of that frame, whichever comes first. Without it the first frame read
    /// sets the size.
    #[must_use]
    pub fn with_size(mut self, width: u32, height: u32) -> Self {
        self.size = Some((width, height));
        self
    }

    /// The image files, in the order they are streamed.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }
}

impl FrameSource for FolderSource {
    fn next_frame(&mut self) -> Option<Result<Frame, DataError>> {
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

    fn last_frame(&self) -> Option<(f64, String)> {
        let i = self.next.checked_sub(1)?;
        let path = self.files.get(i)?;
        Some((i as f64 / self.rate_hz, path.display().to_string()))
    }
}
