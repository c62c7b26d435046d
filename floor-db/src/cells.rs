//! Spatial cells (section `cell`): a grid over the mapped area listing, per cell, the images
//! whose pose lies in it, so a pose prior (tracking) looks only at nearby images.
//!
//! Layout: a 40-byte header (origin `x, y` `f64`, cell side `f64`, columns `u32`, rows
//! `u32`, entries `u32`, reserved `u32` = 0), `columns * rows + 1` increasing `u32` offsets
//! (cell `c` is row `c / columns`, column `c % columns`), then `entries` image indices `u32`.

use floor_graph::container::Tag;

use crate::MapError;
use crate::format::{f64_at, u32_at};

/// Most cells a grid may have.
pub(crate) const MAX_CELLS: usize = 1 << 24;

pub(crate) mod field {
    pub const ORIGIN: usize = 0;
    pub const SIDE: usize = 16;
    pub const COLUMNS: usize = 24;
    pub const ROWS: usize = 28;
    pub const ENTRIES: usize = 32;
    pub const RESERVED: usize = 36;
    pub const OFFSETS: usize = 40;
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
    offsets: &'a [u8],
    images: &'a [u8],
    origin: [f64; 2],
    side: f64,
    columns: usize,
    rows: usize,
}

impl<'a> Cells<'a> {
    pub(crate) fn parse(tag: Tag, body: &'a [u8], images: usize) -> Result<Self, MapError> {
        let bad = |field| MapError::BadField { tag, field };
        if body.len() < field::OFFSETS {
            return Err(MapError::SectionLength {
                tag,
                expected: field::OFFSETS,
                found: body.len(),
            });
        }
        let origin = [f64_at(body, field::ORIGIN), f64_at(body, field::ORIGIN + 8)];
        let side = f64_at(body, field::SIDE);
        if !origin.iter().all(|v| v.is_finite()) {
            return Err(bad("origin"));
        }
        if !(side.is_finite() && side > 0.0) {
            return Err(bad("cell side"));
        }
        let columns = u32_at(body, field::COLUMNS) as usize;
        let rows = u32_at(body, field::ROWS) as usize;
        let cells = columns
            .checked_mul(rows)
            .filter(|c| (1..=MAX_CELLS).contains(c));
        let cells = cells.ok_or(bad("grid size"))?;
        if u32_at(body, field::RESERVED) != 0 {
            return Err(bad("reserved"));
        }
        let entries = u32_at(body, field::ENTRIES) as usize;
        let expected = cells_len(cells, entries).ok_or(bad("entries overflow"))?;
        if body.len() != expected {
            return Err(MapError::SectionLength {
                tag,
                expected,
                found: body.len(),
            });
        }
        let (offsets, ids) = body[field::OFFSETS..].split_at((cells + 1) * 4);
        let mut previous = 0u32;
        for (index, o) in offsets.chunks_exact(4).enumerate() {
            let o = u32_at(o, 0);
            if (index == 0 && o != 0) || o < previous || o as usize > entries {
                return Err(MapError::BadEntry { tag, index });
            }
            previous = o;
        }
        if previous as usize != entries {
            return Err(MapError::BadEntry { tag, index: cells });
        }
        if let Some(index) = ids
            .chunks_exact(4)
            .position(|i| u32_at(i, 0) as usize >= images)
        {
            return Err(MapError::BadEntry { tag, index });
        }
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

    /// The images listed in cell `(column, row)`.
    pub fn cell(&self, column: usize, row: usize) -> impl Iterator<Item = u32> + 'a {
        let c = if column < self.columns && row < self.rows {
            row * self.columns + column
        } else {
            usize::MAX - 1
        };
        let lo = u32_at(self.offsets, 4 * c) as usize;
        let hi = u32_at(self.offsets, 4 * (c + 1)) as usize;
        self.images
            .get(4 * lo..4 * hi.max(lo))
            .unwrap_or_default()
            .chunks_exact(4)
            .map(|i| u32_at(i, 0))
    }

    /// Column and row ranges of the cells that meet the square `centre +- radius`.
    pub fn cover(&self, centre: [f64; 2], radius: f64) -> Option<([usize; 2], [usize; 2])> {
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
}
