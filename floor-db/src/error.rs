//! Errors of the map file and its searches.

use core::fmt;

use floor_graph::container::{ContainerError, Tag};
use floor_graph::wire::Short;

use crate::limits::{MAX_K, MAX_PROBES};

/// Why a map file, or a search in it, was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum MapError {
    /// The container (header, table, CRCs) is damaged or of another kind.
    Container(ContainerError),
    /// A section has the wrong length for the counts in `INFO`.
    SectionLength {
        /// The section.
        tag: Tag,
        /// Bytes expected.
        expected: usize,
        /// Bytes found.
        found: usize,
    },
    /// A field runs past the end of its section. [`Map::parse`](crate::Map::parse) checks
    /// section lengths before it reads fields, so this names a field the length checks
    /// missed rather than a damaged file.
    Truncated {
        /// The section.
        tag: Tag,
        /// The field, where it lies and the section's length.
        short: Short,
    },
    /// A field holds a value out of its range.
    BadField {
        /// The section.
        tag: Tag,
        /// What the field is.
        field: &'static str,
    },
    /// An entry of a table is invalid (a pose not finite, keypoint offsets not increasing).
    BadEntry {
        /// The section.
        tag: Tag,
        /// Index of the entry.
        index: usize,
    },
    /// The map was built with other weights than the ones given.
    ModelMismatch {
        /// Identity the map records.
        map: u64,
        /// Identity of the weights given.
        weights: u64,
    },
    /// The query has another dimension than the map's embeddings, or is not finite.
    BadQuery {
        /// Dimension of the map's embeddings.
        expected: usize,
        /// Dimension of the query.
        found: usize,
    },
    /// `k` is zero or above [`MAX_K`].
    BadK {
        /// The `k` asked for.
        k: usize,
    },
    /// The probe count of an inverted-file search is zero or above
    /// [`MAX_PROBES`].
    BadProbes {
        /// The probes asked for.
        probes: usize,
    },
    /// The builder was given inconsistent input (named field, image index).
    BadInput {
        /// What is wrong.
        what: &'static str,
        /// Index of the image, if one is at fault.
        image: usize,
    },
}

impl From<ContainerError> for MapError {
    fn from(e: ContainerError) -> Self {
        Self::Container(e)
    }
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Container(e) => write!(f, "map file: {e}"),
            Self::SectionLength {
                tag,
                expected,
                found,
            } => {
                write!(
                    f,
                    "map file: section {tag} has {found} bytes, {expected} expected"
                )
            }
            Self::Truncated { tag, short } => {
                write!(f, "map file: section {tag} truncated: {short}")
            }
            Self::BadField { tag, field } => {
                write!(f, "map file: section {tag}: field `{field}` out of range")
            }
            Self::BadEntry { tag, index } => {
                write!(f, "map file: section {tag}: entry {index} invalid")
            }
            Self::ModelMismatch { map, weights } => write!(
                f,
                "the map was built with model {map:016x}, the weights given are {weights:016x}"
            ),
            Self::BadQuery { expected, found } => write!(
                f,
                "query embedding has {found} finite values, the map's embeddings have {expected}"
            ),
            Self::BadK { k } => write!(f, "k = {k} out of range 1..={}", MAX_K),
            Self::BadProbes { probes } => {
                write!(f, "probes = {probes} out of range 1..={}", MAX_PROBES)
            }
            Self::BadInput { what, image } => write!(f, "map builder: image {image}: {what}"),
        }
    }
}

impl core::error::Error for MapError {}
