//! Errors of the weights file and of the encoder.

use core::fmt;

use floor_graph::GraphError;
use floor_graph::container::ContainerError;

/// A four-byte section tag of a `.fgcn` file, such as `CONF`.
///
/// As in PNG, a tag whose first byte is an ASCII capital letter names a *required* section (a
/// reader that does not know it must refuse the file); any other first byte names an
/// *optional* one (a reader that does not know it skips it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Tag(pub [u8; 4]);

impl Tag {
    /// The model configuration section.
    pub const CONF: Self = Self(*b"CONF");
    /// The f32 tensor section.
    pub const TENS: Self = Self(*b"TENS");
    /// The file header and section table (not a section; used to name errors there).
    pub const HEADER: Self = Self(*b"head");

    /// Whether a reader must understand this section to use the file.
    pub const fn is_required(self) -> bool {
        self.0[0].is_ascii_uppercase()
    }
}

impl fmt::Display for Tag {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for &b in &self.0 {
            if b.is_ascii_graphic() {
                write!(f, "{}", char::from(b))?;
            } else {
                write!(f, "\\x{b:02x}")?;
            }
        }
        Ok(())
    }
}

/// Why a `.fgcn` file (or a model description to be written as one) was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum FormatError {
    /// The file ends before its header or section table does.
    Truncated {
        /// Bytes the header and table need.
        needed: usize,
        /// Bytes the file has.
        len: usize,
    },
    /// The file does not start with `FGCN`.
    BadMagic,
    /// The major version is not one this reader understands.
    UnsupportedVersion {
        /// Major version found.
        major: u16,
        /// Minor version found.
        minor: u16,
    },
    /// The section count is zero or above [`MAX_SECTIONS`](crate::MAX_SECTIONS).
    SectionCount {
        /// Count found.
        count: u32,
    },
    /// The CRC-32C of the header and section table does not match.
    HeaderCrc,
    /// A section does not start where the previous one ends, or runs past the end of the
    /// file (sections follow the table back to back and the file ends with the last one).
    SectionBounds {
        /// The section.
        tag: Tag,
    },
    /// The file goes on after its last section.
    TrailingBytes {
        /// Where the last section ends.
        end: usize,
        /// File length.
        len: usize,
    },
    /// A section's CRC-32C does not match its bytes.
    SectionCrc {
        /// The section.
        tag: Tag,
    },
    /// A tag appears twice in the section table.
    DuplicateSection {
        /// The section.
        tag: Tag,
    },
    /// A required section is absent.
    MissingSection {
        /// The section.
        tag: Tag,
    },
    /// A required section that this reader does not know.
    UnknownRequiredSection {
        /// The section.
        tag: Tag,
    },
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
    /// The writer's output buffer is too small.
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        given: usize,
    },
    /// A size does not fit the file's 32-bit fields (or the machine's `usize`).
    TooLarge,
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Truncated { needed, len } => write!(
                f,
                "weights file truncated: {len} bytes, header and section table need {needed}"
            ),
            Self::BadMagic => f.write_str("not a weights file: magic is not FGCN"),
            Self::UnsupportedVersion { major, minor } => {
                write!(f, "weights file version {major}.{minor} is not supported")
            }
            Self::SectionCount { count } => {
                write!(f, "weights file declares {count} sections, out of range")
            }
            Self::HeaderCrc => f.write_str("weights file header or section table CRC mismatch"),
            Self::SectionBounds { tag } => write!(
                f,
                "section {tag}: offset or length does not follow the previous section or runs past the end"
            ),
            Self::TrailingBytes { end, len } => {
                write!(
                    f,
                    "weights file has {len} bytes but its last section ends at {end}"
                )
            }
            Self::SectionCrc { tag } => write!(f, "section {tag}: CRC mismatch"),
            Self::DuplicateSection { tag } => write!(f, "section {tag} appears twice"),
            Self::MissingSection { tag } => write!(f, "required section {tag} is missing"),
            Self::UnknownRequiredSection { tag } => {
                write!(f, "unknown required section {tag}")
            }
            Self::SectionLength {
                tag,
                expected,
                found,
            } => write!(
                f,
                "section {tag}: {found} bytes, the configuration implies {expected}"
            ),
            Self::BadField { section, field } => {
                write!(
                    f,
                    "section {section}: field `{field}` out of range or inconsistent"
                )
            }
            Self::NonFiniteTensor { index } => {
                write!(f, "section TENS: value {index} is not finite")
            }
            Self::TensorLength { expected, found } => write!(
                f,
                "{found} tensor values given, the configuration needs {expected}"
            ),
            Self::BufferTooSmall { needed, given } => {
                write!(f, "output buffer holds {given} bytes, {needed} needed")
            }
            Self::TooLarge => f.write_str("model too large for the weights file format"),
        }
    }
}

impl core::error::Error for FormatError {}

impl From<ContainerError> for FormatError {
    /// The shared container's checks, under this crate's names.
    fn from(e: ContainerError) -> Self {
        let tag = |t: floor_graph::container::Tag| Tag(t.0);
        match e {
            ContainerError::Truncated { needed, len } => Self::Truncated { needed, len },
            ContainerError::BadMagic { .. } => Self::BadMagic,
            ContainerError::UnsupportedVersion { major, minor } => {
                Self::UnsupportedVersion { major, minor }
            }
            ContainerError::SectionCount { count } => Self::SectionCount { count },
            ContainerError::HeaderCrc => Self::HeaderCrc,
            ContainerError::SectionBounds { tag: t } => Self::SectionBounds { tag: tag(t) },
            ContainerError::TrailingBytes { end, len } => Self::TrailingBytes { end, len },
            ContainerError::SectionCrc { tag: t } => Self::SectionCrc { tag: tag(t) },
            ContainerError::DuplicateSection { tag: t } => Self::DuplicateSection { tag: tag(t) },
            ContainerError::UnknownRequiredSection { tag: t } => {
                Self::UnknownRequiredSection { tag: tag(t) }
            }
            ContainerError::MissingSection { tag: t } => Self::MissingSection { tag: tag(t) },
            ContainerError::BufferLength { needed, given } => {
                Self::BufferTooSmall { needed, given }
            }
            _ => Self::TooLarge,
        }
    }
}

/// Why [`embed`](crate::embed) failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Error {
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

impl fmt::Display for Error {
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

impl core::error::Error for Error {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Graph(e) => Some(e),
            _ => None,
        }
    }
}

impl From<GraphError> for Error {
    fn from(e: GraphError) -> Self {
        Self::Graph(e)
    }
}
