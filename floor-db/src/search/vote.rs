//! Feature voting's search: the nearest entries of the descriptor index (section `vidx`,
//! [`VoteIndex`]) to a query code, through its kd-tree (`search/kd.rs`).

use heapless::Vec as HVec;

use crate::section::vote::VoteIndex;

/// Most nearest entries one descriptor query returns.
pub const MAX_VOTE_NEIGHBOURS: usize = super::kd::MAX_NEIGHBOURS;

/// One index entry near a query code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VoteHit {
    /// The map image the entry belongs to.
    pub image: u32,
    /// Squared distance between the codes.
    pub distance: u32,
}

impl VoteIndex<'_> {
    /// The (at most) `m` nearest entries to `code` (its first `dims` bytes), nearest first,
    /// visiting at most `max_leaves` leaves best-bin-first ([`KdTree::nearest`](crate::KdTree::nearest)).
    /// Exact when `max_leaves` covers every leaf. A short `code`, `m = 0` or an empty index
    /// give no hits.
    pub fn nearest(
        &self,
        code: &[u8],
        m: usize,
        max_leaves: usize,
    ) -> HVec<VoteHit, MAX_VOTE_NEIGHBOURS> {
        self.tree()
            .nearest(code, m, max_leaves)
            .iter()
            .filter_map(|h| {
                let (_, image) = self.entry(h.entry as usize)?;
                Some(VoteHit {
                    image,
                    distance: h.distance,
                })
            })
            .collect()
    }
}
