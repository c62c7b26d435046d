//! Fixed-capacity keypoint graphs.

use core::cmp::Ordering;

use crate::{Descriptor, GraphError, GraphView, ImageSize, Keypoint};

/// The fewest nodes a graph may have.
pub const MIN_NODES: usize = 3;

/// Storage for a graph of at most `N` keypoints of one image, with their descriptors.
///
/// Nodes are the [`capacity`](Self::capacity) strongest keypoints by response (`N`, or the
/// smaller capacity given to [`rebuild_with_capacity`](Self::rebuild_with_capacity)); ties go
/// to the keypoint that comes first in the input, so the same input always gives the same
/// graph. Used slots come first, ordered from strongest to weakest; slots `len()..N` are
/// padding (see [`Graph::mask`]) and hold default values that no computation reads.
///
/// The stages (embedding, retrieval, pose) take the graph as a [`GraphView`]
/// ([`view`](Self::view)), whose length is a run-time value: they are compiled once for every
/// capacity. `Graph<N>` is only the fixed-capacity, allocation-free storage, for a `static`
/// or a `Box`.
///
/// The graph is complete: its edges and their weights follow from the node positions and an
/// [`EdgeWeight`](crate::EdgeWeight), see [`NormalizedAdjacency`](crate::NormalizedAdjacency).
#[derive(Clone, Debug, PartialEq)]
pub struct Graph<const N: usize> {
    keypoints: [Keypoint; N],
    descriptors: [Descriptor; N],
    source: [u32; N],
    len: usize,
    capacity: usize,
    image: ImageSize,
}

impl<const N: usize> Graph<N> {
    /// The capacity `N`.
    pub const CAPACITY: usize = N;

    /// Builds the graph of the `N` strongest keypoints.
    ///
    /// Every input keypoint is checked, chosen or not.
    ///
    /// # Errors
    /// - [`GraphError::EmptyImage`] if `image` has a zero side;
    /// - [`GraphError::LengthMismatch`] if the slices differ in length;
    /// - [`GraphError::NonFinite`] / [`GraphError::OutOfImage`] naming the first bad keypoint;
    /// - [`GraphError::TooFewNodes`] for fewer than [`MIN_NODES`] keypoints.
    pub fn from_features(
        image: ImageSize,
        keypoints: &[Keypoint],
        descriptors: &[Descriptor],
    ) -> Result<Self, GraphError> {
        let mut graph = Self::new();
        graph.rebuild(image, keypoints, descriptors)?;
        Ok(graph)
    }

    /// A graph with no nodes (image size 0 x 0): storage for [`rebuild`](Self::rebuild).
    ///
    /// `const` and all zero bytes, so a `static` of it lands in `.bss` and is never built on
    /// a stack: at `N = 256` a graph is 39 KiB, and returning one by value from
    /// [`from_features`](Self::from_features) costs a few copies of it on the stack.
    pub const fn new() -> Self {
        const {
            assert!(
                N >= MIN_NODES,
                "a graph needs a capacity of at least MIN_NODES"
            );
            assert!(N <= u32::MAX as usize, "graph capacity too large");
        }
        Self {
            keypoints: [Keypoint::at(0.0, 0.0, 0.0); N],
            descriptors: [Descriptor::ZERO; N],
            source: [0; N],
            len: 0,
            capacity: N,
            image: ImageSize::new(0, 0),
        }
    }

    /// Builds the graph of the `N` strongest keypoints in place, as
    /// [`from_features`](Self::from_features) does (same checks, same result).
    ///
    /// # Errors
    /// As [`from_features`](Self::from_features); the graph is then left with no nodes.
    pub fn rebuild(
        &mut self,
        image: ImageSize,
        keypoints: &[Keypoint],
        descriptors: &[Descriptor],
    ) -> Result<(), GraphError> {
        self.rebuild_with_capacity(N, image, keypoints, descriptors)
    }

    /// Builds the graph of the `capacity` strongest keypoints in place (`capacity <= N`): the
    /// graph [`Graph::<capacity>::rebuild`](Self::rebuild) would build, bit for bit, held in
    /// storage of `N`. One `Graph<N>` thus serves every capacity up to `N` chosen at run time
    /// (a map's node count).
    ///
    /// # Errors
    /// [`GraphError::BadCapacity`] if `capacity` is below [`MIN_NODES`] or above `N`, else as
    /// [`from_features`](Self::from_features); the graph is then left with no nodes.
    pub fn rebuild_with_capacity(
        &mut self,
        capacity: usize,
        image: ImageSize,
        keypoints: &[Keypoint],
        descriptors: &[Descriptor],
    ) -> Result<(), GraphError> {
        self.len = 0;
        if !(MIN_NODES..=N).contains(&capacity) {
            return Err(GraphError::BadCapacity {
                capacity,
                storage: N,
            });
        }
        self.capacity = capacity;
        if image.width == 0 || image.height == 0 {
            return Err(GraphError::EmptyImage);
        }
        if keypoints.len() != descriptors.len() {
            return Err(GraphError::LengthMismatch {
                keypoints: keypoints.len(),
                descriptors: descriptors.len(),
            });
        }
        for (index, kp) in keypoints.iter().enumerate() {
            if !kp.is_finite() {
                return Err(GraphError::NonFinite { index });
            }
            if !image.contains(kp.x, kp.y) {
                return Err(GraphError::OutOfImage { index });
            }
        }
        if keypoints.len() < MIN_NODES {
            return Err(GraphError::TooFewNodes {
                found: keypoints.len(),
                required: MIN_NODES,
            });
        }
        if u32::try_from(keypoints.len()).is_err() {
            return Err(GraphError::TooManyKeypoints {
                found: keypoints.len(),
            });
        }

        // The chosen indices go into `source` first, then are sorted there.
        let len = select_strongest(keypoints, &mut self.source[..capacity]);
        let chosen = self.source.get_mut(..len).unwrap_or_default();
        chosen.sort_unstable_by(|&a, &b| stronger(keypoints, a, b));
        self.source[len..].fill(u32::MAX);
        self.keypoints[len..].fill(Keypoint::default());
        self.descriptors[len..].fill(Descriptor::ZERO);
        let slots = self.keypoints.iter_mut().zip(self.descriptors.iter_mut());
        for ((kp_slot, desc_slot), &src) in slots.zip(&self.source[..len]) {
            let src_index = src as usize;
            if let (Some(kp), Some(desc)) = (keypoints.get(src_index), descriptors.get(src_index)) {
                *kp_slot = *kp;
                *desc_slot = *desc;
            }
        }
        self.len = len;
        self.image = image;
        Ok(())
    }

    /// The graph as the stages take it: its nodes, image and capacity, borrowed.
    pub fn view(&self) -> GraphView<'_> {
        GraphView::new(
            self.keypoints(),
            self.descriptors(),
            self.source_indices(),
            self.image,
            self.capacity,
        )
    }

    /// Number of used slots (nodes).
    pub const fn len(&self) -> usize {
        self.len
    }

    /// The most nodes the last build kept: `N`, or the capacity given to
    /// [`rebuild_with_capacity`](Self::rebuild_with_capacity).
    pub const fn capacity(&self) -> usize {
        self.capacity
    }

    /// `false` for a built graph (at least [`MIN_NODES`] nodes); `true` only for
    /// [`Graph::new`] and after a failed [`rebuild`](Self::rebuild).
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The image the keypoints come from.
    pub const fn image(&self) -> ImageSize {
        self.image
    }

    /// The nodes' keypoints, strongest first.
    pub fn keypoints(&self) -> &[Keypoint] {
        self.keypoints.get(..self.len).unwrap_or_default()
    }

    /// The nodes' descriptors, in node order.
    pub fn descriptors(&self) -> &[Descriptor] {
        self.descriptors.get(..self.len).unwrap_or_default()
    }

    /// For each node, the index of its keypoint in the slices the graph was built from.
    pub fn source_indices(&self) -> &[u32] {
        self.source.get(..self.len).unwrap_or_default()
    }

    /// `true` for the used slots, `false` for padding.
    pub fn mask(&self) -> [bool; N] {
        core::array::from_fn(|i| i < self.len)
    }
}

impl<const N: usize> Default for Graph<N> {
    /// [`Graph::new`].
    fn default() -> Self {
        Self::new()
    }
}

/// Total order "a is stronger than b": larger response first, then smaller input index.
fn stronger(keypoints: &[Keypoint], a: u32, b: u32) -> Ordering {
    let ra = keypoints
        .get(a as usize)
        .map_or(f32::NEG_INFINITY, |k| k.response);
    let rb = keypoints
        .get(b as usize)
        .map_or(f32::NEG_INFINITY, |k| k.response);
    rb.total_cmp(&ra).then(a.cmp(&b))
}

/// Writes the indices of the `min(out.len(), keypoints.len())` strongest keypoints into `out`
/// (in no particular order) and returns how many were written. A binary heap whose root is
/// the weakest kept keypoint: O(M log N) time, no allocation.
fn select_strongest(keypoints: &[Keypoint], out: &mut [u32]) -> usize {
    let n = out.len();
    // `weaker(a, b)`: a would be evicted before b.
    let weaker = |a: u32, b: u32| stronger(keypoints, a, b) == Ordering::Greater;
    let mut len = 0usize;
    for index in 0..keypoints.len() as u32 {
        if len < n {
            // Sift up.
            let mut child = len;
            out[child] = index;
            len += 1;
            while child > 0 {
                let parent = (child - 1) / 2;
                if weaker(out[child], out[parent]) {
                    out.swap(child, parent);
                    child = parent;
                } else {
                    break;
                }
            }
        } else if weaker(out[0], index) {
            // Replace the weakest and sift down.
            out[0] = index;
            let mut parent = 0usize;
            loop {
                let (l, r) = (2 * parent + 1, 2 * parent + 2);
                let mut weakest = parent;
                if l < len && weaker(out[l], out[weakest]) {
                    weakest = l;
                }
                if r < len && weaker(out[r], out[weakest]) {
                    weakest = r;
                }
                if weakest == parent {
                    break;
                }
                out.swap(parent, weakest);
                parent = weakest;
            }
        }
    }
    len
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kp(x: f32, y: f32, r: f32) -> Keypoint {
        Keypoint::at(x, y, r)
    }

    const IMG: ImageSize = ImageSize::new(100, 80);

    #[test]
    fn keeps_the_strongest_with_index_tie_break() {
        let kps = [
            kp(1., 1., 0.5),
            kp(2., 2., 0.9),
            kp(3., 3., 0.5),
            kp(4., 4., 0.1),
            kp(5., 5., 0.5),
        ];
        let descs: [Descriptor; 5] = core::array::from_fn(|i| Descriptor([i as u8; 128]));
        let g = Graph::<3>::from_features(IMG, &kps, &descs).unwrap();
        assert_eq!(g.source_indices(), &[1, 0, 2]);
        assert_eq!(g.descriptors()[1], descs[0]);
        assert_eq!(g.mask(), [true; 3]);
        let g = Graph::<8>::from_features(IMG, &kps, &descs).unwrap();
        assert_eq!(g.len(), 5);
        assert_eq!(g.source_indices(), &[1, 0, 2, 4, 3]);
        assert_eq!(
            g.mask(),
            [true, true, true, true, true, false, false, false]
        );
    }

    #[test]
    fn a_smaller_capacity_builds_the_graph_of_that_capacity() {
        let kps: [Keypoint; 9] =
            core::array::from_fn(|i| kp(i as f32, 2.0 * i as f32, ((i * 7) % 5) as f32));
        let descs: [Descriptor; 9] = core::array::from_fn(|i| Descriptor([i as u8; 128]));
        let small = Graph::<4>::from_features(IMG, &kps, &descs).unwrap();
        let mut big = Graph::<8>::new();
        big.rebuild_with_capacity(4, IMG, &kps, &descs).unwrap();
        assert_eq!((big.capacity(), small.capacity()), (4, 4));
        assert_eq!(big.view(), small.view());
        assert_eq!(
            big.rebuild_with_capacity(9, IMG, &kps, &descs),
            Err(GraphError::BadCapacity {
                capacity: 9,
                storage: 8
            })
        );
        assert!(big.is_empty());
        assert!(big.rebuild_with_capacity(2, IMG, &kps, &descs).is_err());
        big.rebuild(IMG, &kps, &descs).unwrap();
        assert_eq!((big.capacity(), big.len()), (8, 8));
    }

    #[test]
    fn refuses_bad_input() {
        let d = [Descriptor::ZERO; 4];
        let good = [
            kp(0., 0., 1.),
            kp(99.4, 79.4, 1.),
            kp(50., 50., 1.),
            kp(-0.5, 10., 1.),
        ];
        assert!(Graph::<4>::from_features(IMG, &good, &d).is_ok());
        assert_eq!(
            Graph::<4>::from_features(IMG, &good[..3], &d),
            Err(GraphError::LengthMismatch {
                keypoints: 3,
                descriptors: 4
            })
        );
        assert_eq!(
            Graph::<4>::from_features(IMG, &good[..2], &d[..2]),
            Err(GraphError::TooFewNodes {
                found: 2,
                required: 3
            })
        );
        let mut bad = good;
        bad[2].x = 99.5;
        assert_eq!(
            Graph::<4>::from_features(IMG, &bad, &d),
            Err(GraphError::OutOfImage { index: 2 })
        );
        bad[1].response = f32::NAN;
        assert_eq!(
            Graph::<4>::from_features(IMG, &bad, &d),
            Err(GraphError::NonFinite { index: 1 })
        );
        assert_eq!(
            Graph::<4>::from_features(ImageSize::new(0, 5), &good, &d),
            Err(GraphError::EmptyImage)
        );
    }
}
