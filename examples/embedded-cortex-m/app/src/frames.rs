//! The query-frame file (`.fqry`): its field table, the checked view ([`Frames`]) and the
//! writer ([`FramesRepr`]), in one place.
//!
//! The section container of floor-loc's other files (floor-graph's `container`: magic, major
//! and minor version, a section table with CRC-32C per section), magic `FQRY`, major 1:
//!
//! ```text
//! INFO  16 bytes      frames u32, width u32, height u32, nodes u32 (most keypoints per frame)
//! OFFS  4 (frames+1)  keypoint offsets u32: frame i owns keypoints OFFS[i]..OFFS[i+1];
//!                     OFFS[0] = 0, non-decreasing, each frame at most `nodes` keypoints
//! KPTS  12 total      per keypoint: x f32, y f32, response f32 (pixels; detector strength)
//! DESC  128 total     per keypoint: the 128-byte SIFT descriptor
//! true  24 frames     optional: the true camera pose per frame, x y yaw as f64 (m, rad)
//! ```
//!
//! `total` is `OFFS[frames]`; every other size derives from `frames` and `total`. All numbers
//! are little-endian, read and written with floor-graph's `wire`.

use core::fmt;

use floor_graph::container::{Container, ContainerError, Format, Tag, Writer, encoded_len};
use floor_graph::wire::{Array, Cursor, CursorMut, Short};
use floor_graph::{DESCRIPTOR_LEN, Descriptor, GraphError, ImageSize, Keypoint};

use crate::N;

/// The container format of `.fqry`.
pub const FORMAT: Format = Format {
    magic: *b"FQRY",
    major: 1,
    max_sections: 8,
};

/// Section tags.
pub mod tag {
    use super::Tag;
    /// Counts and image size.
    pub const INFO: Tag = Tag(*b"INFO");
    /// Per-frame keypoint offsets.
    pub const OFFS: Tag = Tag(*b"OFFS");
    /// Keypoint positions and strengths.
    pub const KPTS: Tag = Tag(*b"KPTS");
    /// Descriptors.
    pub const DESC: Tag = Tag(*b"DESC");
    /// True poses (optional).
    pub const TRUE: Tag = Tag(*b"true");
}

/// The fields of `INFO`.
mod field {
    use floor_graph::wire::Field;

    pub const FRAMES: Field<u32> = Field::new("frames", 0);
    pub const WIDTH: Field<u32> = Field::new("width", 4);
    pub const HEIGHT: Field<u32> = Field::new("height", 8);
    pub const NODES: Field<u32> = Field::new("nodes", 12);
    pub const INFO_LEN: usize = NODES.end();
}

/// `x, y, response`, `f32` each.
const KEYPOINT_LEN: usize = 12;
/// `x, y, yaw`, `f64` each.
const POSE_LEN: usize = 24;

/// Why the frame file, or a frame, was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum FramesError {
    /// The container is damaged.
    Container(ContainerError),
    /// A section has the wrong length for the counts.
    SectionLength {
        /// The section.
        tag: Tag,
    },
    /// A field runs past the end of its section (the length checks make this unreachable
    /// for a file; it names the field rather than reading a default).
    Truncated {
        /// The section.
        tag: Tag,
        /// The field, where it lies and the section's length.
        short: Short,
    },
    /// Offsets do not start at 0, decrease, or give a frame more than `nodes` keypoints.
    BadOffsets {
        /// The frame.
        frame: usize,
    },
    /// `nodes` is above the firmware's capacity `N`.
    TooManyNodes {
        /// `nodes` in the file.
        nodes: usize,
    },
    /// The frame does not make a graph.
    Graph(GraphError),
}

impl FramesError {
    /// A field of section `tag` past its end.
    fn short(tag: Tag) -> impl Fn(Short) -> Self {
        move |short| Self::Truncated { tag, short }
    }
}

impl From<ContainerError> for FramesError {
    fn from(e: ContainerError) -> Self {
        Self::Container(e)
    }
}

impl fmt::Display for FramesError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Container(e) => write!(f, "frame file: {e}"),
            Self::SectionLength { tag } => write!(f, "frame file: section {tag} has a bad length"),
            Self::Truncated { tag, short } => {
                write!(f, "frame file: section {tag} truncated: {short}")
            }
            Self::BadOffsets { frame } => write!(f, "frame file: bad offsets at frame {frame}"),
            Self::TooManyNodes { nodes } => {
                write!(f, "frame file: {nodes} nodes per frame, capacity {N}")
            }
            Self::Graph(e) => write!(f, "frame: {e}"),
        }
    }
}

impl core::error::Error for FramesError {}

/// A checked, zero-copy view of a `.fqry` file.
#[derive(Clone, Copy, Debug)]
pub struct Frames<'a> {
    frames: usize,
    image: ImageSize,
    offsets: Array<'a, u32>,
    /// `x, y, response` per keypoint.
    keypoints: Array<'a, f32>,
    descriptors: &'a [u8],
    /// `x, y, yaw` per frame.
    truth: Option<Array<'a, f64>>,
}

/// `body` as `count` values of `T`, if that is its length (`None`: another length).
fn table<'a, T: floor_graph::wire::Value>(
    tag: Tag,
    field: &'static str,
    body: &'a [u8],
    count: Option<usize>,
) -> Result<Array<'a, T>, FramesError> {
    let count = count.filter(|&n| n.checked_mul(T::WIDTH) == Some(body.len()));
    let count = count.ok_or(FramesError::SectionLength { tag })?;
    Cursor::new(body)
        .array(field, count)
        .map_err(FramesError::short(tag))
}

impl<'a> Frames<'a> {
    /// Checks the container, the counts and every offset, so no accessor can fail later.
    ///
    /// # Errors
    /// The first problem found.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, FramesError> {
        let c = Container::parse(bytes, &FORMAT)?;
        c.refuse_unknown_required(&[tag::INFO, tag::OFFS, tag::KPTS, tag::DESC])?;
        let info = c.require(tag::INFO)?;
        if info.len() != field::INFO_LEN {
            return Err(FramesError::SectionLength { tag: tag::INFO });
        }
        let short = FramesError::short(tag::INFO);
        let frames = field::FRAMES.get(info).map_err(&short)? as usize;
        let width = field::WIDTH.get(info).map_err(&short)?;
        let height = field::HEIGHT.get(info).map_err(&short)?;
        let nodes = field::NODES.get(info).map_err(&short)? as usize;
        if nodes > N {
            return Err(FramesError::TooManyNodes { nodes });
        }
        let offsets = table::<u32>(
            tag::OFFS,
            "keypoint offsets",
            c.require(tag::OFFS)?,
            frames.checked_add(1),
        )?;
        let mut previous = 0;
        for (i, o) in offsets.iter().enumerate() {
            let o = o as usize;
            let bad = if i == 0 {
                o != 0
            } else {
                o < previous || o - previous > nodes
            };
            if bad {
                return Err(FramesError::BadOffsets { frame: i });
            }
            previous = o;
        }
        let total = previous;
        let keypoints = table::<f32>(
            tag::KPTS,
            "keypoints",
            c.require(tag::KPTS)?,
            total.checked_mul(3),
        )?;
        let descriptors = c.require(tag::DESC)?;
        if Some(descriptors.len()) != total.checked_mul(DESCRIPTOR_LEN) {
            return Err(FramesError::SectionLength { tag: tag::DESC });
        }
        let truth = match c.section(tag::TRUE) {
            Some(t) => Some(table::<f64>(
                tag::TRUE,
                "true poses",
                t,
                frames.checked_mul(3),
            )?),
            None => None,
        };
        Ok(Self {
            frames,
            image: ImageSize::new(width, height),
            offsets,
            keypoints,
            descriptors,
            truth,
        })
    }

    /// Number of frames.
    pub const fn len(&self) -> usize {
        self.frames
    }

    /// Whether there are no frames.
    pub const fn is_empty(&self) -> bool {
        self.frames == 0
    }

    /// Image size of every frame.
    pub const fn image(&self) -> ImageSize {
        self.image
    }

    /// The true camera pose of frame `i`, if the file has them.
    pub fn truth(&self, i: usize) -> Option<[f64; 3]> {
        let t = self.truth?.slice(i.checked_mul(3)?, 3)?;
        Some([t.get(0)?, t.get(1)?, t.get(2)?])
    }

    /// The keypoint range of frame `i` in the file.
    fn range(&self, i: usize) -> Option<(usize, usize)> {
        let start = self.offsets.get(i)? as usize;
        let end = self.offsets.get(i.checked_add(1)?)? as usize;
        let count = end.checked_sub(start)?.min(N);
        Some((start, count))
    }

    /// Decodes the keypoints of frame `i` into `keypoints`; returns their count.
    pub fn decode(&self, i: usize, keypoints: &mut [Keypoint; N]) -> Option<usize> {
        let (start, count) = self.range(i)?;
        let mut values = self
            .keypoints
            .slice(start.checked_mul(3)?, count * 3)?
            .iter();
        for slot in keypoints.iter_mut().take(count) {
            let (x, y, r) = (values.next()?, values.next()?, values.next()?);
            *slot = Keypoint::at(x, y, r);
        }
        Some(count)
    }

    /// The descriptors of frame `i`, zero-copy: the file's bytes seen as descriptors.
    pub fn descriptors(&self, i: usize) -> Option<&'a [Descriptor]> {
        let (start, count) = self.range(i)?;
        let bytes = self
            .descriptors
            .get(start * DESCRIPTOR_LEN..(start + count) * DESCRIPTOR_LEN)?;
        // `Descriptor` is `Pod` with alignment 1: any whole number of 128-byte rows casts.
        let descriptors: &[Descriptor] = bytemuck::try_cast_slice(bytes).ok()?;
        (descriptors.len() == count).then_some(descriptors)
    }
}

/// One frame as the host writes it.
#[derive(Clone, Copy, Debug)]
pub struct FrameRepr<'a> {
    /// Keypoints (position and response are stored).
    pub keypoints: &'a [Keypoint],
    /// One descriptor per keypoint.
    pub descriptors: &'a [Descriptor],
    /// The true camera pose, if known (all frames or none).
    pub truth: Option<[f64; 3]>,
}

/// The writer of `.fqry`: knows its length, emits into the caller's buffer.
#[derive(Clone, Copy, Debug)]
pub struct FramesRepr<'a> {
    /// Image size of every frame.
    pub image: ImageSize,
    /// The frames.
    pub frames: &'a [FrameRepr<'a>],
}

impl FramesRepr<'_> {
    fn total(&self) -> usize {
        self.frames.iter().map(|f| f.keypoints.len()).sum()
    }

    fn has_truth(&self) -> bool {
        !self.frames.is_empty() && self.frames.iter().all(|f| f.truth.is_some())
    }

    fn layout(&self) -> ([(Tag, usize); 5], usize) {
        let total = self.total();
        let layout = [
            (tag::INFO, field::INFO_LEN),
            (tag::OFFS, 4 * (self.frames.len() + 1)),
            (tag::KPTS, KEYPOINT_LEN * total),
            (tag::DESC, DESCRIPTOR_LEN * total),
            (tag::TRUE, POSE_LEN * self.frames.len()),
        ];
        (layout, if self.has_truth() { 5 } else { 4 })
    }

    /// Bytes [`emit`](Self::emit) writes.
    ///
    /// # Errors
    /// [`ContainerError::TooLarge`] past the format's 32-bit offsets.
    pub fn buffer_len(&self) -> Result<usize, ContainerError> {
        let (layout, n) = self.layout();
        encoded_len(layout[..n].iter().map(|l| l.1))
    }

    /// Writes the file into `out`, which must be exactly [`buffer_len`](Self::buffer_len) long.
    ///
    /// # Errors
    /// [`FramesError::BadOffsets`] for a frame with more than `N` keypoints or unequal slices,
    /// container errors for a wrong buffer length.
    pub fn emit(&self, out: &mut [u8]) -> Result<(), FramesError> {
        for (i, f) in self.frames.iter().enumerate() {
            if f.keypoints.len() > N || f.keypoints.len() != f.descriptors.len() {
                return Err(FramesError::BadOffsets { frame: i });
            }
        }
        let (layout, n) = self.layout();
        let mut w = Writer::new(out, &FORMAT, 0, &layout[..n])?;
        // Each section in turn, through a cursor over its body.
        let mut section =
            |i: usize, emit: &mut dyn FnMut(&mut CursorMut<'_>) -> Result<(), Short>| {
                let (tag, _) = layout[i];
                let body = w
                    .body_mut(i)
                    .ok_or(ContainerError::MissingSection { tag })?;
                emit(&mut CursorMut::new(body)).map_err(FramesError::short(tag))
            };
        let frames = self.frames;
        section(0, &mut |c| {
            c.put("frames", frames.len() as u32)?;
            c.put("width", self.image.width)?;
            c.put("height", self.image.height)?;
            c.put("nodes", N as u32)
        })?;
        section(1, &mut |c| {
            c.put("keypoint offsets", 0u32)?;
            let mut k = 0;
            for f in frames {
                k += f.keypoints.len();
                c.put("keypoint offsets", k as u32)?;
            }
            Ok(())
        })?;
        section(2, &mut |c| {
            let keypoints = frames.iter().flat_map(|f| f.keypoints);
            c.put_all("keypoints", keypoints.flat_map(|k| [k.x, k.y, k.response]))
        })?;
        section(3, &mut |c| {
            let descriptors = frames.iter().flat_map(|f| f.descriptors);
            c.put_all("descriptors", descriptors.map(|d| d.0))
        })?;
        if n == 5 {
            section(4, &mut |c| {
                c.put_all(
                    "true poses",
                    frames.iter().filter_map(|f| f.truth).flatten(),
                )
            })?;
        }
        w.finish();
        Ok(())
    }

    /// The file as a new vector.
    ///
    /// # Errors
    /// As [`emit`](Self::emit).
    #[cfg(feature = "alloc")]
    pub fn to_vec(&self) -> Result<alloc::vec::Vec<u8>, FramesError> {
        let mut out = alloc::vec![0; self.buffer_len()?];
        self.emit(&mut out)?;
        Ok(out)
    }
}
