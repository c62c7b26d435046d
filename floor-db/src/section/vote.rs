//! `vidx`: the descriptor index for feature-voting retrieval, PCA codes of a subset of each
//! map image's descriptors in a flat, implicit kd-tree, each entry naming its image. The
//! search over it, [`VoteIndex::nearest`], is in `search/vote.rs`.
//!
//! Layout: a header, `2^depth - 1` split nodes in heap order (root 0, children `2n + 1`,
//! `2n + 2`), the entries' codes in leaf order, and their image indices. The entries under
//! the node at level `l`, position `p` are `[p * entries >> l, (p + 1) * entries >> l)`, so
//! leaf bounds are implied and need no table. A node's left half has values `<= threshold`
//! in its split dimension, its right half `>= threshold`.

use floor_graph::container::Tag;
use floor_graph::wire::{Array, Cursor, values};

use crate::MapError;
use crate::fmap::{Len, check_images, check_len};

/// Deepest tree a map may have.
pub(crate) const MAX_DEPTH: u8 = 24;

pub(crate) mod field {
    use floor_graph::wire::Field;

    pub const ENTRIES: Field<u32> = Field::new("entries", 0);
    pub const DIMS: Field<u16> = Field::new("code dimensions", 4);
    pub const DEPTH: Field<u8> = Field::new("tree depth", 6);
    pub const RESERVED: Field<u8> = Field::new("reserved", 7);
    /// Where the split nodes start: the header's length.
    pub const NODES: usize = RESERVED.end();
}

/// Section length for `entries` codes of `dims` bytes in a tree of `depth`.
pub(crate) fn vote_len(entries: usize, dims: usize, depth: u8) -> Option<usize> {
    let nodes = (1usize << depth) - 1;
    field::NODES
        .checked_add(nodes.checked_mul(2)?)?
        .checked_add(entries.checked_mul(dims.checked_add(4)?)?)
}

/// The `vidx` section (feature `alloc`) of a tree of `depth` with split `nodes` in heap
/// order over the entries `order` (leaf order) of `codes` (`dims` bytes per entry) and
/// `owners` (the image of each entry).
#[cfg(feature = "alloc")]
pub(crate) fn emit(
    dims: usize,
    depth: u8,
    nodes: &[[u8; 2]],
    codes: &[u8],
    owners: &[u32],
    order: &[u32],
) -> Result<alloc::vec::Vec<u8>, MapError> {
    let mut body = crate::fmap::header(crate::fmap::tag::VIDX, field::NODES, |out| {
        field::ENTRIES.set(out, owners.len() as u32)?;
        field::DIMS.set(out, dims as u16)?;
        field::DEPTH.set(out, depth)
    })?;
    body.extend(nodes.iter().flatten());
    for &e in order {
        let e = e as usize;
        body.extend_from_slice(&codes[e * dims..(e + 1) * dims]);
    }
    for &e in order {
        body.extend_from_slice(&owners[e as usize].to_le_bytes());
    }
    Ok(body)
}

/// The checked descriptor index of a map.
#[derive(Clone, Copy, Debug)]
pub struct VoteIndex<'a> {
    nodes: &'a [u8],
    codes: &'a [u8],
    images: Array<'a, u32>,
    entries: usize,
    dims: usize,
    depth: u8,
}

impl<'a> VoteIndex<'a> {
    /// Checks the section against the map's image count and PCA dimensions.
    pub(crate) fn parse(
        tag: Tag,
        body: &'a [u8],
        images: usize,
        pca_dims: usize,
    ) -> Result<Self, MapError> {
        let bad = |field| MapError::BadField { tag, field };
        check_len(tag, body, Len::AtLeast(field::NODES))?;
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
        // Every leaf holds at least one entry.
        if depth > MAX_DEPTH || (1usize << depth) > entries.max(1) {
            return Err(bad("tree depth"));
        }
        let expected = vote_len(entries, dims, depth).ok_or(bad("entries overflow"))?;
        check_len(tag, body, Len::Exactly(expected))?;
        let mut cursor = Cursor::new(body);
        cursor.take("header", field::NODES).map_err(&short)?;
        let nodes = cursor
            .take("split nodes", 2 * ((1usize << depth) - 1))
            .map_err(&short)?;
        let codes = cursor.take("codes", entries * dims).map_err(&short)?;
        let image_ids = cursor
            .array::<u32>("image indices", entries)
            .map_err(&short)?;
        // A node is its split dimension and threshold, one byte each.
        if let Some(index) = values::<[u8; 2]>(nodes).position(|[d, _]| usize::from(d) >= dims) {
            return Err(MapError::BadEntry { tag, index });
        }
        check_images(tag, image_ids, images)?;
        Ok(Self {
            nodes,
            codes,
            images: image_ids,
            entries,
            dims,
            depth,
        })
    }

    /// Number of entries.
    pub const fn len(&self) -> usize {
        self.entries
    }
    /// Whether there are none.
    pub const fn is_empty(&self) -> bool {
        self.entries == 0
    }
    /// Code bytes per entry (the first `dims` PCA components).
    pub const fn dims(&self) -> usize {
        self.dims
    }
    /// Tree depth (leaves = `2^depth`).
    pub const fn depth(&self) -> u8 {
        self.depth
    }

    /// Entry `e`: its code and image.
    #[inline]
    pub fn entry(&self, e: usize) -> Option<(&'a [u8], u32)> {
        let code = self
            .codes
            .get(e.checked_mul(self.dims)?..)?
            .get(..self.dims)?;
        Some((code, self.images.get(e)?))
    }

    /// Split node `n` (heap order): its dimension and threshold.
    #[inline]
    pub(crate) fn node(&self, n: usize) -> Option<(usize, u8)> {
        match self.nodes.get(n.checked_mul(2)?..)?.get(..2)? {
            &[d, t] => Some((usize::from(d), t)),
            _ => None,
        }
    }

    /// The entries `lo..hi` of leaf `leaf`.
    #[inline]
    pub(crate) fn leaf_range(&self, leaf: usize) -> (usize, usize) {
        let n = self.entries as u64;
        let d = u32::from(self.depth);
        (
            ((leaf as u64 * n) >> d) as usize,
            (((leaf as u64 + 1) * n) >> d) as usize,
        )
    }
}
