//! Feature voting: the frame's strongest descriptors look up the map's descriptor index and
//! vote for the images their nearest entries belong to.

use core::mem::size_of;

use floor_db::{Map, Projector, tag};
use floor_graph::GraphView;
use heapless::Vec as HVec;

use super::{Retrieval, insert_ranked};
use crate::arena::Arena;
use crate::error::LocalizeError;
use crate::vocabulary::config::{FeatureVoting, MAX_NEIGHBOURS, MAX_VOTES_PER_NODE};
use crate::vocabulary::prior::Prior;

/// One node's votes: the images of its nearest index entries, each once; unused slots hold
/// `u32::MAX`, which names no image.
type VoteRow = [u32; MAX_VOTES_PER_NODE];

/// Feature voting's working memory ([`Scratch::voting`](crate::Scratch::voting)): a row of
/// votes per graph node and the decoded PCA basis.
#[derive(Debug)]
pub struct VotingBuffers<'s> {
    votes: &'s mut [VoteRow],
    projector: &'s mut Projector,
}

impl<'s> VotingBuffers<'s> {
    /// Bytes of the arena per graph node.
    pub(crate) const BYTES_PER_NODE: usize = size_of::<VoteRow>();

    /// The buffers, carved from `arena`, with the scratch's PCA basis.
    pub(crate) fn carve(arena: &mut Arena<'s>, projector: &'s mut Projector) -> Self {
        Self {
            votes: arena.per_node(),
            projector,
        }
    }

    /// Rows of votes.
    #[cfg(test)]
    pub(crate) fn rows(&self) -> [usize; 1] {
        [self.votes.len()]
    }
}

impl Retrieval for FeatureVoting {
    type Buffers<'s> = VotingBuffers<'s>;

    fn retrieve(
        &self,
        map: &Map<'_>,
        graph: GraphView<'_>,
        buffers: VotingBuffers<'_>,
        k: usize,
        prior: Option<&Prior>,
    ) -> Result<HVec<u32, MAX_NEIGHBOURS>, LocalizeError> {
        let (Some(pca), Some(index)) = (map.pca(), map.vote_index()) else {
            return Err(LocalizeError::missing(tag::VIDX));
        };
        let VotingBuffers { votes, projector } = buffers;
        projector.load(pca);
        let m = self.neighbours.clamp(1, MAX_VOTES_PER_NODE);
        let dims = index.dims().min(floor_db::MAX_PCA_DIMS);
        let mut cast = 0usize;
        let voters = match self.voters {
            0 => graph.len(),
            v => v.min(graph.len()),
        };
        // Graph nodes are strongest first.
        for (node, d) in graph.descriptors().iter().take(voters).enumerate() {
            let mut code = [0u8; floor_db::MAX_PCA_DIMS];
            projector.project(&d.0, &mut code[..dims]);
            let hits = index.nearest(&code[..dims], m, self.leaves.max(1));
            let Some(slots) = votes.get_mut(node) else {
                break;
            };
            let mut used = 0;
            for h in &hits {
                if prior.is_some_and(|p| !p.admits(map, h.image))
                    || slots[..used].contains(&h.image)
                {
                    continue;
                }
                slots[used] = h.image;
                used += 1;
            }
            slots[used..].fill(u32::MAX);
            cast = node + 1;
        }
        let votes = votes[..cast].as_flattened_mut();
        votes.sort_unstable();
        Ok(top_by_votes(votes, k))
    }
}

/// The `k` most frequent values of sorted `votes` (ignoring `u32::MAX`), most first, ties to
/// the lower value.
fn top_by_votes(votes: &[u32], k: usize) -> HVec<u32, MAX_NEIGHBOURS> {
    let k = k.min(MAX_NEIGHBOURS);
    let mut best: HVec<(usize, u32), MAX_NEIGHBOURS> = HVec::new();
    let mut i = 0;
    while i < votes.len() {
        let image = votes[i];
        let mut j = i;
        while j < votes.len() && votes[j] == image {
            j += 1;
        }
        if image != u32::MAX {
            // Images arrive in increasing order: a later one must have strictly more votes.
            insert_ranked(&mut best, k, (j - i, image), |new, old| new > old);
        }
        i = j;
    }
    best.iter().map(|&(_, image)| image).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn most_votes_win_and_ties_go_to_the_lower_image() {
        let mut votes = [5, 3, 3, 9, 5, 5, 1, 9, u32::MAX, u32::MAX, u32::MAX];
        votes.sort_unstable();
        assert_eq!(top_by_votes(&votes, 3).as_slice(), [5, 3, 9]);
        assert_eq!(top_by_votes(&votes, 1).as_slice(), [5]);
        assert!(top_by_votes(&[u32::MAX; 4], 3).is_empty());
    }
}
