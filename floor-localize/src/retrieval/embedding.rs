//! The paper's retrieval: embed the frame's graph, take the map's nearest embeddings.

use core::mem::size_of;

use floor_db::Map;
use floor_gcn::{Weights, embed_rows};
use floor_graph::GraphView;
use floor_graph::NormalizedAdjacency;
use heapless::Vec as HVec;

use super::Retrieval;
use crate::arena::Arena;
use crate::error::LocalizeError;
use crate::vocabulary::config::MAX_NEIGHBOURS;
use crate::vocabulary::prior::Prior;

/// Width of the encoder's node-feature rows: floor-gcn's default scratch width.
const ENCODER_WIDTH: usize = 64;

/// One node's row of encoder activations.
type EncoderRow = [f32; ENCODER_WIDTH];

/// The paper's retrieval: embed the graph, take the `k` nearest map embeddings (exactly, or
/// through the map's inverted file with `probes` lists).
#[derive(Clone, Copy, Debug)]
pub struct EmbeddingKnn<'w> {
    /// The encoder's weights (the ones the map was built with).
    pub weights: Weights<'w>,
    /// Probe this many inverted-file lists instead of scanning every embedding (`None`:
    /// exact). Needs a map with an inverted file.
    pub probes: Option<usize>,
}

/// One node's share of the normalised adjacency's buffer.
type AdjacencyRow = [f32; NormalizedAdjacency::FLOATS_PER_NODE];

/// The encoder's working memory ([`Scratch::encoder`](crate::Scratch::encoder)): its two
/// activation buffers and the normalised adjacency's buffer, one row per graph node each.
#[derive(Debug)]
pub struct EncoderBuffers<'s> {
    product: &'s mut [EncoderRow],
    features: &'s mut [EncoderRow],
    adjacency: &'s mut [AdjacencyRow],
}

impl<'s> EncoderBuffers<'s> {
    /// Bytes of the arena per graph node.
    pub(crate) const BYTES_PER_NODE: usize =
        2 * size_of::<EncoderRow>() + size_of::<AdjacencyRow>();

    /// The buffers, carved from `arena`.
    pub(crate) fn carve(arena: &mut Arena<'s>) -> Self {
        Self {
            product: arena.per_node(),
            features: arena.per_node(),
            adjacency: arena.per_node(),
        }
    }

    /// Rows of each buffer.
    #[cfg(test)]
    pub(crate) fn rows(&self) -> [usize; 3] {
        [
            self.product.len(),
            self.features.len(),
            self.adjacency.len(),
        ]
    }
}

impl Retrieval for EmbeddingKnn<'_> {
    type Buffers<'s> = EncoderBuffers<'s>;

    fn retrieve(
        &self,
        map: &Map<'_>,
        graph: GraphView<'_>,
        buffers: EncoderBuffers<'_>,
        k: usize,
        prior: Option<&Prior>,
    ) -> Result<HVec<u32, MAX_NEIGHBOURS>, LocalizeError> {
        let EncoderBuffers {
            product,
            features,
            adjacency,
        } = buffers;
        let adjacency = adjacency.as_flattened_mut();
        let embedding = embed_rows(&self.weights, graph, product, features, adjacency)?;
        let hits = match (prior, self.probes) {
            (Some(p), _) => map.search_near(embedding.as_slice(), k, [p.x, p.y], p.radius)?,
            (None, Some(probes)) => map.search_ivf(embedding.as_slice(), k, probes)?,
            (None, None) => map.search(embedding.as_slice(), k)?,
        };
        Ok(hits.iter().map(|h| h.image).collect())
    }
}
