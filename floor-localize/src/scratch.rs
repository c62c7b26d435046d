//! The localizer's working memory: one arena the stages take turns with, laid out from the
//! sizes of the stages' own buffer types.

use core::mem::size_of;

use floor_db::Projector;

use crate::arena::{Arena, Word};
use crate::error::LocalizeError;
use crate::pose::PoseBuffers;
use crate::retrieval::embedding::EncoderBuffers;
use crate::retrieval::voting::VotingBuffers;

const fn max(a: usize, b: usize) -> usize {
    if a > b { a } else { b }
}

/// Bytes of the arena per graph node: the most any stage borrows at once.
const BYTES_PER_NODE: usize = max(
    EncoderBuffers::BYTES_PER_NODE,
    max(VotingBuffers::BYTES_PER_NODE, PoseBuffers::BYTES_PER_NODE),
);

/// Arena words per graph node.
const WORDS_PER_NODE: usize = BYTES_PER_NODE.div_ceil(size_of::<Word>());

/// One graph node's share of a scratch arena: words only the stages read and write.
pub type Slot = [Word; WORDS_PER_NODE];

/// A localizer's working memory over an arena of type `A`: `[Slot; N]` for [`Scratch<N>`],
/// `[Slot]` for [`ScratchView`]. The stages take a `&mut ScratchView`, to which a
/// `&mut Scratch<N>` coerces (as heapless's `&mut Vec<T, N>` does to `&mut VecView<T>`), so
/// they are compiled once for every capacity.
///
/// The stages of [`locate`](crate::Localizer::locate) never hold memory at the same time, so
/// they share one arena, sized for the largest of them: first the retrieval's (the encoder's
/// two `N x 64` activation buffers and the normalised adjacency's, dead once the embedding
/// exists, or feature voting's votes), then the pose stage's (the frame's descriptors as PCA
/// codes, one map image's keypoints and descriptors). Besides it only the decoded PCA basis
/// is kept. A stage carves its buffers for the graph's capacity
/// ([`GraphView::capacity`](floor_graph::GraphView::capacity)), which must not exceed the
/// arena's.
pub struct ScratchInner<A: ?Sized> {
    projector: Projector,
    arena: A,
}

/// Working memory of a localizer for graphs of up to `N` nodes: fixed-capacity storage.
///
/// [`Scratch::new`] is `const` and all zero bytes: a `static` of it lands in `.bss` and is
/// never built on a stack. Keep it in a `static` or on the heap rather than on a small stack.
pub type Scratch<const N: usize> = ScratchInner<[Slot; N]>;

/// A [`Scratch`] of any capacity, as the stages take it (`&mut Scratch<N>` coerces to
/// `&mut ScratchView`).
pub type ScratchView = ScratchInner<[Slot]>;

impl<const N: usize> Scratch<N> {
    /// Fresh scratch.
    pub const fn new() -> Self {
        Self {
            projector: Projector::new(),
            arena: [[0; WORDS_PER_NODE]; N],
        }
    }
}

impl<const N: usize> Default for Scratch<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl ScratchView {
    /// The most graph nodes the arena holds.
    pub const fn capacity(&self) -> usize {
        self.arena.len()
    }

    /// The arena for graphs of `nodes` nodes, and the PCA basis.
    fn parts(&mut self, nodes: usize) -> Result<(Arena<'_>, &mut Projector), LocalizeError> {
        if nodes > self.arena.len() {
            return Err(LocalizeError::TooManyNodes {
                capacity: nodes,
                max: self.arena.len(),
            });
        }
        let words = self.arena.get_mut(..nodes).unwrap_or_default();
        Ok((
            Arena::new(words.as_flattened_mut(), nodes),
            &mut self.projector,
        ))
    }

    /// The buffers of [`EmbeddingKnn`](crate::EmbeddingKnn) (the encoder's) for graphs of
    /// `nodes` nodes.
    ///
    /// # Errors
    /// [`LocalizeError::TooManyNodes`] if `nodes` is above [`capacity`](Self::capacity).
    pub fn encoder(&mut self, nodes: usize) -> Result<EncoderBuffers<'_>, LocalizeError> {
        Ok(EncoderBuffers::carve(&mut self.parts(nodes)?.0))
    }

    /// The buffers of [`FeatureVoting`](crate::FeatureVoting) for graphs of `nodes` nodes.
    ///
    /// # Errors
    /// [`LocalizeError::TooManyNodes`] if `nodes` is above [`capacity`](Self::capacity).
    pub fn voting(&mut self, nodes: usize) -> Result<VotingBuffers<'_>, LocalizeError> {
        let (mut arena, projector) = self.parts(nodes)?;
        Ok(VotingBuffers::carve(&mut arena, projector))
    }

    /// The pose stage's buffers for graphs of `nodes` nodes.
    pub(crate) fn pose(&mut self, nodes: usize) -> Result<PoseBuffers<'_>, LocalizeError> {
        let (mut arena, projector) = self.parts(nodes)?;
        Ok(PoseBuffers::carve(&mut arena, projector))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_arena_is_the_largest_stage_and_every_stage_fits() {
        assert_eq!(
            size_of::<[Word; WORDS_PER_NODE]>(),
            EncoderBuffers::BYTES_PER_NODE
        );
        assert_eq!(
            size_of::<Scratch<256>>(),
            256 * EncoderBuffers::BYTES_PER_NODE + size_of::<Projector>()
        );
        // The README's 136 KiB arena at N = 256.
        assert_eq!(256 * BYTES_PER_NODE, 136 * 1024);
        let mut storage = Box::new(Scratch::<32>::new());
        let scratch: &mut ScratchView = &mut *storage;
        assert_eq!(scratch.capacity(), 32);
        assert_eq!(scratch.encoder(32).unwrap().rows(), [32; 3]);
        assert_eq!(scratch.voting(20).unwrap().rows(), [20; 1]);
        assert_eq!(scratch.pose(32).unwrap().rows(), [32; 3]);
        assert_eq!(
            scratch.pose(33).err(),
            Some(LocalizeError::TooManyNodes {
                capacity: 33,
                max: 32
            })
        );
    }
}
