//! The localizer's working memory: one arena the stages take turns with, laid out from the
//! sizes of the stages' own buffer types.

use core::mem::size_of;

use floor_db::Projector;

use crate::arena::{Arena, Word};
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

/// Working memory of a localizer for graphs of `N` nodes.
///
/// The stages of [`locate`](crate::Localizer::locate) never hold memory at the same time, so
/// they share one arena, sized for the largest of them: first the retrieval's (the encoder's
/// two `N x 64` activation buffers, dead once the embedding exists, or feature voting's
/// votes), then the pose stage's (the frame's descriptors as PCA codes, one map image's
/// keypoints and descriptors). Besides it only the decoded PCA basis is kept.
///
/// [`Scratch::new`] is `const` and all zero bytes: a `static` of it lands in `.bss` and is
/// never built on a stack. Keep it in a `static` or on the heap rather than on a small stack.
pub struct Scratch<const N: usize> {
    arena: [[Word; WORDS_PER_NODE]; N],
    projector: Projector,
}

impl<const N: usize> Scratch<N> {
    /// Fresh scratch.
    pub const fn new() -> Self {
        Self {
            arena: [[0; WORDS_PER_NODE]; N],
            projector: Projector::new(),
        }
    }

    /// The whole arena for graphs of `N` nodes, and the PCA basis.
    fn parts(&mut self) -> (Arena<'_>, &mut Projector) {
        (
            Arena::new(self.arena.as_flattened_mut(), N),
            &mut self.projector,
        )
    }

    /// The buffers of [`EmbeddingKnn`](crate::EmbeddingKnn) (the encoder's).
    pub fn encoder(&mut self) -> EncoderBuffers<'_> {
        EncoderBuffers::carve(&mut self.parts().0)
    }

    /// The buffers of [`FeatureVoting`](crate::FeatureVoting).
    pub fn voting(&mut self) -> VotingBuffers<'_> {
        let (mut arena, projector) = self.parts();
        VotingBuffers::carve(&mut arena, projector)
    }

    /// The pose stage's buffers.
    pub(crate) fn pose(&mut self) -> PoseBuffers<'_> {
        let (mut arena, projector) = self.parts();
        PoseBuffers::carve(&mut arena, projector)
    }
}

impl<const N: usize> Default for Scratch<N> {
    fn default() -> Self {
        Self::new()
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
        // The README's 128 KiB arena at N = 256.
        assert_eq!(256 * BYTES_PER_NODE, 128 * 1024);
        let mut scratch = Box::new(Scratch::<32>::new());
        assert_eq!(scratch.encoder().rows(), [32; 2]);
        assert_eq!(scratch.voting().rows(), [32; 1]);
        assert_eq!(scratch.pose().rows(), [32; 3]);
    }
}
