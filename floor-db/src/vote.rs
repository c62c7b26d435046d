//! The descriptor index for feature-voting retrieval (section `vidx`): PCA codes of a subset
//! of each map image's descriptors in a flat, implicit kd-tree, each entry naming its image.
//!
//! Layout: a header, `2^depth - 1` split nodes in heap order (root 0, children `2n + 1`,
//! `2n + 2`), the entries' codes in leaf order, and their image indices. The entries under
//! the node at level `l`, position `p` are `[p * entries >> l, (p + 1) * entries >> l)`, so
//! leaf bounds are implied and need no table. A node's left half has values `<= threshold`
//! in its split dimension, its right half `>= threshold`.

use floor_graph::container::Tag;
use heapless::Vec as HVec;

use floor_graph::wire::{Array, Cursor, values};

use crate::MapError;

/// Most nearest entries one descriptor query returns.
pub const MAX_VOTE_NEIGHBOURS: usize = 16;
/// Deepest tree a map may have.
pub(crate) const MAX_DEPTH: u8 = 24;
/// Unexplored branches remembered during one query.
const PENDING: usize = 64;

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

/// Writes the header of a `vidx` section into `out` (zeroed).
#[cfg(feature = "alloc")]
pub(crate) fn emit_header(
    out: &mut [u8],
    entries: usize,
    dims: usize,
    depth: u8,
) -> Result<(), floor_graph::wire::Short> {
    field::ENTRIES.set(out, entries as u32)?;
    field::DIMS.set(out, dims as u16)?;
    field::DEPTH.set(out, depth)
}

/// One index entry near a query code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VoteHit {
    /// The map image the entry belongs to.
    pub image: u32,
    /// Squared distance between the codes.
    pub distance: u32,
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
        if body.len() < field::NODES {
            return Err(MapError::SectionLength {
                tag,
                expected: field::NODES,
                found: body.len(),
            });
        }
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
        if body.len() != expected {
            return Err(MapError::SectionLength {
                tag,
                expected,
                found: body.len(),
            });
        }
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
        if let Some(index) = image_ids.iter().position(|i| i as usize >= images) {
            return Err(MapError::BadEntry { tag, index });
        }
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
    pub fn entry(&self, e: usize) -> Option<(&'a [u8], u32)> {
        let code = self
            .codes
            .get(e.checked_mul(self.dims)?..)?
            .get(..self.dims)?;
        Some((code, self.images.get(e)?))
    }

    fn leaf_range(&self, leaf: usize) -> (usize, usize) {
        let n = self.entries as u64;
        let d = u32::from(self.depth);
        (
            ((leaf as u64 * n) >> d) as usize,
            (((leaf as u64 + 1) * n) >> d) as usize,
        )
    }

    /// The (at most) `m` nearest entries to `code` (its first `dims` bytes), nearest first,
    /// visiting at most `max_leaves` leaves best-bin-first. Exact when `max_leaves` covers
    /// every leaf. A short `code`, `m = 0` or an empty index give no hits. Compiled for the
    /// best instruction set the CPU has ([`floor_graph::cpu::dispatch`]), with the same
    /// (integer) results on every CPU.
    pub fn nearest(
        &self,
        code: &[u8],
        m: usize,
        max_leaves: usize,
    ) -> HVec<VoteHit, MAX_VOTE_NEIGHBOURS> {
        floor_graph::cpu::dispatch(Nearest {
            index: self,
            code,
            m,
            max_leaves,
        })
    }

    #[inline(always)]
    fn nearest_body(
        &self,
        code: &[u8],
        m: usize,
        max_leaves: usize,
    ) -> HVec<VoteHit, MAX_VOTE_NEIGHBOURS> {
        let mut best: HVec<VoteHit, MAX_VOTE_NEIGHBOURS> = HVec::new();
        let m = m.min(MAX_VOTE_NEIGHBOURS);
        let Some(q) = code.get(..self.dims) else {
            return best;
        };
        if m == 0 || self.entries == 0 {
            return best;
        }
        let inner = (1usize << self.depth) - 1;
        // (lower bound, node), kept sorted with the smallest bound last.
        let mut pending: HVec<(u32, u32), PENDING> = HVec::new();
        let _ = pending.push((0, 0));
        let mut visited = 0;
        while let Some((bound, start)) = pending.pop() {
            if visited >= max_leaves
                || (best.len() == m && best.last().is_some_and(|w| bound >= w.distance))
            {
                break;
            }
            let mut node = start as usize;
            while node < inner {
                let (dim, threshold) = match self.nodes.get(2 * node..2 * node + 2) {
                    Some(&[d, t]) => (usize::from(d), t),
                    _ => return best,
                };
                let diff = i32::from(q.get(dim).copied().unwrap_or(0)) - i32::from(threshold);
                let (near, far) = if diff < 0 {
                    (2 * node + 1, 2 * node + 2)
                } else {
                    (2 * node + 2, 2 * node + 1)
                };
                let far_bound = bound.max((diff * diff) as u32);
                push_pending(&mut pending, far_bound, far as u32);
                node = near;
            }
            let (lo, hi) = self.leaf_range(node - inner);
            for e in lo..hi {
                let Some((c, image)) = self.entry(e) else {
                    continue;
                };
                let distance = distance(q, c);
                if best.len() == m && best.last().is_some_and(|w| distance >= w.distance) {
                    continue;
                }
                let at = best
                    .iter()
                    .position(|h| h.distance > distance)
                    .unwrap_or(best.len());
                if best.len() == m {
                    best.pop();
                }
                let _ = best.insert(at.min(best.len()), VoteHit { image, distance });
            }
            visited += 1;
        }
        best
    }
}

/// [`VoteIndex::nearest`] as a [`floor_graph::cpu::Kernel`].
struct Nearest<'i, 'a> {
    index: &'i VoteIndex<'a>,
    code: &'i [u8],
    m: usize,
    max_leaves: usize,
}

impl floor_graph::cpu::Kernel for Nearest<'_, '_> {
    type Output = HVec<VoteHit, MAX_VOTE_NEIGHBOURS>;

    #[inline(always)]
    fn run<I: floor_graph::cpu::Isa>(self, _isa: I) -> Self::Output {
        self.index.nearest_body(self.code, self.m, self.max_leaves)
    }
}

/// Inserts keeping the smallest bound last; when full, the largest bound is dropped.
fn push_pending(pending: &mut HVec<(u32, u32), PENDING>, bound: u32, node: u32) {
    let at = pending
        .iter()
        .position(|&(b, _)| b < bound)
        .unwrap_or(pending.len());
    if pending.is_full() {
        if at == 0 {
            return;
        }
        pending.remove(0);
        let _ = pending.insert(at - 1, (bound, node));
    } else {
        let _ = pending.insert(at, (bound, node));
    }
}

#[inline(always)]
pub(crate) fn distance(a: &[u8], b: &[u8]) -> u32 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| {
            let d = i32::from(x) - i32::from(y);
            (d * d) as u32
        })
        .sum()
}
