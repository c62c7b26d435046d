//! `lmrk`: the landmark map. A landmark is one floor feature that several map images saw,
//! merged into one record in floor coordinates: position, orientation, size, how many images
//! saw it, and a PCA code of its mean descriptor. The landmarks are stored cell by cell over
//! a floor grid (tracking reads the cells in view), and a kd-tree over their codes
//! ([`KdTree`], leaves listing landmark indices) serves global relocalization.
//!
//! Layout: a 48-byte header (entries `u32`, code dimensions `u16`, tree depth `u8`, reserved
//! `u8` = 0, cell side `f64` metres, grid origin `x, y` `f64`, columns `u32`, rows `u32`,
//! reserved `u32` = 0), `columns * rows + 1` increasing `u32` offsets (the landmarks of cell
//! `c`, row-major, are `offsets[c]..offsets[c + 1]`), then per landmark in cell order its
//! position in its cell (`u16` pair, `side / 65536`), orientation `u8` (`2 pi / 256` radians,
//! map frame), size `u8` (`2^(v / 16) / 4` pixels of the map camera; 0: unknown), views `u8`,
//! then the
//! codes in cell order, then the tree.

use core::f64::consts::TAU;
use core::ops::Range;

use floor_graph::container::Tag;
use floor_graph::wire::{Array, Cursor};

use crate::MapError;
use crate::fmap::{Len, check_len, check_offsets};
use crate::section::cells::{Grid, MAX_CELLS};
use crate::section::kd::{self, KdTree};

pub(crate) mod field {
    use floor_graph::wire::Field;

    pub const ENTRIES: Field<u32> = Field::new("entries", 0);
    pub const DIMS: Field<u16> = Field::new("code dimensions", 4);
    pub const DEPTH: Field<u8> = Field::new("tree depth", 6);
    pub const RESERVED: Field<u8> = Field::new("reserved", 7);
    pub const SIDE: Field<f64> = Field::new("cell side", 8);
    /// `x, y`: `ORIGIN.nth(0..2)`.
    pub const ORIGIN: Field<f64> = Field::new("origin", 16);
    pub const COLUMNS: Field<u32> = Field::new("columns", 32);
    pub const ROWS: Field<u32> = Field::new("rows", 36);
    pub const RESERVED2: Field<u32> = Field::new("reserved", 40);
    /// Where the offsets start: the header's length (padded to 48).
    pub const OFFSETS: usize = 48;
}

/// Bytes per landmark record: position, orientation, size, views.
const RECORD: usize = 7;
/// Size steps per octave.
const SIZE_STEPS: f32 = 16.0;

/// Section length of `entries` landmarks with `dims`-byte codes in `cells` cells and a tree
/// of `depth`.
pub(crate) fn landmarks_len(entries: usize, dims: usize, cells: usize, depth: u8) -> Option<usize> {
    field::OFFSETS
        .checked_add(cells.checked_add(1)?.checked_mul(4)?)?
        .checked_add(entries.checked_mul(RECORD.checked_add(dims)?)?)?
        .checked_add(kd::indexed_tree_len(entries, depth)?)
}

/// One landmark as the map gives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Landmark {
    /// Floor position `x, y`, metres, map frame.
    pub position: [f64; 2],
    /// Orientation in the map frame, radians in `[0, 2 pi)`: the keypoint's angle in a frame at
    /// `yaw` is `yaw - orientation`.
    pub orientation: f64,
    /// Keypoint size (diameter), pixels of the map camera.
    pub size: f32,
    /// How many map images saw it (saturated at 255).
    pub seen: u8,
}

/// The checked landmarks of a map.
#[derive(Clone, Copy, Debug)]
pub struct Landmarks<'a> {
    offsets: Array<'a, u32>,
    records: &'a [u8],
    codes: &'a [u8],
    tree: KdTree<'a>,
    grid: Grid,
    entries: usize,
    dims: usize,
}

impl<'a> Landmarks<'a> {
    /// Checks `lmrk` against the map's PCA dimensions.
    pub(crate) fn parse(tag: Tag, body: &'a [u8], pca_dims: usize) -> Result<Self, MapError> {
        let bad = |field| MapError::BadField { tag, field };
        check_len(tag, body, Len::AtLeast(field::OFFSETS))?;
        let short = MapError::short(tag);
        let entries = field::ENTRIES.get(body).map_err(&short)? as usize;
        let dims = usize::from(field::DIMS.get(body).map_err(&short)?);
        let depth = field::DEPTH.get(body).map_err(&short)?;
        if dims == 0 || dims > pca_dims {
            return Err(bad("code dimensions (1..=PCA components)"));
        }
        if field::RESERVED.get(body).map_err(&short)? != 0
            || field::RESERVED2.get(body).map_err(&short)? != 0
        {
            return Err(bad("reserved"));
        }
        let side = field::SIDE.get(body).map_err(&short)?;
        if !(side.is_finite() && side > 0.0) {
            return Err(bad("cell side"));
        }
        let origin = [
            field::ORIGIN.nth(0).get(body).map_err(&short)?,
            field::ORIGIN.nth(1).get(body).map_err(&short)?,
        ];
        if !origin.iter().all(|v| v.is_finite()) {
            return Err(bad("origin"));
        }
        let columns = field::COLUMNS.get(body).map_err(&short)? as usize;
        let rows = field::ROWS.get(body).map_err(&short)? as usize;
        let cells = columns
            .checked_mul(rows)
            .filter(|c| (1..=MAX_CELLS).contains(c))
            .ok_or(bad("grid size"))?;
        if !kd::depth_fits(depth, entries) {
            return Err(bad("tree depth"));
        }
        let expected = landmarks_len(entries, dims, cells, depth).ok_or(bad("entries overflow"))?;
        check_len(tag, body, Len::Exactly(expected))?;
        let mut cursor = Cursor::new(body);
        cursor.take("header", field::OFFSETS).map_err(&short)?;
        let offsets = cursor
            .array::<u32>("cell offsets", cells + 1)
            .map_err(&short)?;
        check_offsets(tag, offsets, entries, u32::MAX)?;
        let records = cursor.take("records", entries * RECORD).map_err(&short)?;
        if let Some(index) = records.chunks_exact(RECORD).position(|r| r[6] == 0) {
            return Err(MapError::BadEntry { tag, index });
        }
        let codes = cursor.take("codes", entries * dims).map_err(&short)?;
        let tree = KdTree::read_indexed(tag, &mut cursor, codes, entries, dims, depth)?;
        Ok(Self {
            offsets,
            records,
            codes,
            tree,
            grid: Grid {
                origin,
                side,
                columns,
                rows,
            },
            entries,
            dims,
        })
    }

    /// Number of landmarks.
    pub const fn len(&self) -> usize {
        self.entries
    }
    /// Whether there are none.
    pub const fn is_empty(&self) -> bool {
        self.entries == 0
    }
    /// Code bytes per landmark (the first `dims` PCA components of its mean descriptor).
    pub const fn dims(&self) -> usize {
        self.dims
    }
    /// The kd-tree of the codes; its hits name landmarks.
    pub const fn tree(&self) -> &KdTree<'a> {
        &self.tree
    }
    /// Columns and rows of the floor grid.
    pub const fn grid_size(&self) -> (usize, usize) {
        (self.grid.columns, self.grid.rows)
    }
    /// Side of a grid cell, metres.
    pub const fn cell_side(&self) -> f64 {
        self.grid.side
    }

    /// Column and row ranges of the cells that meet the square `centre +- radius`.
    pub fn cover(&self, centre: [f64; 2], radius: f64) -> Option<([usize; 2], [usize; 2])> {
        self.grid.cover(centre, radius)
    }

    /// The landmarks of cell `(column, row)` (none outside the grid).
    pub fn cell(&self, column: usize, row: usize) -> Range<usize> {
        let (columns, rows) = self.grid_size();
        if column >= columns || row >= rows {
            return 0..0;
        }
        let c = row * columns + column;
        match (self.offsets.get(c), self.offsets.get(c + 1)) {
            (Some(lo), Some(hi)) if lo <= hi => lo as usize..hi as usize,
            _ => 0..0,
        }
    }

    /// Landmark `i` (cell order).
    pub fn get(&self, i: usize) -> Option<Landmark> {
        // The cell of landmark `i`: the last cell starting at or before it.
        let cells = self.offsets.len().checked_sub(1)?;
        let (mut lo, mut hi) = (0usize, cells);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if self.offsets.get(mid)? as usize <= i {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        self.decode(i, lo % self.grid.columns, lo / self.grid.columns)
    }

    /// The landmarks of cell `(column, row)` with their indices.
    pub fn in_cell(
        &self,
        column: usize,
        row: usize,
    ) -> impl Iterator<Item = (usize, Landmark)> + '_ {
        self.cell(column, row)
            .filter_map(move |i| Some((i, self.decode(i, column, row)?)))
    }

    /// Landmark `i`, which lies in cell `(column, row)`.
    #[inline]
    fn decode(&self, i: usize, column: usize, row: usize) -> Option<Landmark> {
        let r = self.records.get(i.checked_mul(RECORD)?..)?.get(..RECORD)?;
        let unit = self.grid.side / 65_536.0;
        let at = |k: usize| f64::from(u16::from_le_bytes([r[k], r[k + 1]]));
        Some(Landmark {
            position: [
                self.grid.origin[0] + self.grid.side * column as f64 + unit * at(0),
                self.grid.origin[1] + self.grid.side * row as f64 + unit * at(2),
            ],
            orientation: f64::from(r[4]) * (TAU / 256.0),
            size: match r[5] {
                0 => 0.0,
                v => libm::exp2f(f32::from(v) / SIZE_STEPS) / 4.0,
            },
            seen: r[6],
        })
    }

    /// The code of landmark `i`.
    #[inline]
    pub fn code(&self, i: usize) -> Option<&'a [u8]> {
        self.codes
            .get(i.checked_mul(self.dims)?..)?
            .get(..self.dims)
    }
}

/// The `lmrk` section (feature `alloc`) of `landmarks` with `codes` (`dims` bytes each) over
/// a grid of cells of `side` metres, with a kd-tree of `depth` over the codes (split `nodes`
/// and the leaf `order` of the landmarks given), or `None` for a grid of more than
/// `MAX_CELLS` cells.
#[cfg(feature = "alloc")]
pub(crate) fn emit(
    landmarks: &[Landmark],
    codes: &[u8],
    dims: usize,
    side: f64,
    tree: (u8, &[[u8; 2]], &[u32]),
) -> Result<alloc::vec::Vec<u8>, MapError> {
    use alloc::vec;
    use alloc::vec::Vec;

    let points: Vec<[f64; 2]> = landmarks.iter().map(|l| l.position).collect();
    let grid = Grid::over(&points, side).ok_or(MapError::BadInput {
        what: "more than 2^24 landmark cells: choose a larger cell side",
        image: 0,
    })?;
    let cell_of = |p: [f64; 2]| {
        let (c, r) = grid.cell_of(p);
        r * grid.columns + c
    };
    // Landmarks in cell order (stable), and where each went.
    let mut order: Vec<u32> = (0..landmarks.len() as u32).collect();
    order.sort_by_key(|&i| cell_of(points[i as usize]));
    let mut rank = vec![0u32; landmarks.len()];
    for (at, &i) in order.iter().enumerate() {
        rank[i as usize] = at as u32;
    }
    let mut offsets = vec![0u32; grid.columns * grid.rows + 1];
    for p in &points {
        offsets[cell_of(*p) + 1] += 1;
    }
    for c in 1..offsets.len() {
        offsets[c] += offsets[c - 1];
    }
    let (depth, nodes, leaves) = tree;
    let mut body = crate::fmap::header(crate::fmap::tag::LMRK, field::OFFSETS, |out| {
        field::ENTRIES.set(out, landmarks.len() as u32)?;
        field::DIMS.set(out, dims as u16)?;
        field::DEPTH.set(out, depth)?;
        field::SIDE.set(out, side)?;
        field::ORIGIN.nth(0).set(out, grid.origin[0])?;
        field::ORIGIN.nth(1).set(out, grid.origin[1])?;
        field::COLUMNS.set(out, grid.columns as u32)?;
        field::ROWS.set(out, grid.rows as u32)
    })?;
    body.extend(offsets.iter().flat_map(|o| o.to_le_bytes()));
    for &i in &order {
        let l = &landmarks[i as usize];
        let (c, r) = grid.cell_of(l.position);
        let corner = [
            grid.origin[0] + side * c as f64,
            grid.origin[1] + side * r as f64,
        ];
        for (p, o) in l.position.iter().zip(corner) {
            let q = libm::round((p - o) / side * 65_536.0).clamp(0.0, 65_535.0);
            body.extend_from_slice(&(q as u16).to_le_bytes());
        }
        let turns = l.orientation / TAU - libm::floor(l.orientation / TAU);
        body.push((libm::round(turns * 256.0) as u32 & 0xff) as u8);
        let steps = libm::log2f((l.size * 4.0).max(1.0)) * SIZE_STEPS;
        body.push(crate::fmap::round(steps).clamp(0.0, 255.0) as u8);
        body.push(l.seen.max(1));
    }
    for &i in &order {
        let i = i as usize;
        body.extend_from_slice(&codes[i * dims..(i + 1) * dims]);
    }
    let leaves: Vec<u32> = leaves.iter().map(|&e| rank[e as usize]).collect();
    kd::emit_indexed(&mut body, nodes, &leaves);
    Ok(body)
}
