//! The implicit kd-tree over 8-bit codes that two sections share: the descriptor index of
//! feature voting (`vidx`) and the landmarks (`lmrk`). The search over it is in
//! `search/kd.rs`.
//!
//! Layout: `2^depth - 1` split nodes in heap order (root 0, children `2n + 1`, `2n + 2`),
//! each its split dimension and threshold (one byte each), then the entries' codes in leaf
//! order, `dims` bytes each. The entries under the node at level `l`, position `p` are
//! `[p * entries >> l, (p + 1) * entries >> l)`, so leaf bounds are implied and need no
//! table. A node's left half has values `<= threshold` in its split dimension, its right half
//! `>= threshold`.

use floor_graph::container::Tag;
use floor_graph::wire::{Array, Cursor, values};

use crate::MapError;

/// Deepest tree a map may have.
pub(crate) const MAX_DEPTH: u8 = 24;

/// Bytes of a tree of `entries` indices at `depth` (codes stored elsewhere).
pub(crate) fn indexed_tree_len(entries: usize, depth: u8) -> Option<usize> {
    let nodes = (1usize << depth) - 1;
    nodes.checked_mul(2)?.checked_add(entries.checked_mul(4)?)
}

/// Bytes of a tree of `entries` codes of `dims` bytes at `depth`.
pub(crate) fn tree_len(entries: usize, dims: usize, depth: u8) -> Option<usize> {
    let nodes = (1usize << depth) - 1;
    nodes
        .checked_mul(2)?
        .checked_add(entries.checked_mul(dims)?)
}

/// Whether `depth` is allowed for `entries` entries: every leaf holds at least one entry.
pub(crate) fn depth_fits(depth: u8, entries: usize) -> bool {
    depth <= MAX_DEPTH && (1usize << depth) <= entries.max(1)
}

/// A checked kd-tree: split nodes and the codes in leaf order (or their indices).
#[derive(Clone, Copy, Debug)]
pub struct KdTree<'a> {
    nodes: &'a [u8],
    codes: &'a [u8],
    /// Leaf order to code index, when the codes are stored in another order.
    index: Option<Array<'a, u32>>,
    entries: usize,
    dims: usize,
    depth: u8,
}

/// The split nodes of a tree of `entries` entries at `depth` over codes of `dims` bytes, each
/// checked to split one of the `dims` dimensions.
fn read_nodes<'a>(
    tag: Tag,
    cursor: &mut Cursor<'a>,
    entries: usize,
    dims: usize,
    depth: u8,
) -> Result<&'a [u8], MapError> {
    if !depth_fits(depth, entries) {
        return Err(MapError::BadField {
            tag,
            field: "tree depth",
        });
    }
    let nodes = cursor
        .take("split nodes", 2 * ((1usize << depth) - 1))
        .map_err(MapError::short(tag))?;
    if let Some(index) = values::<[u8; 2]>(nodes).position(|[d, _]| usize::from(d) >= dims) {
        return Err(MapError::BadEntry { tag, index });
    }
    Ok(nodes)
}

impl<'a> KdTree<'a> {
    /// Reads a tree of `entries` codes of `dims` bytes at `depth` from `cursor` (whose
    /// section's length the caller has checked), and checks that every node splits one of
    /// the `dims` dimensions.
    pub(crate) fn read(
        tag: Tag,
        cursor: &mut Cursor<'a>,
        entries: usize,
        dims: usize,
        depth: u8,
    ) -> Result<Self, MapError> {
        let short = MapError::short(tag);
        let nodes = read_nodes(tag, cursor, entries, dims, depth)?;
        let codes = cursor
            .take(
                "codes",
                entries.checked_mul(dims).ok_or(MapError::BadField {
                    tag,
                    field: "entries overflow",
                })?,
            )
            .map_err(&short)?;
        Ok(Self {
            nodes,
            codes,
            index: None,
            entries,
            dims,
            depth,
        })
    }

    /// Reads a tree of `entries` entries at `depth` from `cursor` whose leaves list indices
    /// into `codes` (`entries` codes of `dims` bytes, stored in another order), and checks
    /// every node and index.
    pub(crate) fn read_indexed(
        tag: Tag,
        cursor: &mut Cursor<'a>,
        codes: &'a [u8],
        entries: usize,
        dims: usize,
        depth: u8,
    ) -> Result<Self, MapError> {
        let short = MapError::short(tag);
        let nodes = read_nodes(tag, cursor, entries, dims, depth)?;
        let index = cursor
            .array::<u32>("tree entries", entries)
            .map_err(&short)?;
        crate::fmap::check_images(tag, index, entries)?;
        if codes.len() != entries.saturating_mul(dims) {
            return Err(MapError::BadField {
                tag,
                field: "codes",
            });
        }
        Ok(Self {
            nodes,
            codes,
            index: Some(index),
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
    /// Code bytes per entry.
    pub const fn dims(&self) -> usize {
        self.dims
    }
    /// Tree depth (leaves = `2^depth`).
    pub const fn depth(&self) -> u8 {
        self.depth
    }

    /// The item at leaf-order position `e`: `e` itself, or the index it lists.
    #[inline]
    pub fn item(&self, e: usize) -> Option<u32> {
        match self.index {
            Some(index) => index.get(e),
            None => u32::try_from(e).ok().filter(|_| e < self.entries),
        }
    }

    /// The code of the entry at leaf-order position `e`.
    #[inline]
    pub fn code(&self, e: usize) -> Option<&'a [u8]> {
        let i = self.item(e)? as usize;
        self.codes
            .get(i.checked_mul(self.dims)?..)?
            .get(..self.dims)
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

/// Appends a tree of indices (feature `alloc`): its split `nodes` and the leaf `order`.
#[cfg(feature = "alloc")]
pub(crate) fn emit_indexed(body: &mut alloc::vec::Vec<u8>, nodes: &[[u8; 2]], order: &[u32]) {
    body.extend(nodes.iter().flatten());
    for &e in order {
        body.extend_from_slice(&e.to_le_bytes());
    }
}

/// Appends a tree (feature `alloc`): its split `nodes` and the codes of the entries `order`
/// (leaf order) of `codes` (`dims` bytes per entry).
#[cfg(feature = "alloc")]
pub(crate) fn emit(
    body: &mut alloc::vec::Vec<u8>,
    nodes: &[[u8; 2]],
    codes: &[u8],
    dims: usize,
    order: &[u32],
) {
    body.extend(nodes.iter().flatten());
    for &e in order {
        let e = e as usize;
        body.extend_from_slice(&codes[e * dims..(e + 1) * dims]);
    }
}
