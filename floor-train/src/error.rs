//! The one error type of the trainer.

use std::fmt;

/// What went wrong while preparing data, training or writing the model.
#[derive(Debug)]
#[non_exhaustive]
pub enum TrainError {
    /// Reading a dataset or an image failed.
    Io(floor_io::DataError),
    /// A file of the trainer (feature cache, log, weights) could not be read or written.
    File {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// SIFT refused an image.
    Features(floor_features::SiftError),
    /// A graph could not be built (too few keypoints, bad edge-weight parameters).
    Graph(floor_graph::GraphError),
    /// The weights file writer or the encoder refused the model.
    Gcn(floor_gcn::EmbedError),
    /// The model configuration is invalid.
    Format(floor_gcn::FormatError),
    /// A bad option or an unusable dataset; the message says which.
    Invalid(String),
}

impl TrainError {
    pub(crate) fn invalid(msg: impl Into<String>) -> Self {
        Self::Invalid(msg.into())
    }

    pub(crate) fn file(path: &std::path::Path, source: std::io::Error) -> Self {
        Self::File {
            path: path.to_path_buf(),
            source,
        }
    }
}

impl fmt::Display for TrainError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io(e) => write!(f, "dataset: {e}"),
            Self::File { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Features(e) => write!(f, "SIFT: {e}"),
            Self::Graph(e) => write!(f, "graph: {e}"),
            Self::Gcn(e) => write!(f, "encoder: {e}"),
            Self::Format(e) => write!(f, "model: {e}"),
            Self::Invalid(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for TrainError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io(e) => Some(e),
            Self::File { source, .. } => Some(source),
            _ => None,
        }
    }
}

impl From<floor_io::DataError> for TrainError {
    fn from(e: floor_io::DataError) -> Self {
        Self::Io(e)
    }
}
impl From<floor_features::SiftError> for TrainError {
    fn from(e: floor_features::SiftError) -> Self {
        Self::Features(e)
    }
}
impl From<floor_graph::GraphError> for TrainError {
    fn from(e: floor_graph::GraphError) -> Self {
        Self::Graph(e)
    }
}
impl From<floor_gcn::EmbedError> for TrainError {
    fn from(e: floor_gcn::EmbedError) -> Self {
        Self::Gcn(e)
    }
}
impl From<floor_gcn::FormatError> for TrainError {
    fn from(e: floor_gcn::FormatError) -> Self {
        Self::Format(e)
    }
}
