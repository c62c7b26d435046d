//! Retrieval recall@k on query sets, the measure of docs/ARCHITECTURE.md, "Retrieval" (a query
//! is found at `k` if one of its `k` nearest map embeddings covers at least half of its
//! footprint).

use std::ops::Range;

use floor_gcn::Weights;
use floor_graph::{Graph, NormalizedAdjacency};
use rayon::prelude::*;
use serde::Serialize;

use crate::TrainError;
use crate::data::{Floor, Frame};
use crate::graph::{MAX_NODES, check_nodes, dense_graph, mean_descriptor};
use crate::model::Model;

/// The `k` of every recall table.
pub const RECALL_KS: [usize; 4] = [1, 3, 5, 15];

/// Recall of one query set.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Recall {
    /// recall@k for each k of [`RECALL_KS`].
    pub at: [f64; 4],
    /// Mean reciprocal rank of the first relevant map image.
    pub mrr: f64,
    /// Queries counted (those with at least one relevant map image).
    pub queries: usize,
    /// Queries without any relevant map image (not counted).
    pub uncovered: usize,
}

impl Recall {
    /// recall@k for `k` in [`RECALL_KS`].
    pub fn at_k(&self, k: usize) -> f64 {
        RECALL_KS
            .iter()
            .position(|&x| x == k)
            .map_or(f64::NAN, |i| self.at[i])
    }

    /// Query-weighted mean of several recalls.
    pub fn pooled(parts: &[Recall]) -> Recall {
        let total: usize = parts.iter().map(|r| r.queries).sum();
        let mut out = Recall {
            queries: total,
            uncovered: parts.iter().map(|r| r.uncovered).sum(),
            ..Recall::default()
        };
        if total == 0 {
            return out;
        }
        for r in parts {
            let w = r.queries as f64 / total as f64;
            for (o, v) in out.at.iter_mut().zip(r.at) {
                *o += w * v;
            }
            out.mrr += w * r.mrr;
        }
        out
    }
}

/// How embeddings are made.
#[derive(Clone, Copy)]
pub enum Embedder<'a> {
    /// The trainer's own forward pass.
    Model(&'a Model),
    /// `floor_gcn::embed` on a weights file, as inference runs it.
    Weights(&'a Weights<'a>),
    /// The mean of the `N` strongest SIFT descriptors.
    MeanSift,
}

/// `floor_gcn::embed_rows` on each frame's graph of `nodes` nodes, with layers up to `W`
/// wide: one compiled encoder for every node count, the buffers allocated for `nodes`.
fn embed_weights<const W: usize>(
    weights: &Weights<'_>,
    floor: &Floor,
    frames: &[&Frame],
    nodes: usize,
) -> Result<Vec<Vec<f32>>, TrainError> {
    check_nodes(nodes)?;
    let size = floor.image_size();
    frames
        .par_iter()
        .map_init(
            || {
                (
                    Box::new(Graph::<MAX_NODES>::new()),
                    vec![[0.0f32; W]; nodes],
                    vec![[0.0f32; W]; nodes],
                    vec![0.0f32; NormalizedAdjacency::FLOATS_PER_NODE * nodes],
                )
            },
            |(graph, product, features, adjacency), f| {
                graph.rebuild_with_capacity(
                    nodes,
                    size,
                    &f.features.keypoints,
                    &f.features.descriptors,
                )?;
                let e = floor_gcn::embed_rows(weights, graph.view(), product, features, adjacency)?;
                Ok(e.as_slice().to_vec())
            },
        )
        .collect()
}

/// Embeds `frames` of `floor` with graphs of `nodes` nodes.
///
/// # Errors
/// Graph or encoder errors.
pub fn embed_frames(
    embedder: Embedder<'_>,
    floor: &Floor,
    frames: &[&Frame],
    nodes: usize,
) -> Result<Vec<Vec<f32>>, TrainError> {
    let size = floor.image_size();
    match embedder {
        Embedder::Model(model) => {
            let c = model.config;
            frames
                .par_iter()
                .map(|f| {
                    let g = dense_graph(&f.features, size, nodes, c.edge_weight, c.input_scale)?;
                    Ok(model.forward(&g).embedding)
                })
                .collect()
        }
        Embedder::Weights(w) => {
            // The one choice left to compile time: the encoder's row width.
            if w.config().widths().iter().skip(1).any(|&x| x > 64) {
                embed_weights::<256>(w, floor, frames, nodes)
            } else {
                embed_weights::<64>(w, floor, frames, nodes)
            }
        }
        Embedder::MeanSift => frames
            .par_iter()
            .map(|f| mean_descriptor(&f.features, size, nodes))
            .collect(),
    }
}

fn dist2(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Indices of `map` by squared Euclidean distance to `query`, nearest first (ties to the
/// lower index): the retrieval order recall is measured on.
pub fn ranking(query: &[f32], map: &[Vec<f32>]) -> Vec<usize> {
    let mut order: Vec<(f32, usize)> = map
        .iter()
        .enumerate()
        .map(|(j, m)| (dist2(query, m), j))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    order.into_iter().map(|(_, j)| j).collect()
}

/// Recall of the queries `queries` of `floor` against its whole map.
///
/// # Errors
/// As [`embed_frames`].
pub fn floor_recall(
    embedder: Embedder<'_>,
    floor: &Floor,
    queries: &Range<usize>,
    nodes: usize,
) -> Result<Recall, TrainError> {
    let map: Vec<&Frame> = floor.map.iter().collect();
    let qs: Vec<&Frame> = floor
        .queries
        .get(queries.start.min(floor.queries.len())..queries.end.min(floor.queries.len()))
        .unwrap_or_default()
        .iter()
        .collect();
    let map_e = embed_frames(embedder, floor, &map, nodes)?;
    let q_e = embed_frames(embedder, floor, &qs, nodes)?;
    let ranks: Vec<Option<usize>> = qs
        .par_iter()
        .zip(&q_e)
        .map(|(q, e)| {
            let relevant: Vec<bool> = map
                .iter()
                .map(|m| floor.camera.is_relevant(&q.pose, &m.pose))
                .collect();
            if !relevant.iter().any(|&r| r) {
                return None;
            }
            ranking(e, &map_e).iter().position(|&j| relevant[j])
        })
        .collect();
    let mut r = Recall::default();
    for rank in &ranks {
        match rank {
            None => r.uncovered += 1,
            Some(k) => {
                r.queries += 1;
                r.mrr += 1.0 / (*k as f64 + 1.0);
                for (a, &kk) in r.at.iter_mut().zip(&RECALL_KS) {
                    if *k < kk {
                        *a += 1.0;
                    }
                }
            }
        }
    }
    if r.queries > 0 {
        let q = r.queries as f64;
        r.at.iter_mut().for_each(|a| *a /= q);
        r.mrr /= q;
    }
    Ok(r)
}
