//! `lmrk` and `lcel`: the landmark map. A landmark is one floor feature that several map
//! images saw, merged into one record in floor coordinates: position, orientation, size, how
//! many images saw it, and a PCA code of its mean descriptor. The codes sit in a kd-tree
//! ([`KdTree`]) for global relocalization, and the landmarks (indexed in the tree's leaf
//! order) are listed by floor cell in `lcel` (the [`Cells`] layout) for tracking.
//!
//! `lmrk` layout: a 32-byte header (entries `u32`, code dimensions `u16`, tree depth `u8`,
//! reserved `u8` = 0, position quantum `f64` metres, origin `x, y` `f64`), the tree (split
//! nodes, codes in leaf order), then per landmark in leaf order: position as `i32` pairs
//! (`origin + quantum * [i, j]`), orientation `u16` (`2 pi / 65536` radians, floor frame),
//! size `u16` (1/64 pixel of the map camera), and the number of images that saw it `u8`.

use core::f64::consts::TAU;

use floor_graph::container::Tag;
use floor_graph::wire::{Array, Cursor};

use crate::MapError;
use crate::fmap::{Len, check_len};
use crate::section::cells::Cells;
use crate::section::kd::{self, KdTree};

pub(crate) mod field {
    use floor_graph::wire::Field;

    pub const ENTRIES: Field<u32> = Field::new("entries", 0);
    pub const DIMS: Field<u16> = Field::new("code dimensions", 4);
    pub const DEPTH: Field<u8> = Field::new("tree depth", 6);
    pub const RESERVED: Field<u8> = Field::new("reserved", 7);
    pub const QUANTUM: Field<f64> = Field::new("position quantum", 8);
    /// `x, y`: `ORIGIN.nth(0..2)`.
    pub const ORIGIN: Field<f64> = Field::new("origin", 16);
    /// Where the tree starts: the header's length.
    pub const TREE: usize = 32;
}

/// Bytes per landmark after its code: position, orientation, size, views.
const RECORD: usize = 8 + 2 + 2 + 1;
/// Size units per pixel.
const SIZE_UNITS: f32 = 64.0;

/// Section length of `entries` landmarks with `dims`-byte codes in a tree of `depth`.
pub(crate) fn landmarks_len(entries: usize, dims: usize, depth: u8) -> Option<usize> {
    field::TREE
        .checked_add(kd::tree_len(entries, dims, depth)?)?
        .checked_add(entries.checked_mul(RECORD)?)
}

/// One landmark as the map stores it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Landmark {
    /// Floor position `x, y`, metres, map frame.
    pub position: [f64; 2],
    /// Orientation in the map frame, radians in `[0, 2 pi)`: the direction of the feature's
    /// dominant gradient as a camera at yaw 0 would measure it (the keypoint's angle is
    /// `yaw - orientation` in a frame at `yaw`).
    pub orientation: f64,
    /// Keypoint size (diameter), pixels of the map camera.
    pub size: f32,
    /// How many map images saw it (saturated at 255).
    pub seen: u8,
}

/// The checked landmarks of a map and their cells.
#[derive(Clone, Copy, Debug)]
pub struct Landmarks<'a> {
    tree: KdTree<'a>,
    positions: Array<'a, i32>,
    orientations: Array<'a, u16>,
    sizes: Array<'a, u16>,
    seen: &'a [u8],
    quantum: f64,
    origin: [f64; 2],
    cells: Cells<'a>,
}

impl<'a> Landmarks<'a> {
    /// Checks `lmrk` against the map's PCA dimensions, and `lcel` (`cells`) against its count.
    pub(crate) fn parse(
        tag: Tag,
        body: &'a [u8],
        cells: (Tag, &'a [u8]),
        pca_dims: usize,
    ) -> Result<Self, MapError> {
        let bad = |field| MapError::BadField { tag, field };
        check_len(tag, body, Len::AtLeast(field::TREE))?;
        let short = MapError::short(tag);
        let entries = field::ENTRIES.get(body).map_err(&short)? as usize;
        let dims = usize::from(field::DIMS.get(body).map_err(&short)?);
        let depth = field::DEPTH.get(body).map_err(&short)?;
        if dims == 0 || dims > pca_dims {
            return Err(bad("code dimensions (1..=PCA components)"));
        }
        if field::RESERVED.get(body).map_err(&short)? != 0 {
            return Err(bad("reserved"));
        }
        let quantum = field::QUANTUM.get(body).map_err(&short)?;
        if !(quantum.is_finite() && quantum > 0.0) {
            return Err(bad("position quantum"));
        }
        let origin = [
            field::ORIGIN.nth(0).get(body).map_err(&short)?,
            field::ORIGIN.nth(1).get(body).map_err(&short)?,
        ];
        if !origin.iter().all(|v| v.is_finite()) {
            return Err(bad("origin"));
        }
        if !kd::depth_fits(depth, entries) {
            return Err(bad("tree depth"));
        }
        let expected = landmarks_len(entries, dims, depth).ok_or(bad("entries overflow"))?;
        check_len(tag, body, Len::Exactly(expected))?;
        let mut cursor = Cursor::new(body);
        cursor.take("header", field::TREE).map_err(&short)?;
        let tree = KdTree::read(tag, &mut cursor, entries, dims, depth)?;
        let positions = cursor
            .array::<i32>("positions", 2 * entries)
            .map_err(&short)?;
        let orientations = cursor
            .array::<u16>("orientations", entries)
            .map_err(&short)?;
        let sizes = cursor.array::<u16>("sizes", entries).map_err(&short)?;
        let seen = cursor.take("views", entries).map_err(&short)?;
        if let Some(index) = seen.iter().position(|&s| s == 0) {
            return Err(MapError::BadEntry { tag, index });
        }
        let (cells_tag, cells_body) = cells;
        let cells = Cells::parse(cells_tag, cells_body, entries)?;
        Ok(Self {
            tree,
            positions,
            orientations,
            sizes,
            seen,
            quantum,
            origin,
            cells,
        })
    }

    /// Number of landmarks.
    pub const fn len(&self) -> usize {
        self.tree.len()
    }
    /// Whether there are none.
    pub const fn is_empty(&self) -> bool {
        self.tree.is_empty()
    }
    /// Code bytes per landmark (the first `dims` PCA components of its mean descriptor).
    pub const fn dims(&self) -> usize {
        self.tree.dims()
    }
    /// The kd-tree of the codes; its entry `e` is landmark `e`.
    pub const fn tree(&self) -> &KdTree<'a> {
        &self.tree
    }
    /// The landmarks by floor cell (`lcel`): entries are landmark indices.
    pub const fn cells(&self) -> &Cells<'a> {
        &self.cells
    }
    /// The position quantum, metres.
    pub const fn quantum(&self) -> f64 {
        self.quantum
    }

    /// Landmark `i`.
    #[inline]
    pub fn get(&self, i: usize) -> Option<Landmark> {
        let x = self.positions.get(i.checked_mul(2)?)?;
        let y = self.positions.get(2 * i + 1)?;
        Some(Landmark {
            position: [
                self.origin[0] + self.quantum * f64::from(x),
                self.origin[1] + self.quantum * f64::from(y),
            ],
            orientation: f64::from(self.orientations.get(i)?) * (TAU / 65_536.0),
            size: f32::from(self.sizes.get(i)?) / SIZE_UNITS,
            seen: *self.seen.get(i)?,
        })
    }

    /// The code of landmark `i`.
    #[inline]
    pub fn code(&self, i: usize) -> Option<&'a [u8]> {
        self.tree.code(i)
    }
}

/// The `lmrk` section (feature `alloc`) of `landmarks` with `codes` (`dims` bytes each), in
/// the leaf `order` of a tree of `depth` with split `nodes`; positions quantized to
/// `quantum` metres from `origin` (the caller checks that they fit in `i32`).
#[cfg(feature = "alloc")]
#[allow(clippy::too_many_arguments)]
pub(crate) fn emit(
    landmarks: &[Landmark],
    codes: &[u8],
    dims: usize,
    depth: u8,
    nodes: &[[u8; 2]],
    order: &[u32],
    quantum: f64,
    origin: [f64; 2],
) -> Result<alloc::vec::Vec<u8>, MapError> {
    let mut body = crate::fmap::header(crate::fmap::tag::LMRK, field::TREE, |out| {
        field::ENTRIES.set(out, landmarks.len() as u32)?;
        field::DIMS.set(out, dims as u16)?;
        field::DEPTH.set(out, depth)?;
        field::QUANTUM.set(out, quantum)?;
        field::ORIGIN.nth(0).set(out, origin[0])?;
        field::ORIGIN.nth(1).set(out, origin[1])
    })?;
    kd::emit(&mut body, nodes, codes, dims, order);
    let sorted = || order.iter().map(|&e| &landmarks[e as usize]);
    for l in sorted() {
        for (p, o) in l.position.iter().zip(origin) {
            let q = libm::round((p - o) / quantum);
            body.extend_from_slice(&(q as i32).to_le_bytes());
        }
    }
    for l in sorted() {
        let turns =
            libm::round((l.orientation / TAU - libm::floor(l.orientation / TAU)) * 65_536.0) as u32;
        body.extend_from_slice(&((turns & 0xffff) as u16).to_le_bytes());
    }
    for l in sorted() {
        let size = crate::fmap::round(l.size * SIZE_UNITS).clamp(0.0, f32::from(u16::MAX)) as u16;
        body.extend_from_slice(&size.to_le_bytes());
    }
    body.extend(sorted().map(|l| l.seen.max(1)));
    Ok(body)
}
