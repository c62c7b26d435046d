//! The one error type of floor-io: every variant names the file (and the line, where there is
//! one) and says what was expected.

use std::fmt;
use std::path::{Path, PathBuf};

/// Everything that can go wrong reading, writing, importing or synthesising data.
///
/// Line numbers are 1-based. Bad input is always one of these, never a panic.
#[derive(Debug)]
#[non_exhaustive]
pub enum DataError {
    /// A file or folder could not be opened, read, listed, written or renamed.
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A line (or field) of a text file is not what its format says.
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What the format wants there.
        expected: String,
        /// What was found instead (shortened).
        found: String,
    },
    /// A number that must be finite is NaN or infinite.
    NonFinite {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The field's name.
        field: &'static str,
    },
    /// Two rows share a timestamp (within 1e-6 s), so joining would be ambiguous.
    DuplicateTimestamp {
        /// The file.
        path: PathBuf,
        /// The line of the second occurrence.
        line: usize,
        /// The line of the first occurrence.
        first_line: usize,
        /// The timestamp, seconds.
        timestamp: f64,
    },
    /// A map set's image has no ground-truth pose with its timestamp.
    MissingPose {
        /// `images.csv`.
        path: PathBuf,
        /// The line of the image row.
        line: usize,
        /// The image's timestamp, seconds.
        timestamp: f64,
    },
    /// A row of `images.csv` names an image file that does not exist.
    MissingImage {
        /// `images.csv`.
        path: PathBuf,
        /// The line of the row.
        line: usize,
        /// The image path as written in the row.
        image: String,
    },
    /// `dataset.toml` names a format this crate does not read.
    UnknownFormat {
        /// `dataset.toml`.
        path: PathBuf,
        /// The line of the `format` key (0 when it is missing).
        line: usize,
        /// The format found.
        found: String,
    },
    /// An image file cannot be decoded (corrupt, truncated or an unsupported kind).
    Image {
        /// The image file.
        path: PathBuf,
        /// The decoder's message.
        reason: String,
    },
    /// An image does not have the size the dataset's camera says.
    ImageSize {
        /// The image file.
        path: PathBuf,
        /// `(width, height)` the camera says.
        expected: (u32, u32),
        /// `(width, height)` of the file.
        found: (u32, u32),
    },
    /// An image would decode to more pixels than allowed (the dataset's camera size, or
    /// [`MAX_IMAGE_SIDE`](crate::image::MAX_IMAGE_SIDE) per side without one): refused before
    /// decoding.
    ImageTooLarge {
        /// The image file.
        path: PathBuf,
        /// `(width, height)` its header claims.
        found: (u32, u32),
        /// The largest `(width, height)` accepted.
        limit: (u32, u32),
    },
    /// A dataset folder's `images/` holds writer-named images that `images.csv` does not
    /// list, and listed images newer than it: the remains of another write (an interrupted
    /// older `floor synth` or `floor import`) mixed with this index.
    UnlistedImages {
        /// The `images/` folder.
        path: PathBuf,
        /// Images `images.csv` lists in that folder.
        listed: usize,
        /// Writer-named images found in it.
        found: usize,
        /// One image that is not listed.
        example: String,
    },
    /// An output folder holds files that are not part of a dataset folder, so writing a
    /// dataset there (which replaces the folder whole) would delete them.
    NotADatasetFolder {
        /// The output folder.
        path: PathBuf,
        /// The first entry that does not belong to a dataset folder.
        entry: String,
    },
    /// A floor (photo or mosaic) does not cover the region that was asked for.
    FloorTooSmall {
        /// The photo, if the floor came from a file.
        path: Option<PathBuf>,
        /// The region needed, `[x0, y0, x1, y1]` in metres.
        needed: [f64; 4],
        /// The region the floor covers, `[x0, y0, x1, y1]` in metres.
        available: [f64; 4],
    },
    /// A parameter given by the caller is out of range (no file involved).
    InvalidArgument {
        /// Which parameter and what it must be.
        what: String,
    },
    /// A calibration input cannot be used (feature `opencv`): no board in a frame, too few
    /// frames, a solver result that is not finite or not a camera floor-graph accepts.
    Calibration {
        /// The frame or folder, if the problem is about one.
        path: Option<PathBuf>,
        /// Why.
        reason: String,
    },
    /// OpenCV refused an operation (feature `opencv`): a capture that cannot be opened or
    /// read, an image it cannot convert, a solver that threw.
    OpenCv {
        /// What was being done, with the file or device where there is one.
        operation: String,
        /// OpenCV's message.
        message: String,
    },
}

impl DataError {
    /// The file the error is about, if any.
    pub fn path(&self) -> Option<&Path> {
        match self {
            Self::Io { path, .. }
            | Self::Parse { path, .. }
            | Self::NonFinite { path, .. }
            | Self::DuplicateTimestamp { path, .. }
            | Self::MissingPose { path, .. }
            | Self::MissingImage { path, .. }
            | Self::UnknownFormat { path, .. }
            | Self::Image { path, .. }
            | Self::ImageSize { path, .. }
            | Self::ImageTooLarge { path, .. }
            | Self::UnlistedImages { path, .. }
            | Self::NotADatasetFolder { path, .. } => Some(path),
            Self::FloorTooSmall { path, .. } | Self::Calibration { path, .. } => path.as_deref(),
            Self::InvalidArgument { .. } | Self::OpenCv { .. } => None,
        }
    }

    /// The 1-based line the error is about, if it is about one line.
    pub fn line(&self) -> Option<usize> {
        match self {
            Self::Parse { line, .. }
            | Self::NonFinite { line, .. }
            | Self::DuplicateTimestamp { line, .. }
            | Self::MissingPose { line, .. }
            | Self::MissingImage { line, .. } => Some(*line),
            Self::UnknownFormat { line, .. } if *line > 0 => Some(*line),
            _ => None,
        }
    }

    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn parse(
        path: impl Into<PathBuf>,
        line: usize,
        expected: impl Into<String>,
        found: &str,
    ) -> Self {
        Self::Parse {
            path: path.into(),
            line,
            expected: expected.into(),
            found: shorten(found),
        }
    }

    pub(crate) fn invalid(what: impl Into<String>) -> Self {
        Self::InvalidArgument { what: what.into() }
    }
}

fn shorten(s: &str) -> String {
    const MAX: usize = 60;
    if s.chars().count() <= MAX {
        s.to_owned()
    } else {
        let head: String = s.chars().take(MAX).collect();
        format!("{head}...")
    }
}

/// A timestamp for a message: microseconds at most (the datasets' tolerance), no trailing
/// zeros, so `0.1 + 0.2` shows as `0.3` and a Unix time keeps its digits.
fn seconds(t: f64) -> String {
    let s = format!("{t:.6}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, source } => {
                write!(f, "{}: {source}", path.display())?;
                // A dataset folder is opened by its `dataset.toml`: say so when it is missing.
                let toml = path.file_name().is_some_and(|n| n == "dataset.toml");
                if toml && source.kind() == std::io::ErrorKind::NotFound {
                    let folder = path.parent().unwrap_or(path);
                    write!(
                        f,
                        "; {} is not a dataset folder (write one with `floor synth` or `floor \
                         import`)",
                        folder.display()
                    )?;
                }
                Ok(())
            }
            Self::Parse {
                path,
                line,
                expected,
                found,
            } => {
                write!(f, "{}:{line}: expected {expected}, ", path.display())?;
                if found.is_empty() {
                    f.write_str("found nothing")
                } else {
                    write!(f, "found {found:?}")
                }
            }
            Self::NonFinite { path, line, field } => write!(
                f,
                "{}:{line}: field `{field}` must be a finite number",
                path.display()
            ),
            Self::DuplicateTimestamp {
                path,
                line,
                first_line,
                timestamp,
            } => write!(
                f,
                "{}:{line}: timestamp {} s repeats line {first_line} (timestamps must differ by more than 1e-6 s)",
                path.display(),
                seconds(*timestamp)
            ),
            Self::MissingPose {
                path,
                line,
                timestamp,
            } => write!(
                f,
                "{}:{line}: image at timestamp {} s has no pose in groundtruth.tum (a map set needs one for every image, within 1e-6 s)",
                path.display(),
                seconds(*timestamp)
            ),
            Self::MissingImage { path, line, image } => write!(
                f,
                "{}:{line}: image file {image:?} does not exist (paths are relative to the dataset folder)",
                path.display()
            ),
            Self::UnknownFormat { path, line, found } => {
                if *line > 0 {
                    write!(f, "{}:{line}: ", path.display())?;
                } else {
                    write!(f, "{}: ", path.display())?;
                }
                write!(
                    f,
                    "unknown dataset format {found:?}, expected \"{}\"",
                    crate::dataset::FORMAT
                )
            }
            Self::Image { path, reason } => {
                write!(f, "{}: not a readable image: {reason}", path.display())
            }
            Self::ImageSize {
                path,
                expected,
                found,
            } => write!(
                f,
                "{}: image is {}x{} px, not the camera's {}x{} px (every frame must have its \
                 camera's size; a dataset's camera is in its dataset.toml)",
                path.display(),
                found.0,
                found.1,
                expected.0,
                expected.1
            ),
            Self::ImageTooLarge { path, found, limit } => write!(
                f,
                "{}: image header says {}x{} px, more than the {}x{} px accepted; not decoded \
                 (is it the right file?)",
                path.display(),
                found.0,
                found.1,
                limit.0,
                limit.1
            ),
            Self::UnlistedImages {
                path,
                listed,
                found,
                example,
            } => write!(
                f,
                "{}: holds {found} images but images.csv lists {listed} of them ({example} is \
                 not listed): the folder mixes two writes, e.g. an interrupted older `floor \
                 synth` or `floor import`; write the dataset again into an empty folder",
                path.display()
            ),
            Self::NotADatasetFolder { path, entry } => write!(
                f,
                "{}: holds {entry:?}, which is not part of a dataset folder; a dataset is \
                 written by replacing its folder whole, so choose a new or empty folder (or \
                 move {entry:?} out)",
                path.display()
            ),
            Self::FloorTooSmall {
                path,
                needed,
                available,
            } => {
                if let Some(p) = path {
                    write!(f, "{}: ", p.display())?;
                }
                write!(
                    f,
                    "floor covers x {:.4}..{:.4} m, y {:.4}..{:.4} m but x {:.4}..{:.4} m, y {:.4}..{:.4} m is needed (area plus the camera footprint at any yaw)",
                    available[0],
                    available[2],
                    available[1],
                    available[3],
                    needed[0],
                    needed[2],
                    needed[1],
                    needed[3]
                )
            }
            Self::InvalidArgument { what } => f.write_str(what),
            Self::OpenCv { operation, message } => write!(f, "OpenCV: {operation}: {message}"),
            Self::Calibration { path, reason } => match path {
                Some(p) => write!(f, "{}: calibration: {reason}", p.display()),
                None => write!(f, "calibration: {reason}"),
            },
        }
    }
}

impl std::error::Error for DataError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

impl From<floor_graph::CameraError> for DataError {
    fn from(e: floor_graph::CameraError) -> Self {
        Self::invalid(format!("camera: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_file_and_what_to_do() {
        let missing = DataError::io(
            "data/map/dataset.toml",
            std::io::Error::from(std::io::ErrorKind::NotFound),
        );
        let text = missing.to_string();
        assert!(text.starts_with("data/map/dataset.toml: "), "{text}");
        assert!(text.contains("data/map is not a dataset folder"), "{text}");
        assert!(text.contains("`floor synth`"), "{text}");
        let other = DataError::io(
            "data/map/images.csv",
            std::io::Error::from(std::io::ErrorKind::NotFound),
        );
        assert!(!other.to_string().contains("dataset folder"), "{other}");
        let end = DataError::parse("database.txt", 3, "a line of 9 numbers", "");
        assert_eq!(
            end.to_string(),
            "database.txt:3: expected a line of 9 numbers, found nothing"
        );
        let twice = DataError::DuplicateTimestamp {
            path: "images.csv".into(),
            line: 4,
            first_line: 2,
            timestamp: 0.1 + 0.2,
        };
        assert!(twice.to_string().contains("timestamp 0.3 s"), "{twice}");
        assert_eq!(
            DataError::invalid("photo is empty").to_string(),
            "photo is empty"
        );
    }
}
