//! Retrieval strategies: which map images a frame is matched against.

use floor_db::{Map, MapError, tag};
use floor_gcn::{Weights, embed_rows};
use floor_graph::container::ContainerError;
use floor_graph::{Descriptor, Graph};
use heapless::Vec as HVec;

use crate::LocalizeError;
use crate::stage::{MAX_NEIGHBOURS, Scratch};

/// Most index entries one frame descriptor votes through.
pub const MAX_VOTES_PER_NODE: usize = 8;

/// A pose prior (tracking mode): only map images whose pose lies within `radius` metres of
/// `(x, y)` are retrieved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prior {
    /// Camera position `x`, metres, map frame.
    pub x: f64,
    /// Camera position `y`, metres, map frame.
    pub y: f64,
    /// Search radius, metres.
    pub radius: f64,
}

impl Prior {
    pub(crate) fn admits(&self, map: &Map<'_>, image: u32) -> bool {
        map.pose(image as usize).is_some_and(|p| {
            let (dx, dy) = (p[0] - self.x, p[1] - self.y);
            dx * dx + dy * dy <= self.radius * self.radius
        })
    }
}

/// Chooses the `k` map images a frame is matched against, best first.
pub trait Retrieval {
    /// The (at most) `k` best map images for `graph`, restricted to `prior` if given.
    ///
    /// # Errors
    /// Whatever the strategy's stages refuse (encoder, map search, a missing index).
    fn retrieve<const N: usize>(
        &self,
        map: &Map<'_>,
        graph: &Graph<N>,
        scratch: &mut Scratch<N>,
        k: usize,
        prior: Option<&Prior>,
    ) -> Result<HVec<u32, MAX_NEIGHBOURS>, LocalizeError>;
}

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

impl Retrieval for EmbeddingKnn<'_> {
    fn retrieve<const N: usize>(
        &self,
        map: &Map<'_>,
        graph: &Graph<N>,
        scratch: &mut Scratch<N>,
        k: usize,
        prior: Option<&Prior>,
    ) -> Result<HVec<u32, MAX_NEIGHBOURS>, LocalizeError> {
        let (product, features) = scratch.encoder();
        let embedding = embed_rows(&self.weights, graph, product, features)?;
        let hits = match (prior, self.probes) {
            (Some(p), _) => map.search_near(embedding.as_slice(), k, [p.x, p.y], p.radius)?,
            (None, Some(probes)) => map.search_ivf(embedding.as_slice(), k, probes)?,
            (None, None) => map.search(embedding.as_slice(), k)?,
        };
        Ok(hits.iter().map(|h| h.image).collect())
    }
}

/// Feature voting (Micro-GPS style): each frame descriptor, projected by the map's PCA,
/// looks up its `neighbours` nearest entries in the map's descriptor index and votes once for
/// each image they belong to; the `k` images with most votes win (ties to the lower index).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FeatureVoting {
    /// Index entries each frame descriptor votes through, `1..=MAX_VOTES_PER_NODE`.
    pub neighbours: usize,
    /// kd-tree leaves visited per lookup (best bin first); more is slower and nearer exact.
    pub leaves: usize,
    /// Only the frame's `voters` strongest nodes vote (0: every node). The map's index holds
    /// each image's strongest descriptors, so a frame's weak nodes rarely have their match
    /// in it and mostly add votes for wrong images.
    pub voters: usize,
}

impl Default for FeatureVoting {
    /// 4 neighbours, 4 leaves, the 64 strongest nodes vote.
    fn default() -> Self {
        Self {
            neighbours: 4,
            leaves: 4,
            voters: 64,
        }
    }
}

/// The error for a map without the named section.
pub(crate) fn missing(tag: floor_graph::container::Tag) -> LocalizeError {
    LocalizeError::Map(MapError::Container(ContainerError::MissingSection { tag }))
}

impl Retrieval for FeatureVoting {
    fn retrieve<const N: usize>(
        &self,
        map: &Map<'_>,
        graph: &Graph<N>,
        scratch: &mut Scratch<N>,
        k: usize,
        prior: Option<&Prior>,
    ) -> Result<HVec<u32, MAX_NEIGHBOURS>, LocalizeError> {
        let (Some(pca), Some(index)) = (map.pca(), map.vote_index()) else {
            return Err(missing(tag::VIDX));
        };
        let (votes, projector) = scratch.voting();
        projector.load(pca);
        let m = self.neighbours.clamp(1, MAX_VOTES_PER_NODE);
        let dims = index.dims().min(floor_db::MAX_PCA_DIMS);
        let mut cast = 0usize;
        let voters = match self.voters {
            0 => graph.len(),
            v => v.min(graph.len()),
        };
        // Graph nodes are strongest first.
        for (node, d) in graph.descriptors().iter().take(voters).enumerate() {
            let mut code = [0u8; floor_db::MAX_PCA_DIMS];
            projector.project(&d.0, &mut code[..dims]);
            let hits = index.nearest(&code[..dims], m, self.leaves.max(1));
            let Some(slots) = votes.get_mut(node) else {
                break;
            };
            let mut used = 0;
            for h in &hits {
                if prior.is_some_and(|p| !p.admits(map, h.image))
                    || slots[..used].contains(&h.image)
                {
                    continue;
                }
                slots[used] = h.image;
                used += 1;
            }
            // Unused slots hold u32::MAX, which names no image.
            slots[used..].fill(u32::MAX);
            cast = node + 1;
        }
        let votes = votes[..cast].as_flattened_mut();
        votes.sort_unstable();
        Ok(top_by_votes(votes, k))
    }
}

/// The `k` most frequent values of sorted `votes` (ignoring `u32::MAX`), most first, ties to
/// the lower value.
fn top_by_votes(votes: &[u32], k: usize) -> HVec<u32, MAX_NEIGHBOURS> {
    let k = k.min(MAX_NEIGHBOURS);
    let mut best: HVec<(usize, u32), MAX_NEIGHBOURS> = HVec::new();
    let mut i = 0;
    while i < votes.len() {
        let image = votes[i];
        let mut j = i;
        while j < votes.len() && votes[j] == image {
            j += 1;
        }
        if image != u32::MAX {
            let count = j - i;
            // Images arrive in increasing order: a later one must have strictly more votes.
            let at = best
                .iter()
                .position(|&(c, _)| c < count)
                .unwrap_or(best.len());
            if at < k {
                if best.len() == k {
                    best.pop();
                }
                let _ = best.insert(at, (count, image));
            }
        }
        i = j;
    }
    best.iter().map(|&(_, image)| image).collect()
}

/// The paper's baseline: for every map image, the mean over the frame's nodes of the
/// distance to the nearest of the image's descriptors; the `k` smallest win. Exhaustive and
/// slow on purpose: it is the accuracy yardstick and the speed comparison. Needs full
/// descriptors (a map with compressed keypoints gives no candidates).
#[derive(Clone, Copy, Debug, Default)]
pub struct BaselineScan;

impl Retrieval for BaselineScan {
    fn retrieve<const N: usize>(
        &self,
        map: &Map<'_>,
        graph: &Graph<N>,
        _scratch: &mut Scratch<N>,
        k: usize,
        prior: Option<&Prior>,
    ) -> Result<HVec<u32, MAX_NEIGHBOURS>, LocalizeError> {
        let mut best: HVec<(f32, u32), MAX_NEIGHBOURS> = HVec::new();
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
                let nearest = (0..stored.len().min(N))
                    .filter_map(|j| stored.descriptor(j))
                    .map(|d| q.distance_squared(&Descriptor(*d)))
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

/// Tracking retrieval: the `k` map images whose camera positions lie nearest the prior's
/// position, within its radius, nearest first. No embedding and no descriptor is touched: the
/// map's spatial cells (when it has them) or its pose list give the images, so the cost is that
/// of the geometric verification that follows. Without a prior it retrieves nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct Nearest;

impl Nearest {
    /// The `k` (at most [`MAX_NEIGHBOURS`]) nearest map images to `prior`, nearest first.
    pub fn nearest(map: &Map<'_>, prior: &Prior, k: usize) -> HVec<u32, MAX_NEIGHBOURS> {
        let k = k.min(MAX_NEIGHBOURS);
        let mut best: HVec<(f64, u32), MAX_NEIGHBOURS> = HVec::new();
        let mut consider = |image: u32| {
            let Some(p) = map.pose(image as usize) else {
                return;
            };
            let (dx, dy) = (p[0] - prior.x, p[1] - prior.y);
            let d = dx * dx + dy * dy;
            // Written so that a NaN distance or radius admits nothing.
            let inside = d <= prior.radius * prior.radius;
            if !inside || best.iter().any(|&(_, i)| i == image) {
                return;
            }
            let at = best.iter().position(|&(s, _)| s > d).unwrap_or(best.len());
            if at < k {
                if best.len() == k {
                    best.pop();
                }
                let _ = best.insert(at, (d, image));
            }
        };
        match map.cells() {
            Some(cells) => {
                if let Some(([c0, c1], [r0, r1])) = cells.cover([prior.x, prior.y], prior.radius) {
                    for row in r0..=r1 {
                        for column in c0..=c1 {
                            cells.cell(column, row).for_each(&mut consider);
                        }
                    }
                }
            }
            None => (0..map.len() as u32).for_each(&mut consider),
        }
        best.iter().map(|&(_, i)| i).collect()
    }
}

impl Retrieval for Nearest {
    fn retrieve<const N: usize>(
        &self,
        map: &Map<'_>,
        _graph: &Graph<N>,
        _scratch: &mut Scratch<N>,
        k: usize,
        prior: Option<&Prior>,
    ) -> Result<HVec<u32, MAX_NEIGHBOURS>, LocalizeError> {
        Ok(prior.map_or_else(HVec::new, |p| Self::nearest(map, p, k)))
    }
}
