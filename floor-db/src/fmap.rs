//! The `.fmap` container format, its section tags, and what every section module shares: the
//! embedding quantization, the section length check, and the views of tables and of tables
//! of lists. Imports no other module of the crate but [`error`](crate::error).

use floor_graph::container::{Format, Tag};
use floor_graph::wire::{Array, Cursor, Short, Value};

use crate::MapError;

/// The container format of map files: magic `FMAP`, major version 1.
pub const FORMAT: Format = Format {
    magic: *b"FMAP",
    major: 1,
    max_sections: 32,
};
/// The minor version this crate writes. Any minor of major 1 is read; a minor bump only adds
/// optional sections.
///
/// Minor 1 adds the optional sections `pcab`, `vidx`, `cell` and `ivfl`, and the
/// alternative `KCOD` to `DESC` (compressed keypoint descriptors; a reader of minor 0 refuses
/// such a file as having an unknown required section, as it must).
///
/// Minor 2 writes the inverted file as `ivfq` (per-list, per-dimension residual codes)
/// instead of `ivfl`; `ivfl` sections of minor 1 files are still read.
///
/// Minor 3 adds the optional landmark map `lmrk`.
pub const VERSION_MINOR: u16 = 3;

/// Section tags of the map file.
pub mod tag {
    use floor_graph::container::Tag;

    /// Counts, embedding layout, model identity (the single source of every size).
    pub const INFO: Tag = Tag(*b"INFO");
    /// The camera the map was recorded with.
    pub const CAMR: Tag = Tag(*b"CAMR");
    /// One camera pose per image: `x, y, yaw` as `f64` (metres, radians), map frame.
    pub const POSE: Tag = Tag(*b"POSE");
    /// One quantized embedding per image, `dim` bytes each.
    pub const EMBD: Tag = Tag(*b"EMBD");
    /// `images + 1` increasing `u32` offsets into the keypoint tables.
    pub const KOFF: Tag = Tag(*b"KOFF");
    /// Keypoint positions, `u16` pairs in fixed point (`frac_bits` fractional bits).
    pub const KPTS: Tag = Tag(*b"KPTS");
    /// Keypoint descriptors, 128 bytes each.
    pub const DESC: Tag = Tag(*b"DESC");

    /// Keypoint descriptors as PCA codes instead of `DESC` (compressed storage): a `u16`
    /// code length, a reserved `u16` = 0, then that many bytes per keypoint.
    pub const KCOD: Tag = Tag(*b"KCOD");
    /// Optional: the PCA basis of descriptors (needed by `vidx` and `KCOD`).
    pub const PCAB: Tag = Tag(*b"pcab");
    /// Optional: the descriptor index for feature voting.
    pub const VIDX: Tag = Tag(*b"vidx");
    /// Optional: spatial cells for a pose prior.
    pub const CELL: Tag = Tag(*b"cell");
    /// Optional: the inverted file (coarse quantizer and lists) over the embeddings.
    pub const IVFL: Tag = Tag(*b"ivfl");
    /// Optional (minor 2): the inverted file with per-list, per-dimension residual codes,
    /// written instead of `ivfl`.
    pub const IVFQ: Tag = Tag(*b"ivfq");
    /// Optional (minor 3): the landmarks, one per floor feature that several images saw,
    /// stored by floor cell, with their codes in a kd-tree (needs `pcab`).
    pub const LMRK: Tag = Tag(*b"lmrk");

    /// Every required section this version reads.
    pub const KNOWN: [Tag; 8] = [INFO, CAMR, POSE, EMBD, KOFF, KPTS, DESC, KCOD];
}

/// How embeddings are stored in 8 bits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Quantization {
    /// Symmetric signed: value = `code as i8 * scale` (for L2-normalised or signed outputs).
    SymmetricI8,
    /// Square root: value = `(code * scale)^2`, for non-negative outputs such as softmax,
    /// where most of the mass sits near zero.
    SqrtU8,
}

impl Quantization {
    #[cfg_attr(not(feature = "alloc"), allow(dead_code))]
    pub(crate) const fn code(self) -> u8 {
        match self {
            Self::SymmetricI8 => 0,
            Self::SqrtU8 => 1,
        }
    }

    pub(crate) const fn from_code(c: u8) -> Option<Self> {
        match c {
            0 => Some(Self::SymmetricI8),
            1 => Some(Self::SqrtU8),
            _ => None,
        }
    }

    /// The value a code stands for.
    #[inline(always)]
    pub fn decode(self, code: u8, scale: f32) -> f32 {
        match self {
            Self::SymmetricI8 => f32::from(code as i8) * scale,
            Self::SqrtU8 => {
                let r = f32::from(code) * scale;
                r * r
            }
        }
    }
}

impl MapError {
    /// A field of section `tag` past its end.
    pub(crate) fn short(tag: Tag) -> impl Fn(Short) -> Self {
        move |short| Self::Truncated { tag, short }
    }
}

/// The length a section must have.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Len {
    /// Exactly this many bytes.
    Exactly(usize),
    /// At least this many (a header whose fields give the rest).
    AtLeast(usize),
}

/// Checks the length of section `tag`: [`MapError::SectionLength`] naming the length it must
/// have (the least one for [`Len::AtLeast`]) and the length it has.
pub(crate) fn check_len(tag: Tag, body: &[u8], len: Len) -> Result<(), MapError> {
    let (expected, fits) = match len {
        Len::Exactly(n) => (n, body.len() == n),
        Len::AtLeast(n) => (n, body.len() >= n),
    };
    if fits {
        Ok(())
    } else {
        Err(MapError::SectionLength {
            tag,
            expected,
            found: body.len(),
        })
    }
}

/// Section `tag` of fixed length `N`, as an array (every field of it then reads in bounds).
pub(crate) fn fixed<const N: usize>(tag: Tag, body: &[u8]) -> Result<&[u8; N], MapError> {
    check_len(tag, body, Len::Exactly(N))?;
    body.try_into().map_err(|_| MapError::SectionLength {
        tag,
        expected: N,
        found: body.len(),
    })
}

/// A size computed from the counts in `INFO` (`None`: it overflows `usize`).
pub(crate) fn counted(n: Option<usize>) -> Result<usize, MapError> {
    n.ok_or(MapError::BadField {
        tag: tag::INFO,
        field: "counts overflow",
    })
}

/// The whole of `body`, which must hold `count` values of `T` (`None`: the counts overflow),
/// as an array.
pub(crate) fn table<'a, T: Value>(
    tag: Tag,
    field: &'static str,
    body: &'a [u8],
    count: Option<usize>,
) -> Result<Array<'a, T>, MapError> {
    let count = counted(count)?;
    check_len(
        tag,
        body,
        Len::Exactly(counted(count.checked_mul(T::WIDTH))?),
    )?;
    Cursor::new(body)
        .array(field, count)
        .map_err(MapError::short(tag))
}

/// Checks a table of list offsets into `total` entries: the first is 0, none decreases, each
/// list holds at most `max_list` entries, and the last is `total`. The error names the first
/// offset that breaks a rule ([`MapError::BadEntry`]), or the last one when it falls short.
pub(crate) fn check_offsets(
    tag: Tag,
    offsets: Array<'_, u32>,
    total: usize,
    max_list: u32,
) -> Result<(), MapError> {
    let mut previous = 0u32;
    for (index, o) in offsets.iter().enumerate() {
        let too_long = index > 0 && o.checked_sub(previous).is_some_and(|n| n > max_list);
        if (index == 0 && o != 0) || o < previous || too_long || o as usize > total {
            return Err(MapError::BadEntry { tag, index });
        }
        previous = o;
    }
    if previous as usize != total {
        return Err(MapError::BadEntry {
            tag,
            index: offsets.len().saturating_sub(1),
        });
    }
    Ok(())
}

/// Checks that every image index of `ids` is below `images`.
pub(crate) fn check_images(tag: Tag, ids: Array<'_, u32>, images: usize) -> Result<(), MapError> {
    match ids.iter().position(|i| i as usize >= images) {
        Some(index) => Err(MapError::BadEntry { tag, index }),
        None => Ok(()),
    }
}

/// Entries `offsets[i]..offsets[i + 1]` of `entries`: list `i` of a table of lists (cells,
/// inverted lists); `None` past the end or for decreasing offsets.
pub(crate) fn list<'a>(
    offsets: Array<'a, u32>,
    entries: Array<'a, u32>,
    i: usize,
) -> Option<Array<'a, u32>> {
    let lo = offsets.get(i)? as usize;
    let hi = offsets.get(i.checked_add(1)?)? as usize;
    entries.slice(lo, hi.checked_sub(lo)?)
}

/// A section body (feature `alloc`) starting with a zeroed header of `len` bytes, its fields
/// written by `fill` through the section's field table.
#[cfg(feature = "alloc")]
pub(crate) fn header(
    tag: Tag,
    len: usize,
    fill: impl FnOnce(&mut [u8]) -> Result<(), Short>,
) -> Result<alloc::vec::Vec<u8>, MapError> {
    let mut body = alloc::vec![0; len];
    fill(&mut body).map_err(MapError::short(tag))?;
    Ok(body)
}

/// Rounds half away from zero without libm: exact for `|v| < 2^23`.
#[cfg(feature = "alloc")]
pub(crate) fn round(v: f32) -> f32 {
    if v >= 0.0 {
        (v + 0.5) as i64 as f32
    } else {
        -((-v + 0.5) as i64 as f32)
    }
}
