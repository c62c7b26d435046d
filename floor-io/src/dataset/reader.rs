//! Opening a dataset folder: `dataset.toml`, `images.csv` and `groundtruth.tum` joined into
//! frames.

use std::fs;
use std::path::{Path, PathBuf};

use image::GrayImage;

use super::images::parse_images_csv;
use super::meta::{DatasetMeta, read_meta};
use super::{
    GROUNDTRUTH_FILE, IMAGES_DIR, IMAGES_FILE, META_FILE, TIMESTAMP_TOLERANCE, check_unique,
};
use crate::tum::{TumPose, read_tum};
use crate::{DataError, Pose2};

/// One frame of a dataset: an image row joined with its pose.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameRecord {
    /// Seconds.
    pub timestamp: f64,
    /// Image path relative to the dataset folder.
    pub image: String,
    /// `base_link` in `map`, if the ground truth has this timestamp.
    pub pose: Option<Pose2>,
    /// 1-based line in `images.csv` (0 for frames not read from a file).
    pub line: usize,
}

/// A dataset folder, read: its metadata and frames in `images.csv` order.
#[derive(Clone, Debug)]
pub struct Dataset {
    root: PathBuf,
    meta: DatasetMeta,
    frames: Vec<FrameRecord>,
    has_groundtruth: bool,
}

/// Finds the pose with a timestamp within [`TIMESTAMP_TOLERANCE`] of `t` in a sorted list.
fn find_pose(sorted: &[TumPose], t: f64) -> Option<Pose2> {
    let i = sorted.partition_point(|p| p.timestamp < t - TIMESTAMP_TOLERANCE);
    sorted
        .get(i)
        .filter(|p| (p.timestamp - t).abs() <= TIMESTAMP_TOLERANCE)
        .map(|p| p.pose)
}

impl Dataset {
    /// Opens a dataset folder of any kind; `groundtruth.tum` is optional and images without a
    /// pose get `None`. Image files must exist; their contents are checked when loaded (or by
    /// [`verify_images`](Self::verify_images)).
    ///
    /// # Errors
    /// Any [`DataError`] about `dataset.toml`, `images.csv`, `groundtruth.tum` or a missing image.
    pub fn open(root: impl AsRef<Path>) -> Result<Self, DataError> {
        Self::open_inner(root.as_ref(), false)
    }

    /// Opens a map set: `groundtruth.tum` is required and every image needs a pose.
    ///
    /// # Errors
    /// As [`open`](Self::open), plus [`DataError::Io`] for a missing `groundtruth.tum` and
    /// [`DataError::MissingPose`] for an image without a pose.
    pub fn open_map(root: impl AsRef<Path>) -> Result<Self, DataError> {
        Self::open_inner(root.as_ref(), true)
    }

    fn open_inner(root: &Path, map: bool) -> Result<Self, DataError> {
        let meta = read_meta(&root.join(META_FILE))?;
        let csv_path = root.join(IMAGES_FILE);
        let text = fs::read_to_string(&csv_path).map_err(|e| DataError::io(&csv_path, e))?;
        let rows = parse_images_csv(&csv_path, &text)?;
        let gt_path = root.join(GROUNDTRUTH_FILE);
        let poses = if map || gt_path.exists() {
            let mut p = read_tum(&gt_path)?;
            check_unique(&gt_path, p.iter().map(|q| (q.timestamp, q.line)))?;
            p.sort_by(|a, b| a.timestamp.total_cmp(&b.timestamp));
            Some(p)
        } else {
            None
        };
        let mut frames = Vec::with_capacity(rows.len());
        for row in rows {
            if !root.join(&row.image).is_file() {
                return Err(DataError::MissingImage {
                    path: csv_path.clone(),
                    line: row.line,
                    image: row.image,
                });
            }
            let pose = poses.as_deref().and_then(|p| find_pose(p, row.timestamp));
            if map && pose.is_none() {
                return Err(DataError::MissingPose {
                    path: csv_path.clone(),
                    line: row.line,
                    timestamp: row.timestamp,
                });
            }
            frames.push(FrameRecord {
                timestamp: row.timestamp,
                image: row.image,
                pose,
                line: row.line,
            });
        }
        Ok(Self {
            root: root.to_owned(),
            meta,
            frames,
            has_groundtruth: poses.is_some(),
        })
    }

    /// The dataset folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Camera and mount.
    pub fn meta(&self) -> &DatasetMeta {
        &self.meta
    }

    /// The frames in `images.csv` order.
    pub fn frames(&self) -> &[FrameRecord] {
        &self.frames
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether there are no frames.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Whether the folder has a `groundtruth.tum`.
    pub fn has_groundtruth(&self) -> bool {
        self.has_groundtruth
    }

    /// The full path of frame `i`'s image, or `None` if out of range.
    pub fn image_path(&self, i: usize) -> Option<PathBuf> {
        self.frames.get(i).map(|f| self.root.join(&f.image))
    }

    /// The camera pose of frame `i` (`base_link` pose times the mount), if it has one.
    pub fn camera_pose(&self, i: usize) -> Option<Pose2> {
        self.frames.get(i)?.pose.map(|p| self.meta.camera_pose(&p))
    }

    /// Loads frame `i`'s image as 8-bit grey and checks its size against the camera.
    ///
    /// # Errors
    /// [`DataError::InvalidArgument`] for `i` out of range; [`DataError::Io`], [`DataError::Image`],
    /// [`DataError::ImageSize`] naming the image file.
    pub fn load_image(&self, i: usize) -> Result<GrayImage, DataError> {
        let path = self
            .image_path(i)
            .ok_or_else(|| DataError::invalid(format!("frame index {i} >= {}", self.len())))?;
        crate::image::load_grey_sized(&path, (self.meta.camera.width, self.meta.camera.height))
    }

    /// Checks that the folder is one write, cheaply (headers, a listing and modification
    /// times, no decoding): every image's size matches the camera
    /// ([`verify_images`](Self::verify_images)), and the folder is not what an interrupted
    /// older writer left (it wrote straight into the folder, images first): `images/` holding
    /// writer-named images (`NNNNNN.png`) that `images.csv` does not list while some listed
    /// image is newer than `images.csv`. A hand-made index over a subset of the images (written
    /// after them) passes.
    ///
    /// # Errors
    /// [`DataError::UnlistedImages`]; as [`verify_images`](Self::verify_images).
    pub fn verify_folder(&self) -> Result<(), DataError> {
        let dir = self.root.join(IMAGES_DIR);
        if let Ok(entries) = fs::read_dir(&dir) {
            let listed: std::collections::HashSet<&str> = self
                .frames
                .iter()
                .filter_map(|f| f.image.strip_prefix("images/"))
                .collect();
            let mut found = 0;
            let mut example = None;
            for entry in entries {
                let name = entry.map_err(|e| DataError::io(&dir, e))?.file_name();
                let name = name.to_string_lossy();
                let writer_named = name.len() == 10
                    && name.ends_with(".png")
                    && name[..6].bytes().all(|b| b.is_ascii_digit());
                if writer_named {
                    found += 1;
                    if example.is_none() && !listed.contains(name.as_ref()) {
                        example = Some(format!("{IMAGES_DIR}/{name}"));
                    }
                }
            }
            if let Some(example) = example
                && self.an_image_is_newer_than_the_index()
            {
                return Err(DataError::UnlistedImages {
                    path: dir,
                    listed: listed.len(),
                    found,
                    example,
                });
            }
        }
        self.verify_images()
    }

    /// Whether a listed image was modified after `images.csv` (the writer writes it last but
    /// for `dataset.toml`); `false` where times cannot be read.
    fn an_image_is_newer_than_the_index(&self) -> bool {
        let modified = |p: &Path| fs::metadata(p).and_then(|m| m.modified()).ok();
        let Some(index) = modified(&self.root.join(IMAGES_FILE)) else {
            return false;
        };
        self.frames
            .iter()
            .any(|f| modified(&self.root.join(&f.image)).is_some_and(|t| t > index))
    }

    /// Reads every image's header and checks its size (cheaper than decoding them all).
    ///
    /// # Errors
    /// The first [`DataError::Image`] or [`DataError::ImageSize`].
    pub fn verify_images(&self) -> Result<(), DataError> {
        let expected = (self.meta.camera.width, self.meta.camera.height);
        for f in &self.frames {
            let path = self.root.join(&f.image);
            let found = crate::image::image_size(&path)?;
            if found != expected {
                return Err(DataError::ImageSize {
                    path,
                    expected,
                    found,
                });
            }
        }
        Ok(())
    }
}
