//! The inverted file for large maps (section `ivfl`): a k-means coarse quantizer over the
//! embeddings and, per centroid, the contiguous list of the images assigned to it.
//!
//! Layout: a 16-byte header (lists `u32`, dimension `u32` = the map's, residual scale `f32`,
//! reserved `u32` = 0), `lists * dim` centroid values `f32`, `lists + 1` increasing `u32`
//! offsets, every image index once, list by list, increasing within a list, then each of
//! those images' residual codes (`dim` bytes, symmetric i8: `embedding - centroid =
//! code * residual scale`), in the same order. The residuals are about as large as a list's
//! radius, so their codes are much finer than the map's `EMBD` codes, and a probed list is
//! one contiguous scan.

use floor_graph::container::Tag;
use heapless::Vec as HVec;

use crate::format::{f32_at, u32_at};
use crate::index::{Hit, MAX_K, TopK, check_query, row_distance};
use crate::{MapError, Quantization};

/// Most lists one search probes.
pub const MAX_PROBES: usize = 256;
/// Most lists a map may have.
pub(crate) const MAX_LISTS: usize = 1 << 20;

pub(crate) mod field {
    pub const LISTS: usize = 0;
    pub const DIM: usize = 4;
    pub const SCALE: usize = 8;
    pub const RESERVED: usize = 12;
    pub const CENTROIDS: usize = 16;
}

/// Section length for `lists` lists over `images` images of dimension `dim`.
pub(crate) fn ivf_len(lists: usize, dim: usize, images: usize) -> Option<usize> {
    field::CENTROIDS
        .checked_add(lists.checked_mul(dim)?.checked_mul(4)?)?
        .checked_add(lists.checked_add(1)?.checked_mul(4)?)?
        .checked_add(images.checked_mul(dim.checked_add(4)?)?)
}

/// The checked inverted file of a map.
#[derive(Clone, Copy, Debug)]
pub struct InvertedFile<'a> {
    centroids: &'a [u8],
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
        let scale = f32_at(body, field::SCALE);
        if !(scale.is_finite() && scale > 0.0) {
            return Err(bad("residual scale"));
        }
        let expected = ivf_len(lists, dim, images).ok_or(bad("lists overflow"))?;
        if body.len() != expected {
            return Err(MapError::SectionLength {
                tag,
                expected,
                found: body.len(),
            });
        }
        let (centroids, rest) = body[field::CENTROIDS..].split_at(lists * dim * 4);
        let (offsets, rest) = rest.split_at((lists + 1) * 4);
        let (ids, residuals) = rest.split_at(images * 4);
        if let Some(index) = centroids
            .chunks_exact(4)
            .position(|v| !f32_at(v, 0).is_finite())
        {
            return Err(MapError::BadEntry { tag, index });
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
            centroids,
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

    /// Embedding units per residual code step.
    pub const fn residual_scale(&self) -> f32 {
        self.scale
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
        let mut row = [0.0f32; 64];
        for (l, c) in self.centroids.chunks_exact(4 * self.dim).enumerate() {
            let mut d = 0.0f32;
            // Blocks of 64 values decoded, then a plain reduction the compiler vectorises.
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
        best.hits
    }

    /// The `k` nearest images among those in the `probes` lists nearest to `query`, by the
    /// residual codes: `|q - c - r|^2` for centroid `c` and decoded residual `r`.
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
        let mut best = TopK::<MAX_K>::new(k);
        let mut shifted = [0.0f32; crate::index::MAX_DIM];
        let shifted = &mut shifted[..self.dim];
        for list in self.nearest_lists(query, probes) {
            let l = list.image as usize;
            let centroid = self.centroids.get(4 * l * self.dim..).unwrap_or_default();
            for (j, s) in shifted.iter_mut().enumerate() {
                *s = query[j] - f32_at(centroid, 4 * j);
            }
            let lo = u32_at(self.offsets, 4 * l) as usize;
            let hi = u32_at(self.offsets, 4 * (l + 1)) as usize;
            let rows = self
                .residuals
                .get(lo * self.dim..hi.max(lo) * self.dim)
                .unwrap_or_default();
            for (e, image) in (lo..hi).zip(self.list(l)) {
                if let Some(d) = row_distance(
                    rows,
                    self.dim,
                    Quantization::SymmetricI8,
                    self.scale,
                    shifted,
                    e - lo,
                ) {
                    best.offer(image as usize, d);
                }
            }
        }
        Ok(best.hits)
    }
}
