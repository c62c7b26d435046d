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

use crate::MapError;
use crate::format::{f32_at, u32_at};
use crate::index::{Hit, MAX_DIM, MAX_K, TopK, check_query};

/// Entries of the 8-bit scan of an `ivfq` section re-scored with their 16-bit codes (at
/// least `k`).
pub const RERANK: usize = 32;

/// Most lists one search probes.
pub const MAX_PROBES: usize = 256;
/// Most lists a map may have.
pub(crate) const MAX_LISTS: usize = 1 << 20;

pub(crate) mod field {
    pub const LISTS: usize = 0;
    pub const DIM: usize = 4;
    /// `ivfl`: the residual scale; `ivfq`: reserved, 0.
    pub const SCALE: usize = 8;
    pub const RESERVED: usize = 12;
    pub const CENTROIDS: usize = 16;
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

/// The checked inverted file of a map.
#[derive(Clone, Copy, Debug)]
pub struct InvertedFile<'a> {
    layout: Layout,
    centroids: &'a [u8],
    lo: &'a [u8],
    steps: &'a [u8],
    offsets: &'a [u8],
    ids: &'a [u8],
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
        let lists = u32_at(body, field::LISTS) as usize;
        if lists == 0 || lists > MAX_LISTS {
            return Err(bad("lists"));
        }
        if u32_at(body, field::DIM) as usize != dim {
            return Err(bad("dimension (must equal the embeddings')"));
        }
        if u32_at(body, field::RESERVED) != 0 {
            return Err(bad("reserved"));
        }
        let scale = match layout {
            Layout::Global => {
                let scale = f32_at(body, field::SCALE);
                if !(scale.is_finite() && scale > 0.0) {
                    return Err(bad("residual scale"));
                }
                scale
            }
            Layout::PerList => {
                if u32_at(body, field::SCALE) != 0 {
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
        let table = lists * dim * 4;
        let (centroids, rest) = body[field::CENTROIDS..].split_at(table);
        let (lo, steps, rest) = match layout {
            Layout::Global => (&[][..], &[][..], rest),
            Layout::PerList => {
                let (lo, rest) = rest.split_at(table);
                let (steps, rest) = rest.split_at(table);
                (lo, steps, rest)
            }
        };
        let (offsets, rest) = rest.split_at((lists + 1) * 4);
        let (ids, residuals) = rest.split_at(images * 4);
        let values = |b: &'a [u8]| b.chunks_exact(4).map(|v| f32_at(v, 0));
        // Entries are numbered through the tables in file order: centroids, lo, steps.
        if let Some(index) = values(centroids)
            .chain(values(lo))
            .position(|v| !v.is_finite())
        {
            return Err(MapError::BadEntry { tag, index });
        }
        if let Some(index) = values(steps).position(|v| !(v.is_finite() && v > 0.0)) {
            return Err(MapError::BadEntry {
                tag,
                index: 2 * lists * dim + index,
            });
        }
        let mut previous = 0u32;
        for (index, o) in offsets.chunks_exact(4).enumerate() {
            let o = u32_at(o, 0);
            if (index == 0 && o != 0) || o < previous || o as usize > images {
                return Err(MapError::BadEntry { tag, index });
            }
            previous = o;
        }
        if previous as usize != images {
            return Err(MapError::BadEntry { tag, index: lists });
        }
        if let Some(index) = ids
            .chunks_exact(4)
            .position(|i| u32_at(i, 0) as usize >= images)
        {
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
            Layout::PerList => self
                .steps
                .chunks_exact(4)
                .fold(0.0f32, |m, v| m.max(f32_at(v, 0))),
        }
    }

    /// Whether the residual codes are per list and dimension (`ivfq`) rather than one scale
    /// for the map (`ivfl`, minor 1).
    pub fn per_list_codes(&self) -> bool {
        self.layout == Layout::PerList
    }

    /// The images of list `l`.
    pub fn list(&self, l: usize) -> impl Iterator<Item = u32> + 'a {
        let lo = u32_at(self.offsets, 4 * l) as usize;
        let hi = u32_at(self.offsets, 4 * (l + 1)) as usize;
        self.ids
            .get(4 * lo..4 * hi.max(lo))
            .unwrap_or_default()
            .chunks_exact(4)
            .map(|i| u32_at(i, 0))
    }

    /// The `probes` lists whose centroids are nearest to `query`, nearest first.
    pub(crate) fn nearest_lists(&self, query: &[f32], probes: usize) -> HVec<Hit, MAX_PROBES> {
        let mut best = TopK::<MAX_PROBES>::new(probes);
        match self.dim {
            16 => centroid_scan::<16>(self.centroids, query, &mut best),
            32 => centroid_scan::<32>(self.centroids, query, &mut best),
            _ => {
                let mut row = [0.0f32; 64];
                for (l, c) in self.centroids.chunks_exact(4 * self.dim).enumerate() {
                    let mut d = 0.0f32;
                    // Blocks of 64 values decoded, then a plain reduction.
                    for (block, q) in c.chunks(4 * 64).zip(query.chunks(64)) {
                        let n = q.len();
                        for (r, v) in row.iter_mut().zip(block.chunks_exact(4)) {
                            *r = f32_at(v, 0);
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
        let images = self.ids.len() / 4;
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
            for j in 0..dim {
                // Signed i8 codes are u8 codes offset by 128; high bytes of 16-bit codes are
                // 8-bit codes of 256 steps centred in their range: one kernel for all.
                let (lo, s) = match self.layout {
                    Layout::Global => (-128.0 * self.scale, self.scale),
                    Layout::PerList => {
                        let s = self.table(self.steps, l, j);
                        (self.table(self.lo, l, j) + 127.5 * s, 256.0 * s)
                    }
                };
                shifted[j] = query[j] - self.table(self.centroids, l, j) - lo;
                step[j] = s;
            }
            let lo = u32_at(self.offsets, 4 * l) as usize;
            let hi = (u32_at(self.offsets, 4 * (l + 1)) as usize).max(lo);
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
            let image = u32_at(self.ids, 4 * e) as usize;
            let distance = match self.layout {
                Layout::Global => hit.distance,
                Layout::PerList => self.full_distance(query, e, high, low),
            };
            out.offer(image, distance);
        }
        Ok(out.hits)
    }

    /// Value `j` of list `l` in one of the `lists * dim` tables.
    fn table(&self, t: &[u8], l: usize, j: usize) -> f32 {
        f32_at(t, 4 * (l * self.dim + j))
    }

    /// `|q - c - r|^2` for entry `e` by its full 16-bit codes (`ivfq`).
    fn full_distance(&self, query: &[f32], e: usize, high: &[u8], low: &[u8]) -> f32 {
        // The list holding entry `e`: the last list starting at or before it.
        let lists = self.lists;
        let starts = |l: usize| u32_at(self.offsets, 4 * l) as usize;
        let (mut a, mut b) = (0usize, lists);
        while b - a > 1 {
            let m = a + (b - a) / 2;
            if starts(m) <= e { a = m } else { b = m }
        }
        let dim = self.dim;
        let (Some(h), Some(w)) = (
            high.get(e * dim..(e + 1) * dim),
            low.get(e * dim..(e + 1) * dim),
        ) else {
            return f32::INFINITY;
        };
        let mut d = 0.0f32;
        for (j, ((&h, &w), &q)) in h.iter().zip(w).zip(query).enumerate() {
            let code = f32::from(u16::from(h) << 8 | u16::from(w));
            let r = self.table(self.lo, a, j) + code * self.table(self.steps, a, j);
            let x = q - self.table(self.centroids, a, j) - r;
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
        for (j, (d, &q)) in d.iter_mut().zip(q).enumerate() {
            let e = q - f32_at(c, 4 * j);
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
