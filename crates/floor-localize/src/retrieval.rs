//! Retrieval strategies: which map images a frame is matched against.

use floor_db::Map;
use floor_gcn::{Weights, embed};
use floor_graph::Graph;
use heapless::Vec as HVec;

use crate::LocalizeError;
use crate::stage::{MAX_NEIGHBOURS, Scratch};

/// Chooses the `k` map images a frame is matched against, best first.
pub trait Retrieval {
    /// The `k` best map images for `graph`.
    ///
    /// # Errors
    /// Whatever the strategy's stages refuse (encoder, map search).
    fn retrieve<const N: usize>(
        &self,
        map: &Map<'_>,
        graph: &Graph<N>,
        scratch: &mut Scratch<N>,
        k: usize,
    ) -> Result<HVec<u32, MAX_NEIGHBOURS>, LocalizeError>;
}

/// The paper's retrieval: embed the graph, take the `k` nearest map embeddings.
#[derive(Clone, Copy, Debug)]
pub struct EmbeddingKnn<'w> {
    /// The encoder's weights (the ones the map was built with).
    pub weights: Weights<'w>,
}

impl Retrieval for EmbeddingKnn<'_> {
    fn retrieve<const N: usize>(
        &self,
        map: &Map<'_>,
        graph: &Graph<N>,
        scratch: &mut Scratch<N>,
        k: usize,
    ) -> Result<HVec<u32, MAX_NEIGHBOURS>, LocalizeError> {
        let embedding = embed(&self.weights, graph, &mut scratch.gcn)?;
        let hits = map.search(embedding.as_slice(), k)?;
        Ok(hits.iter().map(|h| h.image).collect())
    }
}

/// The paper's baseline: for every map image, the mean over the frame's nodes of the
/// distance to the nearest of the image's descriptors; the `k` smallest win. Exhaustive and
/// slow on purpose: it is the accuracy yardstick and the speed comparison.
#[derive(Clone, Copy, Debug, Default)]
pub struct BaselineScan;

impl Retrieval for BaselineScan {
    fn retrieve<const N: usize>(
        &self,
        map: &Map<'_>,
        graph: &Graph<N>,
        _scratch: &mut Scratch<N>,
        k: usize,
    ) -> Result<HVec<u32, MAX_NEIGHBOURS>, LocalizeError> {
        let mut best: HVec<(f32, u32), MAX_NEIGHBOURS> = HVec::new();
        for image in 0..map.len() {
            let Some(stored) = map.keypoints(image) else {
                continue;
            };
            if stored.is_empty() {
                continue;
            }
            let mut total = 0.0f32;
            for q in graph.descriptors() {
                let nearest = (0..stored.len().min(N))
                    .filter_map(|j| stored.descriptor(j))
                    .map(|d| q.distance_squared(&floor_graph::Descriptor(*d)))
                    .min()
                    .unwrap_or(u32::MAX);
                total += floor_graph::math::sqrt(nearest as f32);
            }
            let score = total / graph.len() as f32;
            let at = best
                .iter()
                .position(|&(s, _)| s > score)
                .unwrap_or(best.len());
            if at < k {
                if best.len() == k {
                    best.pop();
                }
                let _ = best.insert(at, (score, image as u32));
            }
        }
        Ok(best.iter().map(|&(_, i)| i).collect())
    }
}
