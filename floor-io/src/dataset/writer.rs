//! Writing a dataset folder beside its target and swapping it in whole.

use std::fs;
use std::path::Path;

use image::GrayImage;

use super::images::{is_relative_inside, write_images_csv_lines};
use super::meta::{DatasetMeta, meta_to_string};
use super::reader::{Dataset, FrameRecord};
use super::{DATASET_ENTRIES, GROUNDTRUTH_FILE, IMAGES_DIR, IMAGES_FILE, META_FILE, check_unique};
use crate::atomic::StagedDir;
use crate::tum::write_tum;
use crate::{DataError, Pose2};

/// Writes a dataset folder: images as they come (from any thread), then the text files,
/// all into a hidden sibling folder that replaces the target only when it is complete.
///
/// Until [`finish`](Self::finish) (or [`FinishedDataset::commit`]) the target is untouched:
/// an existing dataset there stays whole whatever happens to the write (an error, a panic,
/// Ctrl-C), and is then replaced whole, so the folder is never a mix of two writes. The
/// target may be missing, empty, or a dataset folder (only `dataset.toml`, `images.csv`,
/// `groundtruth.tum`, `odometry.tum` and `images/`); anything else in it is refused, as the
/// replacement deletes the old folder with everything in it.
#[derive(Debug)]
pub struct DatasetWriter {
    staged: StagedDir,
    meta: DatasetMeta,
    records: Vec<FrameRecord>,
}

/// Refuses an existing `root` that holds anything a dataset folder does not.
fn check_replaceable(root: &Path) -> Result<(), DataError> {
    let entries = match fs::read_dir(root) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        // Not a folder (or unreadable): StagedDir names it.
        Err(_) => return Ok(()),
    };
    for entry in entries {
        let entry = entry.map_err(|e| DataError::io(root, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if !DATASET_ENTRIES.contains(&name.as_str()) {
            return Err(DataError::NotADatasetFolder {
                path: root.to_owned(),
                entry: name,
            });
        }
    }
    Ok(())
}

impl DatasetWriter {
    /// Starts writing the dataset folder `root`: creates its hidden temporary sibling (and
    /// `root`'s parent folders). `root` itself is not touched until the commit.
    ///
    /// # Errors
    /// [`DataError::InvalidArgument`] for a bad camera or a `root` that is a file;
    /// [`DataError::NotADatasetFolder`] for a `root` holding other files; [`DataError::Io`] if a
    /// folder cannot be made.
    pub fn create(root: impl AsRef<Path>, meta: DatasetMeta) -> Result<Self, DataError> {
        meta.camera.validate()?;
        if !meta.mount.is_finite() {
            return Err(DataError::invalid("camera mount must be finite"));
        }
        let root = root.as_ref();
        check_replaceable(root)?;
        let staged = StagedDir::create(root)?;
        let images = staged.path().join(IMAGES_DIR);
        fs::create_dir_all(&images).map_err(|e| DataError::io(&images, e))?;
        Ok(Self {
            staged,
            meta,
            records: Vec::new(),
        })
    }

    /// The relative image path the writer uses for frame number `index`.
    pub fn image_name(index: usize) -> String {
        format!("{IMAGES_DIR}/{index:06}.png")
    }

    /// The dataset folder (where the dataset goes at the commit).
    pub fn root(&self) -> &Path {
        self.staged.target()
    }

    /// The hidden folder being written, to add files of one's own before the commit.
    pub fn staging_path(&self) -> &Path {
        self.staged.path()
    }

    /// Saves an image under `rel` (relative to the folder) into the temporary folder, synced
    /// to disk; callable from many threads at once.
    ///
    /// # Errors
    /// [`DataError::ImageSize`] if the image does not match the camera; [`DataError::Io`].
    pub fn save_image(&self, rel: &str, img: &GrayImage) -> Result<(), DataError> {
        let path = self.root().join(rel);
        let expected = (self.meta.camera.width, self.meta.camera.height);
        if img.dimensions() != expected {
            return Err(DataError::ImageSize {
                path,
                expected,
                found: img.dimensions(),
            });
        }
        if !is_relative_inside(rel) {
            return Err(DataError::invalid(format!(
                "image path {rel:?} must be relative to the dataset folder"
            )));
        }
        let staged = self.staged.path().join(rel);
        // Subfolders one by one below the temporary folder, never the folder itself: once
        // it has been removed (an interruption), writing must fail, not make it again.
        let mut dir = self.staged.path().to_owned();
        let parents: Vec<_> = Path::new(rel)
            .parent()
            .into_iter()
            .flat_map(Path::components)
            .collect();
        for part in parents {
            dir.push(part);
            match fs::create_dir(&dir) {
                Err(e) if e.kind() != std::io::ErrorKind::AlreadyExists => {
                    return Err(DataError::io(&dir, e));
                }
                _ => {}
            }
        }
        let bytes = crate::image::encode_png(&path, img)?;
        crate::atomic::write_synced(&staged, &bytes)
    }

    /// Records a frame whose image is (or will be) at `rel`. `pose` is `base_link` in `map`.
    ///
    /// # Errors
    /// [`DataError::InvalidArgument`] for a non-finite timestamp or pose.
    pub fn push(
        &mut self,
        timestamp: f64,
        rel: &str,
        pose: Option<Pose2>,
    ) -> Result<(), DataError> {
        if !timestamp.is_finite() || pose.is_some_and(|p| !p.is_finite()) {
            return Err(DataError::invalid(format!(
                "frame {rel:?}: timestamp and pose must be finite"
            )));
        }
        self.records.push(FrameRecord {
            timestamp,
            image: rel.to_owned(),
            pose,
            line: 0,
        });
        Ok(())
    }

    /// Saves the image as the next numbered frame and records it.
    ///
    /// # Errors
    /// As [`save_image`](Self::save_image) and [`push`](Self::push).
    pub fn add_frame(
        &mut self,
        timestamp: f64,
        img: &GrayImage,
        pose: Option<Pose2>,
    ) -> Result<(), DataError> {
        let rel = Self::image_name(self.records.len());
        self.save_image(&rel, img)?;
        self.push(timestamp, &rel, pose)
    }

    /// Writes `images.csv`, `groundtruth.tum` (if any frame has a pose) and `dataset.toml`,
    /// puts the folder in place (replacing an existing one) and reopens it.
    ///
    /// # Errors
    /// As [`finish_uncommitted`](Self::finish_uncommitted) and
    /// [`FinishedDataset::commit`].
    pub fn finish(self) -> Result<Dataset, DataError> {
        self.finish_uncommitted()?.commit()
    }

    /// Writes the text files and checks the folder, but leaves it hidden: for a caller that
    /// puts several outputs in place together, or adds files first.
    ///
    /// # Errors
    /// [`DataError::DuplicateTimestamp`] (naming `images.csv` and 1-based frame numbers) if two
    /// frames share a timestamp; [`DataError::Io`]; anything [`Dataset::open`] finds.
    pub fn finish_uncommitted(self) -> Result<FinishedDataset, DataError> {
        let dir = self.staged.path();
        let csv_path = dir.join(IMAGES_FILE);
        check_unique(
            &self.root().join(IMAGES_FILE),
            self.records
                .iter()
                .enumerate()
                .map(|(i, r)| (r.timestamp, i + 2)),
        )?;
        crate::atomic::write_atomic(&csv_path, |w| {
            write_images_csv_lines(
                w,
                self.records.iter().map(|r| (r.timestamp, r.image.as_str())),
            )
        })?;
        let poses: Vec<(f64, Pose2)> = self
            .records
            .iter()
            .filter_map(|r| r.pose.map(|p| (r.timestamp, p)))
            .collect();
        if !poses.is_empty() {
            write_tum(&dir.join(GROUNDTRUTH_FILE), &poses)?;
        }
        let meta_path = dir.join(META_FILE);
        crate::atomic::write_bytes_atomic(&meta_path, meta_to_string(&self.meta).as_bytes())?;
        Dataset::open(dir)?;
        Ok(FinishedDataset {
            staged: self.staged,
        })
    }
}

/// A dataset folder written completely but not yet in place (see
/// [`DatasetWriter::finish_uncommitted`]); dropped uncommitted, it is deleted.
#[derive(Debug)]
pub struct FinishedDataset {
    staged: StagedDir,
}

impl FinishedDataset {
    /// The hidden folder, to add or change files before the commit.
    pub fn path(&self) -> &Path {
        self.staged.path()
    }

    /// Where the folder goes.
    pub fn target(&self) -> &Path {
        self.staged.target()
    }

    /// Puts the folder in place, replacing an existing one whole, and opens it there.
    ///
    /// # Errors
    /// [`DataError::Io`] (the target is then as it was); anything [`Dataset::open`] finds.
    pub fn commit(self) -> Result<Dataset, DataError> {
        let target = self.staged.target().to_owned();
        self.staged.commit()?;
        Dataset::open(target)
    }
}
