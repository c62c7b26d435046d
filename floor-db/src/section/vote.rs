//! `vidx`: the descriptor index for feature-voting retrieval, PCA codes of a subset of each
//! map image's descriptors in a kd-tree ([`KdTree`](super::kd::KdTree)), each entry naming
//! its image. The search over it, [`VoteIndex::nearest`], is in `search/vote.rs`.
//!
//! Layout: an 8-byte header, the tree (split nodes, then the codes in leaf order), then the
//! entries' image indices in leaf order.

use floor_graph::container::Tag;
use floor_graph::wire::{Array, Cursor};

use crate::MapError;
use crate::fmap::{Len, check_images, check_len};
use crate::section::kd::{self, KdTree};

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
    field::NODES
        .checked_add(kd::tree_len(entries, dims, depth)?)?
        .checked_add(entries.checked_mul(4)?)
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
    kd::emit(&mut body, nodes, codes, dims, order);
    for &e in order {
        body.extend_from_slice(&owners[e as usize].to_le_bytes());
    }
    Ok(body)
}

/// The checked descriptor index of a map.
#[derive(Clone, Copy, Debug)]
pub struct VoteIndex<'a> {
    tree: KdTree<'a>,
    images: Array<'a, u32>,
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
        if !kd::depth_fits(depth, entries) {
            return Err(bad("tree depth"));
        }
        let expected = vote_len(entries, dims, depth).ok_or(bad("entries overflow"))?;
        check_len(tag, body, Len::Exactly(expected))?;
        let mut cursor = Cursor::new(body);
        cursor.take("header", field::NODES).map_err(&short)?;
        let tree = KdTree::read(tag, &mut cursor, entries, dims, depth)?;
        let image_ids = cursor
            .array::<u32>("image indices", entries)
            .map_err(&short)?;
        check_images(tag, image_ids, images)?;
        Ok(Self {
            tree,
            images: image_ids,
        })
    }

    /// Number of entries.
    pub const fn len(&self) -> usize {
        self.tree.len()
    }
    /// Whether there are none.
    pub const fn is_empty(&self) -> bool {
        self.tree.is_empty()
    }
    /// Code bytes per entry (the first `dims` PCA components).
    pub const fn dims(&self) -> usize {
        self.tree.dims()
    }
    /// Tree depth (leaves = `2^depth`).
    pub const fn depth(&self) -> u8 {
        self.tree.depth()
    }

    /// The kd-tree of the entries' codes.
    pub const fn tree(&self) -> &KdTree<'a> {
        &self.tree
    }

    /// Entry `e`: its code and image.
    #[inline]
    pub fn entry(&self, e: usize) -> Option<(&'a [u8], u32)> {
        Some((self.tree.code(e)?, self.images.get(e)?))
    }
}
