//! The paper's baseline retrieval: every map image scored by descriptor distances.

use floor_db::Map;
use floor_graph::{Descriptor, GraphView};
use heapless::Vec as HVec;

use super::{Retrieval, insert_ranked};
use crate::error::LocalizeError;
use crate::vocabulary::config::MAX_NEIGHBOURS;
use crate::vocabulary::prior::Prior;

/// The paper's baseline ([`Strategy::Baseline`](crate::Strategy::Baseline)): for every map
/// image, the mean over the frame's nodes of the distance to the nearest of the image's
/// descriptors; the `k` smallest win. Exhaustive and slow on purpose: it is the accuracy
/// yardstick and the speed comparison. Needs full descriptors (a map with compressed
/// keypoints gives no candidates) and no buffers.
#[derive(Clone, Copy, Debug, Default)]
pub struct BaselineScan;

impl Retrieval for BaselineScan {
    type Buffers<'s> = ();

    fn retrieve(
        &self,
        map: &Map<'_>,
        graph: GraphView<'_>,
        (): (),
        k: usize,
        prior: Option<&Prior>,
    ) -> Result<HVec<u32, MAX_NEIGHBOURS>, LocalizeError> {
        let mut best: HVec<(f32, u32), MAX_NEIGHBOURS> = HVec::new();
        // A map image's keypoints past the graph's capacity are not compared.
        let capacity = graph.capacity();
        for image in 0..map.len() {
            if prior.is_some_and(|p| !p.admits(map, image as u32)) {
                continue;
            }
            let Some(stored) = map.keypoints(image) else {
                continue;
            };
            if stored.is_empty() || stored.descriptor(0).is_none() {
                continue;
            }
            let mut total = 0.0f32;
            for q in graph.descriptors() {
                let nearest = (0..stored.len().min(capacity))
                    .filter_map(|j| stored.descriptor(j))
                    .map(|d| q.distance_squared(&Descriptor(*d)))
                    .min()
                    .unwrap_or(u32::MAX);
                total += floor_graph::math::sqrt(nearest as f32);
            }
            let score = total / graph.len() as f32;
            insert_ranked(&mut best, k, (score, image as u32), |new, old| new < old);
        }
        Ok(best.iter().map(|&(_, i)| i).collect())
    }
}
