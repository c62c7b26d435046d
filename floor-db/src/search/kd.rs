//! Nearest codes in a [`KdTree`] (the descriptor index of feature voting, the landmarks):
//! best-bin-first down the implicit tree, with a leaf budget.

use heapless::Vec as HVec;

use crate::section::kd::KdTree;

/// Most nearest entries one query returns.
pub const MAX_NEIGHBOURS: usize = 16;
/// Unexplored branches remembered during one query.
const PENDING: usize = 64;

/// One tree entry near a query code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KdHit {
    /// The entry: its leaf-order position, or for a tree whose leaves list indices (the
    /// landmarks), the index listed ([`KdTree::item`]).
    pub entry: u32,
    /// Squared distance between the codes.
    pub distance: u32,
}

impl KdTree<'_> {
    /// The (at most) `m` nearest entries to `code` (its first `dims` bytes), nearest first,
    /// visiting at most `max_leaves` leaves best-bin-first. Exact when `max_leaves` covers
    /// every leaf. A short `code`, `m = 0` or an empty tree give no hits. Compiled for the
    /// best instruction set the CPU has ([`floor_graph::cpu::dispatch`]), with the same
    /// (integer) results on every CPU.
    pub fn nearest(&self, code: &[u8], m: usize, max_leaves: usize) -> HVec<KdHit, MAX_NEIGHBOURS> {
        floor_graph::cpu::dispatch(Nearest {
            tree: self,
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
    ) -> HVec<KdHit, MAX_NEIGHBOURS> {
        let mut best: HVec<KdHit, MAX_NEIGHBOURS> = HVec::new();
        let m = m.min(MAX_NEIGHBOURS);
        let Some(q) = code.get(..self.dims()) else {
            return best;
        };
        if m == 0 || self.is_empty() {
            return best;
        }
        let inner = (1usize << self.depth()) - 1;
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
                let Some((dim, threshold)) = self.node(node) else {
                    return best;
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
                let Some(c) = self.code(e) else {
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
                let Some(entry) = self.item(e) else {
                    continue;
                };
                let _ = best.insert(at.min(best.len()), KdHit { entry, distance });
            }
            visited += 1;
        }
        best
    }
}

/// [`KdTree::nearest`] as a [`floor_graph::cpu::Kernel`].
struct Nearest<'i, 'a> {
    tree: &'i KdTree<'a>,
    code: &'i [u8],
    m: usize,
    max_leaves: usize,
}

impl floor_graph::cpu::Kernel for Nearest<'_, '_> {
    type Output = HVec<KdHit, MAX_NEIGHBOURS>;

    #[inline(always)]
    fn run<I: floor_graph::cpu::Isa>(self, _isa: I) -> Self::Output {
        self.tree.nearest_body(self.code, self.m, self.max_leaves)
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
