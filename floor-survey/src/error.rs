//! The survey's one error type.

use core::fmt;

/// Why a survey could not be solved.
#[derive(Debug)]
#[non_exhaustive]
pub enum SurveyError {
    /// A dataset file or image could not be read; the inner error names the file.
    Io(floor_io::DataError),
    /// A configuration field is out of range.
    BadConfig(&'static str),
    /// Fewer than two frames were given.
    TooFewFrames {
        /// Frames given.
        found: usize,
    },
    /// No two frames could be registered with each other: there is nothing to adjust.
    NothingRegistered {
        /// Frames given.
        frames: usize,
    },
    /// The sparse normal equations could not be factorised (a disconnected or degenerate
    /// problem that the pipeline should have refused earlier).
    Solver(String),
    /// The adjustment produced a non-finite pose.
    Diverged,
}

impl fmt::Display for SurveyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io(e) => write!(f, "{e}"),
            Self::BadConfig(what) => write!(f, "survey configuration: {what}"),
            Self::TooFewFrames { found } => {
                write!(f, "a survey needs at least 2 frames, found {found}")
            }
            Self::NothingRegistered { frames } => write!(
                f,
                "none of the {frames} survey frames could be registered with another: \
                 the frames do not overlap, or the floor shows too few features"
            ),
            Self::Solver(e) => write!(f, "joint adjustment: {e}"),
            Self::Diverged => write!(f, "joint adjustment diverged (non-finite pose)"),
        }
    }
}

impl std::error::Error for SurveyError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io(e) => Some(e),
            _ => None,
        }
    }
}

impl From<floor_io::DataError> for SurveyError {
    fn from(e: floor_io::DataError) -> Self {
        Self::Io(e)
    }
}
