//! [`Error`]: why a [`FrameLocalizer`](crate::FrameLocalizer) cannot be made.

use core::fmt;

use floor_db::MapError;
use floor_features::SiftError;
use floor_gcn::FormatError;
use floor_localize::LocalizeError;

use crate::engine::NODE_COUNTS;

/// Why a [`FrameLocalizer`](crate::FrameLocalizer) cannot be made.
#[derive(Debug)]
#[non_exhaustive]
pub enum Error {
    /// The map file is refused (its checks name the section and the field).
    Map(MapError),
    /// The weights file is refused.
    Weights(FormatError),
    /// Map and weights do not belong together, or the configuration does not fit the map.
    Localize(LocalizeError),
    /// The SIFT configuration is refused.
    Sift(SiftError),
    /// A node count this crate is not compiled for.
    Nodes(usize),
    /// The query camera is not the map's.
    Camera(String),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Map(e) => write!(f, "map: {e}"),
            Self::Weights(e) => write!(f, "weights: {e}"),
            Self::Localize(e) => write!(f, "{e}"),
            Self::Sift(e) => write!(f, "SIFT: {e}"),
            Self::Nodes(n) => write!(
                f,
                "{n} graph nodes are not supported; use one of {NODE_COUNTS:?}"
            ),
            Self::Camera(what) => f.write_str(what),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Map(e) => Some(e),
            Self::Weights(e) => Some(e),
            Self::Localize(e) => Some(e),
            Self::Sift(e) => Some(e),
            Self::Nodes(_) | Self::Camera(_) => None,
        }
    }
}
