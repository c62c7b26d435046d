//! The inverted file for large maps: a k-means coarse quantizer over the embeddings and, per
//! centroid, the contiguous list of the images assigned to it, with each image's residual to
//! its centroid in 8-bit codes. A probed list is one contiguous scan.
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
//!   [`RERANK`] entries with the full 16-bit codes.
//! - `ivfl` (minor 1): one residual scale for the whole map (the 16-byte header's third
//!   field), symmetric `i8` codes (`embedding - centroid = code * scale`), and no `lo` or
//!   step tables.

use floor_graph::container::Tag;
use heapless::Vec as HVec;

use floor_graph::wire::{Array, Cursor, values};

use crate::MapError;
use crate::cells::list;
use crate::index::{Hit, MAX_DIM, MAX_K, TopK, check_query};

/// Entries of the 8-bit scan of an `ivfq` section re-scored with their 16-bit codes (at
/// least `k`).
pub const RERANK: usize = 32;

/// Most lists one search probes.
pub const MAX_PROBES: usize = 256;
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

/// Writes the header of an inverted file into `out` (zeroed): with the residual scale of an
/// `ivfl` section, or `None` for `ivfq` (reserved, 0).
#[cfg(feature = "alloc")]
pub(crate) fn emit_header(
    out: &mut [u8],
    lists: usize,
    dim: usize,
    scale: Option<f32>,
) -> Result<(), floor_graph::wire::Short> {
    field::LISTS.set(out, lists as u32)?;
    field::DIM.set(out, dim as u32)?;
    match scale {
        Some(scale) => field::SCALE.set(out, scale),
        None => Ok(()),
    }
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
        if body.len() < field::CENTROIDS {
            return Err(MapError::SectionLength {
                tag,
                expected: field::CENTROIDS,
                found: body.len(),
            });
        }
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
        if body.len() != expected {
            return Err(MapError::SectionLength {
                tag,
                expected,
                found: body.len(),
            });
        }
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
        let mut previous = 0u32;
        for (index, o) in offsets.iter().enumerate() {
            if (index == 0 && o != 0) || o < previous || o as usize > images {
                return Err(MapError::BadEntry { tag, index });
            }
            previous = o;
        }
        if previous as usize != images {
            return Err(MapError::BadEntry { tag, index: lists });
        }
        if let Some(index) = ids.iter().position(|i| i as usize >= images) {
            return Err(MapError::BadEntry { tag, index });
        }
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
    fn row(&self, table: Array<'a, f32>, l: usize) -> Option<Array<'a, f32>> {
        table.slice(l.checked_mul(self.dim)?, self.dim)
    }

    /// The `probes` lists whose centroids are nearest to `query`, nearest first.
    pub(crate) fn nearest_lists(&self, query: &[f32], probes: usize) -> HVec<Hit, MAX_PROBES> {
        let mut best = TopK::<MAX_PROBES>::new(probes);
        let centroids = self.centroids.as_bytes();
        match self.dim {
            16 => centroid_scan::<16>(centroids, query, &mut best),
            32 => centroid_scan::<32>(centroids, query, &mut best),
            _ => {
                let mut row = [0.0f32; 64];
                for (l, c) in centroids.chunks_exact(4 * self.dim).enumerate() {
                    let mut d = 0.0f32;
                    // Blocks of 64 values decoded, then a plain reduction.
                    for (block, q) in c.chunks(4 * 64).zip(query.chunks(64)) {
                        let n = q.len();
                        for (r, v) in row.iter_mut().zip(values::<f32>(block)) {
                            *r = v;
                        }
                        d += row[..n]
                            .iter()
                            .zip(q)
                            .map(|(&a, &b)| (a - b) * (a - b))
                            .sum::<f32>();
                    }
                    best.offer(l, d);
                }
            }
        }
        best.hits
    }

    /// The `k` nearest images among those in the `probes` lists nearest to `query`, by the
    /// residual codes: `|q - c - r|^2` for centroid `c` and decoded residual `r` (for `ivfq`,
    /// the best `max(k, RERANK)` by the high bytes, re-scored with the full codes).
    pub(crate) fn search(
        &self,
        query: &[f32],
        k: usize,
        probes: usize,
    ) -> Result<HVec<Hit, MAX_K>, MapError> {
        check_query(self.dim, query, k)?;
        if probes == 0 || probes > MAX_PROBES {
            return Err(MapError::BadProbes { probes });
        }
        let dim = self.dim;
        let images = self.ids.len();
        let (high, low) = self
            .residuals
            .split_at((images * dim).min(self.residuals.len()));
        // Entries (positions in list order), not images, so that they can be re-scored.
        let shortlist = match self.layout {
            Layout::Global => k,
            Layout::PerList => k.max(RERANK),
        };
        let mut best = TopK::<{ 2 * MAX_K }>::new(shortlist);
        let mut shifted = [0.0f32; MAX_DIM];
        let mut step = [0.0f32; MAX_DIM];
        let (shifted, step) = (&mut shifted[..dim], &mut step[..dim]);
        for list in self.nearest_lists(query, probes) {
            let l = list.image as usize;
            // Every row and list exists (checked by `parse`); a list that did not would be
            // skipped, not scored against made-up values.
            let Some(centroid) = self.row(self.centroids, l) else {
                continue;
            };
            let per_value = shifted.iter_mut().zip(step.iter_mut());
            let query_values = query.iter().zip(centroid.iter());
            match self.layout {
                Layout::Global => {
                    // Signed i8 codes are u8 codes offset by 128: the kernel of the u8 ones.
                    let (lo, s) = (-128.0 * self.scale, self.scale);
                    for ((shifted, step), (&q, c)) in per_value.zip(query_values) {
                        *shifted = q - c - lo;
                        *step = s;
                    }
                }
                Layout::PerList => {
                    let (Some(lo), Some(steps)) = (self.row(self.lo, l), self.row(self.steps, l))
                    else {
                        continue;
                    };
                    // High bytes of 16-bit codes are 8-bit codes of 256 steps centred in
                    // their range.
                    let tables = lo.iter().zip(steps.iter());
                    for (((shifted, step), (&q, c)), (lo, s)) in
                        per_value.zip(query_values).zip(tables)
                    {
                        *shifted = q - c - (lo + 127.5 * s);
                        *step = 256.0 * s;
                    }
                }
            }
            let (Some(lo), Some(hi)) = (self.offsets.get(l), self.offsets.get(l + 1)) else {
                continue;
            };
            let (lo, hi) = (lo as usize, (hi as usize).max(lo as usize));
            let rows = high.get(lo * dim..hi * dim).unwrap_or_default();
            let flip = if self.layout == Layout::Global {
                0x80
            } else {
                0
            };
            match dim {
                16 => list_scan::<16>(rows, lo, shifted, step, flip, &mut best),
                32 => list_scan::<32>(rows, lo, shifted, step, flip, &mut best),
                _ => {
                    for (e, row) in (lo..).zip(rows.chunks_exact(dim)) {
                        let d: f32 = row
                            .iter()
                            .zip(shifted.iter().zip(step.iter()))
                            .map(|(&c, (&q, &s))| {
                                let e = q - f32::from(c ^ flip) * s;
                                e * e
                            })
                            .sum();
                        best.offer(e, d);
                    }
                }
            }
        }
        let mut out = TopK::<MAX_K>::new(k);
        for hit in best.hits {
            let e = hit.image as usize;
            let Some(image) = self.ids.get(e) else {
                continue;
            };
            let image = image as usize;
            let distance = match self.layout {
                Layout::Global => hit.distance,
                Layout::PerList => self.full_distance(query, e, high, low),
            };
            out.offer(image, distance);
        }
        Ok(out.hits)
    }

    /// `|q - c - r|^2` for entry `e` by its full 16-bit codes (`ivfq`).
    fn full_distance(&self, query: &[f32], e: usize, high: &[u8], low: &[u8]) -> f32 {
        // The list holding entry `e`: the last list starting at or before it.
        let lists = self.lists;
        let starts_by = |l: usize| self.offsets.get(l).is_some_and(|s| s as usize <= e);
        let (mut a, mut b) = (0usize, lists);
        while b - a > 1 {
            let m = a + (b - a) / 2;
            if starts_by(m) { a = m } else { b = m }
        }
        let dim = self.dim;
        let (Some(h), Some(w), Some(centroid), Some(lo), Some(steps)) = (
            high.get(e * dim..(e + 1) * dim),
            low.get(e * dim..(e + 1) * dim),
            self.row(self.centroids, a),
            self.row(self.lo, a),
            self.row(self.steps, a),
        ) else {
            return f32::INFINITY;
        };
        let tables = centroid.iter().zip(lo.iter()).zip(steps.iter());
        let mut d = 0.0f32;
        for (((&h, &w), &q), ((c, lo), s)) in h.iter().zip(w).zip(query).zip(tables) {
            let code = f32::from(u16::from(h) << 8 | u16::from(w));
            let r = lo + code * s;
            let x = q - c - r;
            d += x * x;
        }
        d
    }
}

/// Squared distances from `query` to every centroid of dimension `D`.
fn centroid_scan<const D: usize>(centroids: &[u8], query: &[f32], best: &mut TopK<MAX_PROBES>) {
    let Ok(q) = <&[f32; D]>::try_from(query) else {
        return;
    };
    for (l, c) in centroids.chunks_exact(4 * D).enumerate() {
        let mut d = [0.0f32; D];
        for ((d, &q), c) in d.iter_mut().zip(q).zip(values::<f32>(c)) {
            let e = q - c;
            *d = e * e;
        }
        best.offer(l, crate::index::tree_sum(&mut d));
    }
}

/// One list's rows of `D` codes: `|shifted - (code ^ flip) * step|^2` per row.
#[inline(always)]
fn list_scan<const D: usize>(
    rows: &[u8],
    first: usize,
    shifted: &[f32],
    step: &[f32],
    flip: u8,
    best: &mut TopK<{ 2 * MAX_K }>,
) {
    let (Ok(q), Ok(s)) = (<&[f32; D]>::try_from(shifted), <&[f32; D]>::try_from(step)) else {
        return;
    };
    for (e, row) in (first..).zip(rows.chunks_exact(D)) {
        let Ok(row) = <&[u8; D]>::try_from(row) else {
            continue;
        };
        let mut d = [0.0f32; D];
        for (((d, &c), &q), &s) in d.iter_mut().zip(row).zip(q).zip(s) {
            let e = q - f32::from(c ^ flip) * s;
            *d = e * e;
        }
        best.offer(e, crate::index::tree_sum(&mut d));
    }
}
