//! The error type of the localizer.

use core::fmt;

use floor_db::MapError;
use floor_gcn::{EmbedError, FormatError};
use floor_graph::GraphError;
use floor_graph::container::{ContainerError, Tag};
use floor_pose::PoseError;

/// Why a frame could not be localized at all (as opposed to a `failed` [`Fix`](crate::Fix)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum LocalizeError {
    /// The weights file was refused.
    Weights(FormatError),
    /// The map was refused, or a search in it.
    Map(MapError),
    /// The frame's keypoints could not form a graph (too few, off the image, not finite).
    Graph(GraphError),
    /// The encoder refused the graph.
    Embed(EmbedError),
    /// Bad pose-stage input or parameters (a solver that could not decide is a `failed` fix).
    Pose(PoseError),
    /// The frame was taken with another image size than the map's camera.
    CameraMismatch {
        /// Frame width and height.
        frame: (u32, u32),
        /// Map camera width and height.
        map: (u32, u32),
    },
    /// The map's embeddings have another dimension than the model's output.
    DimensionMismatch {
        /// Model output dimension.
        model: usize,
        /// Map embedding dimension.
        map: usize,
    },
    /// The map has no images.
    EmptyMap,
    /// A parameter of the configuration is out of range.
    BadParameter {
        /// The parameter.
        name: &'static str,
    },
    /// `k` is zero or above [`MAX_NEIGHBOURS`](crate::MAX_NEIGHBOURS).
    BadK {
        /// The `k` asked for.
        k: usize,
    },
    /// The graph's capacity is above what the scratch holds, or above
    /// [`MAX_NODES`](crate::MAX_NODES).
    TooManyNodes {
        /// The graph's capacity.
        capacity: usize,
        /// The most the scratch (or the pose stage) takes.
        max: usize,
    },
}

impl fmt::Display for LocalizeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Weights(e) => write!(f, "weights: {e}"),
            Self::Map(e) => write!(f, "{e}"),
            Self::Graph(e) => write!(f, "frame: {e}"),
            Self::Embed(e) => write!(f, "encoder: {e}"),
            Self::Pose(e) => write!(f, "pose stage: {e}"),
            Self::CameraMismatch { frame, map } => write!(
                f,
                "frame is {}x{} pixels, the map's camera {}x{}",
                frame.0, frame.1, map.0, map.1
            ),
            Self::DimensionMismatch { model, map } => write!(
                f,
                "the model gives {model}-value embeddings, the map holds {map}-value ones"
            ),
            Self::EmptyMap => f.write_str("the map has no images"),
            Self::BadParameter { name } => write!(f, "{name} out of range"),
            // `MAX_NEIGHBOURS` is floor-db's `MAX_K`.
            Self::BadK { k } => write!(f, "k = {k} out of range 1..={}", floor_db::MAX_K),
            Self::TooManyNodes { capacity, max } => write!(
                f,
                "a graph of capacity {capacity}, the scratch or the pose stage takes at most {max}"
            ),
        }
    }
}

impl core::error::Error for LocalizeError {}

impl LocalizeError {
    /// The error for a map without the section `tag`.
    pub(crate) const fn missing(tag: Tag) -> Self {
        Self::Map(MapError::Container(ContainerError::MissingSection { tag }))
    }
}

impl From<MapError> for LocalizeError {
    fn from(e: MapError) -> Self {
        Self::Map(e)
    }
}
impl From<GraphError> for LocalizeError {
    fn from(e: GraphError) -> Self {
        Self::Graph(e)
    }
}
impl From<EmbedError> for LocalizeError {
    fn from(e: EmbedError) -> Self {
        Self::Embed(e)
    }
}
impl From<FormatError> for LocalizeError {
    fn from(e: FormatError) -> Self {
        Self::Weights(e)
    }
}
