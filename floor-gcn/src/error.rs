//! Errors of the weights file and of the encoder.

use core::fmt;

use floor_graph::GraphError;
pub use floor_graph::container::{ContainerError, Tag};
use floor_graph::wire::Short;

/// The sections of a `.fgcn` file, as [`Tag`]s.
///
/// As in PNG, a tag whose first byte is an ASCII capital letter names a *required* section (a
/// reader that does not know it must refuse the file); any other first byte names an
/// *optional* one (a reader that does not know it skips it).
pub mod tag {
    use super::Tag;

    /// The model configuration section.
    pub const CONF: Tag = Tag(*b"CONF");
    /// The f32 tensor section.
    pub const TENS: Tag = Tag(*b"TENS");
}

/// Why a `.fgcn` file (or a model description to be written as one) was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum FormatError {
    /// The container (floor-graph's header, section table, CRCs, sizes, output buffer) is
    /// damaged, of another kind or refused by the writer: truncated, bad magic, unsupported
    /// version, section count, header or section CRC, section bounds, trailing bytes,
    /// duplicate, unknown required or missing section, too large, buffer length.
    Container(ContainerError),
    /// A section's length differs from the one its defining field implies.
    SectionLength {
        /// The section.
        tag: Tag,
        /// Length implied by the configuration.
        expected: usize,
        /// Length found.
        found: usize,
    },
    /// A field holds a value out of range or inconsistent with another field.
    BadField {
        /// The section holding the field.
        section: Tag,
        /// The field's name, as in the format table of the crate docs.
        field: &'static str,
    },
    /// A field runs past the end of its section (or, writing, of the buffer laid out for it).
    Truncated {
        /// The section holding the field.
        section: Tag,
        /// The field, where it lies and the section's length.
        short: Short,
    },
    /// A tensor value is NaN or infinite.
    NonFiniteTensor {
        /// Index of the value in the tensor section, in f32 units.
        index: usize,
    },
    /// The writer was given a tensor slice of the wrong length.
    TensorLength {
        /// f32 values the configuration needs.
        expected: usize,
        /// f32 values given.
        found: usize,
    },
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Container(e) => write!(f, "weights file: {e}"),
            Self::SectionLength {
                tag,
                expected,
                found,
            } => write!(
                f,
                "weights file: section {tag}: {found} bytes, the configuration implies {expected}"
            ),
            Self::BadField { section, field } => {
                write!(
                    f,
                    "weights file: section {section}: field `{field}` out of range or inconsistent"
                )
            }
            Self::Truncated { section, short } => {
                write!(f, "weights file: section {section} truncated: {short}")
            }
            Self::NonFiniteTensor { index } => {
                write!(f, "weights file: section TENS: value {index} is not finite")
            }
            Self::TensorLength { expected, found } => write!(
                f,
                "{found} tensor values given, the configuration needs {expected}"
            ),
        }
    }
}

impl core::error::Error for FormatError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Container(e) => Some(e),
            Self::Truncated { short, .. } => Some(short),
            _ => None,
        }
    }
}

impl From<ContainerError> for FormatError {
    fn from(e: ContainerError) -> Self {
        Self::Container(e)
    }
}

/// Why [`embed`](crate::embed) failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum EmbedError {
    /// A layer's output is wider than the scratch's `W`.
    LayerTooWide {
        /// The layer, counted from 1.
        layer: usize,
        /// Its output width.
        width: usize,
        /// The scratch width `W`.
        capacity: usize,
    },
    /// The graph layer refused the adjacency or a feature matrix.
    Graph(GraphError),
    /// The embedding came out NaN or infinite (weights so large that a value overflowed).
    NonFinite,
}

impl fmt::Display for EmbedError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::LayerTooWide {
                layer,
                width,
                capacity,
            } => write!(
                f,
                "layer {layer} is {width} wide, the scratch holds {capacity} columns"
            ),
            Self::Graph(e) => write!(f, "graph: {e}"),
            Self::NonFinite => f.write_str("the embedding is not finite (overflow)"),
        }
    }
}

impl core::error::Error for EmbedError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Graph(e) => Some(e),
            _ => None,
        }
    }
}

impl From<GraphError> for EmbedError {
    fn from(e: GraphError) -> Self {
        Self::Graph(e)
    }
}
