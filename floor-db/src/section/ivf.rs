//! `ivfq` and `ivfl`: the inverted file for large maps, a k-means coarse quantizer over the
//! embeddings and, per centroid, the contiguous list of the images assigned to it, with each
//! image's residual to its centroid in 8-bit codes. A probed list is one contiguous scan.
//!
//! Two layouts, both read:
//!
//! - `ivfq` (minor 2, written): per-list, per-dimension 16-bit residual codes. A 16-byte
//!   header (lists `u32`, dimension `u32` = the map's, two reserved `u32` = 0), `lists * dim`
//!   centroid values `f32`, `lists * dim` offsets `lo` `f32`, `lists * dim` steps `f32`
//!   (finite, positive), `lists + 1` increasing `u32` list offsets, every image index once,
//!   list by list, then the residual codes of those images in two planes of `dim` bytes per
//!   image, high bytes first, then low bytes: `embedding - centroid = lo + code * step` with
//!   `code = 256 high + low`, per list and dimension. Each list's codes span that list's own
//!   residual range, not the whole map's. A search scans the high plane (an 8-bit code of
//!   step `256 step` centred at `lo + 127.5 step`) and re-scores its best
//!   `RERANK` entries with the full 16-bit codes.
//! - `ivfl` (minor 1): one residual scale for the whole map (the 16-byte header's third
//!   field), symmetric `i8` codes (`embedding - centroid = code * scale`), and no `lo` or
//!   step tables.
//!
//! The search over it (probing the nearest lists) is in `search/ivf.rs`.

use floor_graph::container::Tag;
use floor_graph::wire::{Array, Cursor};

use crate::MapError;
use crate::fmap::{Len, check_images, check_len, check_offsets, list, tag};

/// Most lists a map may have.
pub(crate) const MAX_LISTS: usize = 1 << 20;

pub(crate) mod field {
    use floor_graph::wire::Field;

    pub const LISTS: Field<u32> = Field::new("lists", 0);
    pub const DIM: Field<u32> = Field::new("dimension", 4);
    /// `ivfl`: the residual scale.
    pub const SCALE: Field<f32> = Field::new("residual scale", 8);
    /// `ivfq`: the same bytes, reserved, 0.
    pub const SCALE_RESERVED: Field<u32> = Field::new("reserved", 8);
    pub const RESERVED: Field<u32> = Field::new("reserved", 12);
    /// Where the centroids start: the header's length.
    pub const CENTROIDS: usize = RESERVED.end();
}

/// How the residual codes of a section are laid out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Layout {
    /// `ivfl`: one scale, symmetric `i8`.
    Global,
    /// `ivfq`: per-list, per-dimension `lo` and step, `u8`.
    PerList,
}

impl Layout {
    /// The section tag of the layout.
    pub(crate) const fn tag(self) -> Tag {
        match self {
            Self::Global => tag::IVFL,
            Self::PerList => tag::IVFQ,
        }
    }

    /// `f32` tables of `lists * dim` values before the list offsets (centroids, and `lo`
    /// and steps for `PerList`).
    const fn tables(self) -> usize {
        match self {
            Self::Global => 1,
            Self::PerList => 3,
        }
    }

    /// Bytes per residual value.
    const fn code_bytes(self) -> usize {
        match self {
            Self::Global => 1,
            Self::PerList => 2,
        }
    }
}

/// Section length for `lists` lists over `images` images of dimension `dim`.
pub(crate) fn ivf_len(layout: Layout, lists: usize, dim: usize, images: usize) -> Option<usize> {
    field::CENTROIDS
        .checked_add(
            lists
                .checked_mul(dim)?
                .checked_mul(4)?
                .checked_mul(layout.tables())?,
        )?
        .checked_add(lists.checked_add(1)?.checked_mul(4)?)?
        .checked_add(images.checked_mul(dim.checked_mul(layout.code_bytes())?.checked_add(4)?)?)
}

/// The checked inverted file of a map.
#[derive(Clone, Copy, Debug)]
pub struct InvertedFile<'a> {
    layout: Layout,
    /// `lists` rows of `dim`, as are `lo` and `steps` (empty for `Global`).
    centroids: Array<'a, f32>,
    lo: Array<'a, f32>,
    steps: Array<'a, f32>,
    offsets: Array<'a, u32>,
    ids: Array<'a, u32>,
    residuals: &'a [u8],
    scale: f32,
    lists: usize,
    dim: usize,
}

impl<'a> InvertedFile<'a> {
    pub(crate) fn parse(
        tag: Tag,
        layout: Layout,
        body: &'a [u8],
        images: usize,
        dim: usize,
    ) -> Result<Self, MapError> {
        let bad = |field| MapError::BadField { tag, field };
        check_len(tag, body, Len::AtLeast(field::CENTROIDS))?;
        let short = MapError::short(tag);
        let lists = field::LISTS.get(body).map_err(&short)? as usize;
        if lists == 0 || lists > MAX_LISTS {
            return Err(bad("lists"));
        }
        if field::DIM.get(body).map_err(&short)? as usize != dim {
            return Err(bad("dimension (must equal the embeddings')"));
        }
        if field::RESERVED.get(body).map_err(&short)? != 0 {
            return Err(bad("reserved"));
        }
        let scale = match layout {
            Layout::Global => {
                let scale = field::SCALE.get(body).map_err(&short)?;
                if !(scale.is_finite() && scale > 0.0) {
                    return Err(bad("residual scale"));
                }
                scale
            }
            Layout::PerList => {
                if field::SCALE_RESERVED.get(body).map_err(&short)? != 0 {
                    return Err(bad("reserved"));
                }
                0.0
            }
        };
        let expected = ivf_len(layout, lists, dim, images).ok_or(bad("lists overflow"))?;
        check_len(tag, body, Len::Exactly(expected))?;
        let table = lists * dim;
        let mut cursor = Cursor::new(body);
        cursor.take("header", field::CENTROIDS).map_err(&short)?;
        let centroids = cursor.array::<f32>("centroids", table).map_err(&short)?;
        let (lo, steps) = match layout {
            Layout::Global => (Array::default(), Array::default()),
            Layout::PerList => (
                cursor
                    .array::<f32>("residual offsets", table)
                    .map_err(&short)?,
                cursor
                    .array::<f32>("residual steps", table)
                    .map_err(&short)?,
            ),
        };
        let offsets = cursor
            .array::<u32>("list offsets", lists + 1)
            .map_err(&short)?;
        let ids = cursor
            .array::<u32>("image indices", images)
            .map_err(&short)?;
        let residuals = cursor.rest();
        // Entries are numbered through the tables in file order: centroids, lo, steps.
        if let Some(index) = centroids
            .iter()
            .chain(lo.iter())
            .position(|v| !v.is_finite())
        {
            return Err(MapError::BadEntry { tag, index });
        }
        if let Some(index) = steps.iter().position(|v| !(v.is_finite() && v > 0.0)) {
            return Err(MapError::BadEntry {
                tag,
                index: 2 * lists * dim + index,
            });
        }
        check_offsets(tag, offsets, images, u32::MAX)?;
        check_images(tag, ids, images)?;
        Ok(Self {
            layout,
            centroids,
            lo,
            steps,
            offsets,
            ids,
            residuals,
            scale,
            lists,
            dim,
        })
    }

    /// Number of lists.
    pub const fn lists(&self) -> usize {
        self.lists
    }

    /// The largest embedding step of one residual code (the bound on half a step's rounding
    /// per value): the single scale of an `ivfl` section, the largest per-list step of an
    /// `ivfq` one.
    pub fn residual_scale(&self) -> f32 {
        match self.layout {
            Layout::Global => self.scale,
            Layout::PerList => self.steps.iter().fold(0.0f32, f32::max),
        }
    }

    /// Whether the residual codes are per list and dimension (`ivfq`) rather than one scale
    /// for the map (`ivfl`, minor 1).
    pub fn per_list_codes(&self) -> bool {
        self.layout == Layout::PerList
    }

    /// The images of list `l` (none past the last list).
    pub fn list(&self, l: usize) -> impl Iterator<Item = u32> + 'a {
        list(self.offsets, self.ids, l).unwrap_or_default().iter()
    }

    /// Row `l` (list `l`'s `dim` values) of one of the `lists x dim` tables.
    #[inline]
    fn row(&self, table: Array<'a, f32>, l: usize) -> Option<Array<'a, f32>> {
        table.slice(l.checked_mul(self.dim)?, self.dim)
    }

    /// How the residual codes are laid out.
    pub(crate) const fn layout(&self) -> Layout {
        self.layout
    }

    /// Values per centroid and residual (the map's embedding dimension).
    pub(crate) const fn dim(&self) -> usize {
        self.dim
    }

    /// The residual scale of an `ivfl` section (0 for `ivfq`).
    pub(crate) const fn scale(&self) -> f32 {
        self.scale
    }

    /// Every centroid, list by list.
    pub(crate) const fn centroids(&self) -> Array<'a, f32> {
        self.centroids
    }

    /// The centroid of list `l`.
    #[inline]
    pub(crate) fn centroid(&self, l: usize) -> Option<Array<'a, f32>> {
        self.row(self.centroids, l)
    }

    /// `ivfq`: the residual offsets `lo` of list `l`, per dimension.
    #[inline]
    pub(crate) fn lo(&self, l: usize) -> Option<Array<'a, f32>> {
        self.row(self.lo, l)
    }

    /// `ivfq`: the residual steps of list `l`, per dimension.
    #[inline]
    pub(crate) fn steps(&self, l: usize) -> Option<Array<'a, f32>> {
        self.row(self.steps, l)
    }

    /// Offset `l` of the list table: the first entry of list `l` (`l = lists`: the entry
    /// count).
    #[inline]
    pub(crate) fn offset(&self, l: usize) -> Option<u32> {
        self.offsets.get(l)
    }

    /// Number of entries (every image once).
    pub(crate) const fn entries(&self) -> usize {
        self.ids.len()
    }

    /// The image of entry `e` (entries in list order).
    #[inline]
    pub(crate) fn image(&self, e: usize) -> Option<u32> {
        self.ids.get(e)
    }

    /// The residual codes, entries in list order: `ivfl` one `i8` plane; `ivfq` the high
    /// bytes of every entry, then the low bytes.
    pub(crate) const fn residuals(&self) -> &'a [u8] {
        self.residuals
    }
}

/// The inverted file section (feature `alloc`) of `layout` over `embeddings` (rows of `dim`)
/// for `lists` lists with centroids `centroids` (rows of `dim`), image `i` assigned to list
/// `assigned[i]`. `ivfq`: per list and dimension the residual range `[lo, lo + 65535 step]`
/// its 16-bit codes span (high-byte plane, then low-byte plane); `ivfl`: one residual scale
/// (the largest residual over 127), `i8` codes.
#[cfg(feature = "alloc")]
pub(crate) fn emit(
    layout: Layout,
    dim: usize,
    embeddings: &[f32],
    centroids: &[f32],
    assigned: &[u32],
) -> Result<alloc::vec::Vec<u8>, MapError> {
    use crate::fmap::round;
    use alloc::vec;
    use alloc::vec::Vec;

    let images = assigned.len();
    let lists = centroids.len() / dim.max(1);
    let mut counts = vec![0u32; lists + 1];
    for &a in assigned {
        counts[a as usize + 1] += 1;
    }
    for c in 1..counts.len() {
        counts[c] += counts[c - 1];
    }
    let mut ids = vec![0u32; images];
    let mut fill = counts.clone();
    for (i, &a) in assigned.iter().enumerate() {
        ids[fill[a as usize] as usize] = i as u32;
        fill[a as usize] += 1;
    }
    let residual =
        |i: usize, d: usize| embeddings[i * dim + d] - centroids[assigned[i] as usize * dim + d];
    let le = |table: &[f32]| {
        table
            .iter()
            .flat_map(|c| c.to_le_bytes())
            .collect::<Vec<u8>>()
    };
    if layout == Layout::Global {
        let max = (0..images)
            .flat_map(|i| (0..dim).map(move |d| (i, d)))
            .fold(0.0f32, |m, (i, d)| m.max(residual(i, d).abs()));
        let rscale = if max > 0.0 && max.is_finite() {
            max / 127.0
        } else {
            1.0
        };
        let mut body = crate::fmap::header(layout.tag(), field::CENTROIDS, |out| {
            field::LISTS.set(out, lists as u32)?;
            field::DIM.set(out, dim as u32)?;
            field::SCALE.set(out, rscale)
        })?;
        body.extend(le(centroids));
        body.extend(counts.iter().flat_map(|c| c.to_le_bytes()));
        body.extend(ids.iter().flat_map(|c| c.to_le_bytes()));
        for &i in &ids {
            for d in 0..dim {
                let c = round(residual(i as usize, d) / rscale).clamp(-127.0, 127.0);
                body.push((c as i8) as u8);
            }
        }
        return Ok(body);
    }
    let mut lo = vec![f32::INFINITY; lists * dim];
    let mut hi = vec![f32::NEG_INFINITY; lists * dim];
    for (i, &a) in assigned.iter().enumerate() {
        for d in 0..dim {
            let (r, at) = (residual(i, d), a as usize * dim + d);
            lo[at] = lo[at].min(r);
            hi[at] = hi[at].max(r);
        }
    }
    let steps: Vec<f32> = lo
        .iter_mut()
        .zip(&hi)
        .map(|(l, &h)| {
            if !l.is_finite() {
                // An empty list: any finite range.
                *l = 0.0;
            }
            let s = (h - *l) / 65_535.0;
            if s > 0.0 && s.is_finite() { s } else { 1.0 }
        })
        .collect();
    let mut body = crate::fmap::header(layout.tag(), field::CENTROIDS, |out| {
        field::LISTS.set(out, lists as u32)?;
        field::DIM.set(out, dim as u32)
    })?;
    for table in [centroids, &lo, &steps] {
        body.extend(le(table));
    }
    body.extend(counts.iter().flat_map(|c| c.to_le_bytes()));
    body.extend(ids.iter().flat_map(|c| c.to_le_bytes()));
    let codes: Vec<u16> = ids
        .iter()
        .flat_map(|&i| {
            let i = i as usize;
            let at = assigned[i] as usize * dim;
            (0..dim).map(move |d| (i, at + d, d))
        })
        .map(|(i, at, d)| round((residual(i, d) - lo[at]) / steps[at]).clamp(0.0, 65_535.0) as u16)
        .collect();
    body.extend(codes.iter().map(|c| (c >> 8) as u8));
    body.extend(codes.iter().map(|&c| c as u8));
    Ok(body)
}
