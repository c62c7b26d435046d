//! `cell`: spatial cells, a grid over the mapped area listing, per cell, the images
//! whose pose lies in it, so a pose prior (tracking) looks only at nearby images.
//!
//! Layout: a 40-byte header (origin `x, y` `f64`, cell side `f64`, columns `u32`, rows
//! `u32`, entries `u32`, reserved `u32` = 0), `columns * rows + 1` increasing `u32` offsets
//! (cell `c` is row `c / columns`, column `c % columns`), then `entries` image indices `u32`.

use floor_graph::container::Tag;
use floor_graph::wire::{Array, Cursor};

use crate::MapError;
use crate::fmap::{Len, check_images, check_len, check_offsets, list};

/// Most cells a grid may have.
pub(crate) const MAX_CELLS: usize = 1 << 24;

pub(crate) mod field {
    use floor_graph::wire::Field;

    /// `x, y`: `ORIGIN.nth(0..2)`.
    pub const ORIGIN: Field<f64> = Field::new("origin", 0);
    pub const SIDE: Field<f64> = Field::new("cell side", 16);
    pub const COLUMNS: Field<u32> = Field::new("columns", 24);
    pub const ROWS: Field<u32> = Field::new("rows", 28);
    pub const ENTRIES: Field<u32> = Field::new("entries", 32);
    pub const RESERVED: Field<u32> = Field::new("reserved", 36);
    /// Where the offsets start: the header's length.
    pub const OFFSETS: usize = RESERVED.end();
}

/// Section length of a grid of `cells` cells listing `entries` images.
pub(crate) fn cells_len(cells: usize, entries: usize) -> Option<usize> {
    field::OFFSETS
        .checked_add(cells.checked_add(1)?.checked_mul(4)?)?
        .checked_add(entries.checked_mul(4)?)
}

/// The checked spatial cells of a map.
#[derive(Clone, Copy, Debug)]
pub struct Cells<'a> {
    offsets: Array<'a, u32>,
    images: Array<'a, u32>,
    origin: [f64; 2],
    side: f64,
    columns: usize,
    rows: usize,
}

impl<'a> Cells<'a> {
    pub(crate) fn parse(tag: Tag, body: &'a [u8], images: usize) -> Result<Self, MapError> {
        let bad = |field| MapError::BadField { tag, field };
        check_len(tag, body, Len::AtLeast(field::OFFSETS))?;
        let short = MapError::short(tag);
        let origin = [
            field::ORIGIN.nth(0).get(body).map_err(&short)?,
            field::ORIGIN.nth(1).get(body).map_err(&short)?,
        ];
        let side = field::SIDE.get(body).map_err(&short)?;
        if !origin.iter().all(|v| v.is_finite()) {
            return Err(bad("origin"));
        }
        if !(side.is_finite() && side > 0.0) {
            return Err(bad("cell side"));
        }
        let columns = field::COLUMNS.get(body).map_err(&short)? as usize;
        let rows = field::ROWS.get(body).map_err(&short)? as usize;
        let cells = columns
            .checked_mul(rows)
            .filter(|c| (1..=MAX_CELLS).contains(c));
        let cells = cells.ok_or(bad("grid size"))?;
        if field::RESERVED.get(body).map_err(&short)? != 0 {
            return Err(bad("reserved"));
        }
        let entries = field::ENTRIES.get(body).map_err(&short)? as usize;
        let expected = cells_len(cells, entries).ok_or(bad("entries overflow"))?;
        check_len(tag, body, Len::Exactly(expected))?;
        let mut cursor = Cursor::new(body);
        cursor.take("header", field::OFFSETS).map_err(&short)?;
        let offsets = cursor
            .array::<u32>("cell offsets", cells + 1)
            .map_err(&short)?;
        let ids = cursor
            .array::<u32>("image indices", entries)
            .map_err(&short)?;
        check_offsets(tag, offsets, entries, u32::MAX)?;
        check_images(tag, ids, images)?;
        Ok(Self {
            offsets,
            images: ids,
            origin,
            side,
            columns,
            rows,
        })
    }

    /// Grid origin (the lower left corner of cell 0), metres.
    pub const fn origin(&self) -> [f64; 2] {
        self.origin
    }
    /// Cell side, metres.
    pub const fn side(&self) -> f64 {
        self.side
    }
    /// Columns and rows.
    pub const fn size(&self) -> (usize, usize) {
        (self.columns, self.rows)
    }

    /// The images listed in cell `(column, row)` (none for a cell outside the grid).
    pub fn cell(&self, column: usize, row: usize) -> impl Iterator<Item = u32> + 'a {
        let c = (column < self.columns && row < self.rows).then(|| row * self.columns + column);
        c.and_then(|c| list(self.offsets, self.images, c))
            .unwrap_or_default()
            .iter()
    }

    /// Column and row ranges of the cells that meet the square `centre +- radius`.
    pub fn cover(&self, centre: [f64; 2], radius: f64) -> Option<([usize; 2], [usize; 2])> {
        self.grid().cover(centre, radius)
    }

    fn grid(&self) -> Grid {
        Grid {
            origin: self.origin,
            side: self.side,
            columns: self.columns,
            rows: self.rows,
        }
    }
}

/// A grid of square cells over the floor, row-major from its origin (the lower left corner
/// of cell 0): the layout of the image cells (`cell`) and of the landmarks (`lmrk`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Grid {
    pub(crate) origin: [f64; 2],
    pub(crate) side: f64,
    pub(crate) columns: usize,
    pub(crate) rows: usize,
}

impl Grid {
    /// Column and row ranges of the cells that meet the square `centre +- radius`.
    pub(crate) fn cover(&self, centre: [f64; 2], radius: f64) -> Option<([usize; 2], [usize; 2])> {
        let span = |v: f64, origin: f64, count: usize| -> Option<[usize; 2]> {
            let lo = libm::floor((v - radius - origin) / self.side);
            let hi = libm::floor((v + radius - origin) / self.side);
            if !(lo.is_finite() && hi.is_finite()) || hi < 0.0 || lo >= count as f64 {
                return None;
            }
            Some([lo.max(0.0) as usize, (hi as usize).min(count - 1)])
        };
        Some((
            span(centre[0], self.origin[0], self.columns)?,
            span(centre[1], self.origin[1], self.rows)?,
        ))
    }

    /// The grid of cells of `side` over `points` (from their lowest coordinates), or `None`
    /// for more than [`MAX_CELLS`] cells.
    #[cfg(feature = "alloc")]
    pub(crate) fn over(points: &[[f64; 2]], side: f64) -> Option<Self> {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points {
            for a in 0..2 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        if points.is_empty() {
            (lo, hi) = ([0.0; 2], [0.0; 2]);
        }
        let span = |a: usize| libm::floor((hi[a] - lo[a]) / side) as usize + 1;
        let (columns, rows) = (span(0), span(1));
        columns
            .checked_mul(rows)
            .filter(|&c| c <= MAX_CELLS)
            .map(|_| Self {
                origin: lo,
                side,
                columns,
                rows,
            })
    }

    /// The cell (column, row) holding `p` (clamped to the grid).
    #[cfg(feature = "alloc")]
    pub(crate) fn cell_of(&self, p: [f64; 2]) -> (usize, usize) {
        let c = (libm::floor((p[0] - self.origin[0]) / self.side).max(0.0) as usize)
            .min(self.columns - 1);
        let r =
            (libm::floor((p[1] - self.origin[1]) / self.side).max(0.0) as usize).min(self.rows - 1);
        (c, r)
    }
}

/// A cells section `tag` (feature `alloc`): a grid of cells of `side` metres from the lowest
/// coordinates of `points`, listing each point (by index) in the cell of its position, cells
/// row-major and each in increasing order.
///
/// # Errors
/// [`MapError::BadInput`] for a grid of more than `2^24` cells.
#[cfg(feature = "alloc")]
pub(crate) fn emit(
    tag: Tag,
    points: &[[f64; 2]],
    side: f64,
) -> Result<alloc::vec::Vec<u8>, MapError> {
    use alloc::vec;

    let grid = Grid::over(points, side).ok_or(MapError::BadInput {
        what: "more than 2^24 spatial cells: choose a larger cell side",
        image: 0,
    })?;
    let (columns, rows, lo) = (grid.columns, grid.rows, grid.origin);
    let poses = points;
    let cell_of = |p: &[f64; 2]| {
        let (c, r) = grid.cell_of(*p);
        r * columns + c
    };
    let mut counts = vec![0u32; columns * rows + 1];
    for p in poses {
        counts[cell_of(p) + 1] += 1;
    }
    for c in 1..counts.len() {
        counts[c] += counts[c - 1];
    }
    let mut ids = vec![0u32; poses.len()];
    let mut fill = counts.clone();
    for (i, p) in poses.iter().enumerate() {
        let c = cell_of(p);
        ids[fill[c] as usize] = i as u32;
        fill[c] += 1;
    }
    let mut body = crate::fmap::header(tag, field::OFFSETS, |out| {
        field::ORIGIN.nth(0).set(out, lo[0])?;
        field::ORIGIN.nth(1).set(out, lo[1])?;
        field::SIDE.set(out, side)?;
        field::COLUMNS.set(out, columns as u32)?;
        field::ROWS.set(out, rows as u32)?;
        field::ENTRIES.set(out, ids.len() as u32)
    })?;
    body.extend(counts.iter().flat_map(|c| c.to_le_bytes()));
    body.extend(ids.iter().flat_map(|c| c.to_le_bytes()));
    Ok(body)
}
