//! The part of a [`FrameLocalizer`](crate::FrameLocalizer) that depends on the graph's node
//! count: the graph, the scratch buffers and the Localizer for one `N`, chosen at run time.
//!
//! A graph's node count is a compile-time constant (`Graph<N>`, `Scratch<N>`), a map's is
//! read from its file. [`AnyEngine`] holds the engine of one of the [`NODE_COUNTS`] and
//! lends it as an [`Engine`] trait object, so only its three matches name the counts.
//!
//! The engine is owned as an enum of the concrete types rather than a `Box<dyn Engine + 'a>`:
//! the compiler assumes a trait object's destructor may use `'a`, so callers would have to
//! keep the map and weights bytes borrowed until the `FrameLocalizer` is dropped. The enum's
//! variants have no destructor that reads them, so the borrow may end with the last use.

use floor_gcn::{Scratch as GcnScratch, Weights};
use floor_graph::{Descriptor, Graph, GraphError, ImageSize, Keypoint};
use floor_localize::{Fix, LocalizeError, Localizer, Prediction, Prior, Scratch};
use rand_pcg::Pcg64;

use crate::located::Search;

/// Node counts a [`FrameLocalizer`](crate::FrameLocalizer) is compiled for (a graph's size is
/// a compile-time constant); a map built with another count is refused.
pub const NODE_COUNTS: [usize; 8] = [16, 32, 64, 128, 192, 256, 320, 512];

/// One frame's graph and Localizer calls, for the node count the engine was made for.
pub(crate) trait Engine<'a> {
    /// Graph nodes per frame.
    fn nodes(&self) -> usize;

    /// Builds the frame's graph from its keypoints and descriptors.
    fn graph(
        &mut self,
        size: ImageSize,
        keypoints: &[Keypoint],
        descriptors: &[Descriptor],
    ) -> Result<(), GraphError>;

    /// Embeds the graph once more, for timing only (the Localizer embeds again and reports
    /// any error itself).
    fn embed(&mut self, weights: &Weights<'_>);

    /// Localizes the graph: the whole map, near `prior`, or tracked from `prior` and
    /// `prediction`.
    fn solve(
        &mut self,
        search: Search,
        prior: &Prior,
        prediction: Option<&Prediction>,
        rng: &mut Pcg64,
    ) -> Result<Fix, LocalizeError>;
}

/// The engine of one of the [`NODE_COUNTS`].
pub(crate) enum AnyEngine<'a> {
    N16(Box<Nodes<'a, 16>>),
    N32(Box<Nodes<'a, 32>>),
    N64(Box<Nodes<'a, 64>>),
    N128(Box<Nodes<'a, 128>>),
    N192(Box<Nodes<'a, 192>>),
    N256(Box<Nodes<'a, 256>>),
    N320(Box<Nodes<'a, 320>>),
    N512(Box<Nodes<'a, 512>>),
}

impl<'a> AnyEngine<'a> {
    /// The engine of `nodes` nodes per graph, or `None` if that is not one of
    /// [`NODE_COUNTS`].
    pub(crate) fn new(nodes: usize, localizer: Localizer<'a>) -> Option<Self> {
        Some(match nodes {
            16 => Self::N16(Nodes::boxed(localizer)),
            32 => Self::N32(Nodes::boxed(localizer)),
            64 => Self::N64(Nodes::boxed(localizer)),
            128 => Self::N128(Nodes::boxed(localizer)),
            192 => Self::N192(Nodes::boxed(localizer)),
            256 => Self::N256(Nodes::boxed(localizer)),
            320 => Self::N320(Nodes::boxed(localizer)),
            512 => Self::N512(Nodes::boxed(localizer)),
            _ => return None,
        })
    }

    /// The engine, to read.
    pub(crate) fn get(&self) -> &dyn Engine<'a> {
        match self {
            Self::N16(e) => &**e,
            Self::N32(e) => &**e,
            Self::N64(e) => &**e,
            Self::N128(e) => &**e,
            Self::N192(e) => &**e,
            Self::N256(e) => &**e,
            Self::N320(e) => &**e,
            Self::N512(e) => &**e,
        }
    }

    /// The engine, to run.
    pub(crate) fn get_mut(&mut self) -> &mut dyn Engine<'a> {
        match self {
            Self::N16(e) => &mut **e,
            Self::N32(e) => &mut **e,
            Self::N64(e) => &mut **e,
            Self::N128(e) => &mut **e,
            Self::N192(e) => &mut **e,
            Self::N256(e) => &mut **e,
            Self::N320(e) => &mut **e,
            Self::N512(e) => &mut **e,
        }
    }
}

/// The graph, the scratch buffers and the Localizer for graphs of `N` nodes.
pub(crate) struct Nodes<'a, const N: usize> {
    localizer: Localizer<'a>,
    graph: Box<Graph<N>>,
    scratch: Box<Scratch<N>>,
    gcn: Box<GcnScratch<N>>,
}

impl<'a, const N: usize> Nodes<'a, N> {
    fn boxed(localizer: Localizer<'a>) -> Box<Self> {
        Box::new(Self {
            localizer,
            graph: Box::new(Graph::new()),
            scratch: Box::new(Scratch::new()),
            gcn: Box::new(GcnScratch::new()),
        })
    }
}

impl<'a, const N: usize> Engine<'a> for Nodes<'a, N> {
    fn nodes(&self) -> usize {
        N
    }

    fn graph(
        &mut self,
        size: ImageSize,
        keypoints: &[Keypoint],
        descriptors: &[Descriptor],
    ) -> Result<(), GraphError> {
        *self.graph = Graph::from_features(size, keypoints, descriptors)?;
        Ok(())
    }

    fn embed(&mut self, weights: &Weights<'_>) {
        let _ = floor_gcn::embed(weights, &self.graph, &mut self.gcn);
    }

    fn solve(
        &mut self,
        search: Search,
        prior: &Prior,
        prediction: Option<&Prediction>,
        rng: &mut Pcg64,
    ) -> Result<Fix, LocalizeError> {
        let (graph, scratch) = (&*self.graph, &mut *self.scratch);
        match search {
            Search::Tracked => self.localizer.track(graph, prior, prediction, scratch, rng),
            Search::Near => self.localizer.locate_near(graph, prior, scratch, rng),
            Search::Global => self.localizer.locate(graph, scratch, rng),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use floor_fixture::{Floor, map_file, weights_file};
    use floor_graph::Camera;
    use rand_core::SeedableRng;

    #[test]
    fn every_node_count_has_an_engine_and_no_other() {
        let mut rng = Pcg64::seed_from_u64(1);
        let camera = Camera::ideal(160, 120, 0.0005);
        let floor = Floor::random(&mut rng, 800, 0.14, 0.05);
        let weights = weights_file(&mut rng).unwrap();
        let map = map_file::<32>(&floor, &weights, camera, 2, 0.02, &mut rng, |_| {}).unwrap();
        let localizer = Localizer::new(
            Weights::parse(&weights).unwrap(),
            floor_db::Map::parse(&map.bytes).unwrap(),
            floor_localize::Config::default(),
        )
        .unwrap();
        for nodes in NODE_COUNTS {
            let engine = AnyEngine::new(nodes, localizer).unwrap();
            assert_eq!(engine.get().nodes(), nodes);
        }
        for nodes in [0, 8, 100, 257, 1024] {
            assert!(AnyEngine::new(nodes, localizer).is_none(), "{nodes}");
        }
    }

    #[test]
    fn a_frame_localizer_can_move_to_another_thread() {
        fn send<T: Send>() {}
        send::<crate::FrameLocalizer<'static>>();
    }
}
