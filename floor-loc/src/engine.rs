//! The part of a [`FrameLocalizer`](crate::FrameLocalizer) that holds per-node memory: the
//! graph, the scratch buffers and the Localizer, for the node count read from the map.
//!
//! The stages take the graph as a [`GraphView`](floor_graph::GraphView) and the scratch as a
//! [`ScratchView`](floor_localize::ScratchView), whose lengths are run-time values: one
//! storage of [`MAX_NODES`] serves every one of the [`NODE_COUNTS`], the graph built with
//! the map's count as its capacity, through one compiled path.

use floor_gcn::{Scratch as GcnScratch, Weights};
use floor_graph::{Descriptor, Graph, GraphError, ImageSize, Keypoint};
use floor_localize::{Fix, LocalizeError, Localizer, MAX_NODES, Prediction, Prior, Scratch};
use rand_pcg::Pcg64;

use crate::located::Search;

/// Node counts a [`FrameLocalizer`](crate::FrameLocalizer) accepts (those maps are built
/// with); a map built with another count is refused.
pub const NODE_COUNTS: [usize; 8] = [16, 32, 64, 128, 192, 256, 320, 512];

// Every supported count fits the storage.
const _: () = assert!(NODE_COUNTS[NODE_COUNTS.len() - 1] <= MAX_NODES);

/// One frame's graph and Localizer calls, for graphs of `nodes` nodes.
pub(crate) struct Engine<'a> {
    localizer: Localizer<'a>,
    nodes: usize,
    graph: Box<Graph<MAX_NODES>>,
    scratch: Box<Scratch<MAX_NODES>>,
    gcn: Box<GcnScratch<MAX_NODES>>,
}

impl<'a> Engine<'a> {
    /// The engine of `nodes` nodes per graph, or `None` if that is not one of
    /// [`NODE_COUNTS`].
    pub(crate) fn new(nodes: usize, localizer: Localizer<'a>) -> Option<Self> {
        NODE_COUNTS.contains(&nodes).then(|| Self {
            localizer,
            nodes,
            graph: Box::new(Graph::new()),
            scratch: Box::new(Scratch::new()),
            gcn: Box::new(GcnScratch::new()),
        })
    }

    /// Graph nodes per frame.
    pub(crate) fn nodes(&self) -> usize {
        self.nodes
    }

    /// Builds the frame's graph from its keypoints and descriptors.
    pub(crate) fn graph(
        &mut self,
        size: ImageSize,
        keypoints: &[Keypoint],
        descriptors: &[Descriptor],
    ) -> Result<(), GraphError> {
        self.graph
            .rebuild_with_capacity(self.nodes, size, keypoints, descriptors)
    }

    /// Embeds the graph once more, for timing only (the Localizer embeds again and reports
    /// any error itself).
    pub(crate) fn embed(&mut self, weights: &Weights<'_>) {
        let _ = floor_gcn::embed(weights, self.graph.view(), &mut self.gcn);
    }

    /// Localizes the graph: the whole map, near `prior`, or tracked from `prior` and
    /// `prediction`.
    pub(crate) fn solve(
        &mut self,
        search: Search,
        prior: &Prior,
        prediction: Option<&Prediction>,
        rng: &mut Pcg64,
    ) -> Result<Fix, LocalizeError> {
        let (graph, scratch) = (self.graph.view(), &mut *self.scratch);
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
            let engine = Engine::new(nodes, localizer).unwrap();
            assert_eq!(engine.nodes(), nodes);
        }
        for nodes in [0, 8, 100, 257, 1024] {
            assert!(Engine::new(nodes, localizer).is_none(), "{nodes}");
        }
    }

    #[test]
    fn a_frame_localizer_can_move_to_another_thread() {
        fn send<T: Send>() {}
        send::<crate::FrameLocalizer<'static>>();
    }
}
