//! The borrowed, run-time-length form of a graph that the stages take.

use crate::{Descriptor, ImageSize, Keypoint};

/// A graph as the stages (embedding, retrieval, pose) take it: its nodes borrowed from a
/// [`Graph`](crate::Graph), `len() <= capacity()`, both run-time values, so that one compiled
/// stage serves every capacity (as heapless's `VecView` serves every `Vec<T, N>`).
///
/// A graph keeps three parallel per-node arrays (keypoints, descriptors, source indices) that
/// the stages read as slices; the view is those three slices, the image size and the
/// capacity the graph was built with. `Copy`, five words and two lengths: pass it by value.
///
/// Only a [`Graph`](crate::Graph) makes one ([`Graph::view`](crate::Graph::view)), so its
/// nodes are always the `capacity()` strongest of the keypoints the graph was built from,
/// strongest first.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraphView<'a> {
    keypoints: &'a [Keypoint],
    descriptors: &'a [Descriptor],
    source: &'a [u32],
    image: ImageSize,
    capacity: usize,
}

impl<'a> GraphView<'a> {
    /// The view of a graph's used slots (all three slices of the same length).
    pub(crate) const fn new(
        keypoints: &'a [Keypoint],
        descriptors: &'a [Descriptor],
        source: &'a [u32],
        image: ImageSize,
        capacity: usize,
    ) -> Self {
        Self {
            keypoints,
            descriptors,
            source,
            image,
            capacity,
        }
    }

    /// Number of nodes.
    pub const fn len(&self) -> usize {
        self.keypoints.len()
    }

    /// `false` for a built graph (at least [`MIN_NODES`](crate::MIN_NODES) nodes).
    pub const fn is_empty(&self) -> bool {
        self.keypoints.is_empty()
    }

    /// The most nodes the graph could keep (the capacity it was built with): per-node
    /// working memory of the stages is sized by it.
    pub const fn capacity(&self) -> usize {
        self.capacity
    }

    /// The image the keypoints come from.
    pub const fn image(&self) -> ImageSize {
        self.image
    }

    /// The nodes' keypoints, strongest first.
    pub const fn keypoints(&self) -> &'a [Keypoint] {
        self.keypoints
    }

    /// The nodes' descriptors, in node order.
    pub const fn descriptors(&self) -> &'a [Descriptor] {
        self.descriptors
    }

    /// For each node, the index of its keypoint in the slices the graph was built from.
    pub const fn source_indices(&self) -> &'a [u32] {
        self.source
    }
}

impl<'a, const N: usize> From<&'a crate::Graph<N>> for GraphView<'a> {
    /// [`Graph::view`](crate::Graph::view).
    fn from(graph: &'a crate::Graph<N>) -> Self {
        graph.view()
    }
}
