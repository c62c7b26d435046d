//! The typed views a stage carves out of the [`Scratch`](crate::Scratch) arena.

use core::mem::size_of;

/// One word of the arena: every buffer element type is a whole number of them and needs no
/// stricter alignment.
pub(crate) type Word = u32;

/// The not yet lent part of the arena, for graphs of `nodes` nodes.
pub(crate) struct Arena<'s> {
    words: &'s mut [Word],
    nodes: usize,
}

impl<'s> Arena<'s> {
    /// The whole of `words`, for graphs of `nodes` nodes.
    pub(crate) const fn new(words: &'s mut [Word], nodes: usize) -> Self {
        Self { words, nodes }
    }

    /// `nodes` values of `T` off the front (fewer only if the arena runs out, which its
    /// sizing rules out).
    pub(crate) fn per_node<T: bytemuck::Pod>(&mut self) -> &'s mut [T] {
        const {
            assert!(size_of::<T>().is_multiple_of(size_of::<Word>()));
            assert!(align_of::<T>() <= align_of::<Word>());
        }
        let words = (self.nodes * size_of::<T>() / size_of::<Word>()).min(self.words.len());
        let (head, tail) = core::mem::take(&mut self.words).split_at_mut(words);
        self.words = tail;
        // Whole elements and `Word` alignment: the cast cannot fail; if it did, the stage
        // would see no room and place nothing.
        bytemuck::try_cast_slice_mut(head).unwrap_or_default()
    }
}
