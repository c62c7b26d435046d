//! `floor eval --index-recall`: what quantizing the map's embeddings costs retrieval.
//!
//! The map stores each image's embedding as 8-bit codes. This module rebuilds every map
//! image's embedding in `f32` from the keypoints and descriptors the map keeps, embeds each
//! query frame once, and searches both ways: the map's own quantized scan (`Map::search`,
//! the `f32` query scored against the codes) and an exact `f32` scan by squared distance.
//! Recall@j uses `floor eval`'s definition (a retrieved map image covers at least half of
//! the query's footprint), so the two rows are directly comparable with its table.

use floor_db::Map;
use floor_io::{Dataset, Pose2};
use rayon::prelude::*;

use crate::CliError;
use crate::eval::relevant;
use crate::frontend::{features, graph};
use crate::localizing::LocateArgs;
use crate::mapping::stored_graph;
use crate::progress::progress;
use crate::weights::{MAX_NODES, Model};

/// Ranks compared (recall@1, @3, @5, @15).
pub const RANKS: [usize; 4] = [1, 3, 5, 15];

/// Recall of the quantized and the exact `f32` embedding search on one query set.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct IndexRecall {
    /// Query frames that gave an embedding.
    pub queries: usize,
    /// `(j, recall@j)` of the map's quantized codes.
    pub quantized: Vec<(usize, f64)>,
    /// `(j, recall@j)` of exact `f32` search.
    pub exact_f32: Vec<(usize, f64)>,
    /// Fraction of queries whose top 3 are the same images in the same order.
    pub same_top3: f64,
}

/// One query's two rankings and its true camera pose.
struct Ranked {
    quantized: Vec<usize>,
    exact: Vec<usize>,
    truth: Pose2,
}

/// The `k` nearest rows of `table` to `q` by squared distance, nearest first (ties to the
/// lower index).
fn exact_top(table: &[Vec<f32>], q: &[f32], k: usize) -> Vec<usize> {
    let mut scored: Vec<(f32, usize)> = table
        .iter()
        .enumerate()
        .map(|(i, e)| (e.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum(), i))
        .collect();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    scored.into_iter().take(k).map(|(_, i)| i).collect()
}

/// Compares the quantized and the `f32` embedding search on `dataset`'s query frames.
///
/// # Errors
/// The map or model is refused, a map image cannot be re-embedded (compressed keypoints),
/// or a query image cannot be read.
pub fn index_recall(
    nodes: usize,
    map_bytes: &[u8],
    model: &Model,
    dataset: &Dataset,
    args: &LocateArgs,
    show_progress: bool,
) -> Result<IndexRecall, CliError> {
    let weights = model.weights()?;
    let map = Map::parse(map_bytes)?;
    if map.model_identity() != weights.identity() {
        return Err(format!(
            "--index-recall: the map was not built with {}; pass the model it was built with \
             as --model",
            model.name
        )
        .into());
    }
    let camera = dataset.meta().camera;
    let floor_camera = dataset.meta().camera;
    let bar = if show_progress {
        progress(map.len() + dataset.len(), "index")
    } else {
        indicatif::ProgressBar::hidden()
    };
    let table: Vec<Vec<f32>> = (0..map.len())
        .into_par_iter()
        .map_init(
            || Box::new(floor_gcn::Scratch::<MAX_NODES>::new()),
            |scratch, i| {
                let g = stored_graph(&map, i, nodes)?;
                let e = floor_gcn::embed(&weights, g.view(), scratch)
                    .map_err(|e| format!("map image {i}: embedding: {e}"))?;
                bar.inc(1);
                Ok(e.as_slice().to_vec())
            },
        )
        .collect::<Result<_, CliError>>()?;
    let deepest = RANKS[RANKS.len() - 1].min(map.len());
    let per_query: Vec<Option<Ranked>> = (0..dataset.len())
        .into_par_iter()
        .map_init(
            || {
                (
                    args.features.sift(nodes),
                    Box::new(floor_gcn::Scratch::<MAX_NODES>::new()),
                )
            },
            |(sift, scratch), i| {
                bar.inc(1);
                let sift = sift.as_mut().map_err(|e| e.to_string())?;
                let truth = dataset.camera_pose(i).ok_or_else(|| {
                    format!(
                        "{}: frame {i} ({}) has no pose in groundtruth.tum; --index-recall \
                             needs the truth of every frame",
                        dataset.root().display(),
                        dataset.frames()[i].image
                    )
                })?;
                let image = dataset.load_image(i)?;
                // A frame without enough keypoints has no embedding: it is left out, as
                // `floor eval` counts it failed.
                let Ok(g) = features(sift, &image, Some(&floor_camera))
                    .and_then(|f| graph(nodes, image.dimensions(), &f))
                else {
                    return Ok(None);
                };
                let e = floor_gcn::embed(&weights, g.view(), scratch)?;
                let quantized = map
                    .search(e.as_slice(), deepest)?
                    .iter()
                    .map(|h| h.image as usize)
                    .collect();
                Ok(Some(Ranked {
                    quantized,
                    exact: exact_top(&table, e.as_slice(), deepest),
                    truth,
                }))
            },
        )
        .collect::<Result<_, CliError>>()?;
    bar.finish_and_clear();
    let answered: Vec<_> = per_query.into_iter().flatten().collect();
    let n = answered.len().max(1) as f64;
    let recall = |pick: fn(&Ranked) -> &Vec<usize>| -> Vec<(usize, f64)> {
        RANKS
            .iter()
            .map(|&j| {
                let hits = answered
                    .iter()
                    .filter(|q| {
                        pick(q)
                            .iter()
                            .take(j)
                            .any(|&id| relevant(&map, &camera, &q.truth, id))
                    })
                    .count();
                (j, hits as f64 / n)
            })
            .collect()
    };
    let same = answered
        .iter()
        .filter(|q| q.quantized.iter().take(3).eq(q.exact.iter().take(3)))
        .count();
    Ok(IndexRecall {
        queries: answered.len(),
        quantized: recall(|q| &q.quantized),
        exact_f32: recall(|q| &q.exact),
        same_top3: same as f64 / n,
    })
}

impl IndexRecall {
    /// A markdown table: one row per index.
    pub fn table(&self) -> String {
        let fmt = |r: &[(usize, f64)]| {
            r.iter()
                .map(|(_, v)| format!("{v:.3}"))
                .collect::<Vec<_>>()
                .join(" | ")
        };
        let ranks: Vec<String> = RANKS.iter().map(|j| format!("recall@{j}")).collect();
        format!(
            "| embedding index ({} queries) | {} |\n| --- |{}\n| quantized codes (the map) | {} |\n| exact f32 | {} |\n\nsame top 3 in the same order: {:.1} % of queries",
            self.queries,
            ranks.join(" | "),
            " ---: |".repeat(RANKS.len()),
            fmt(&self.quantized),
            fmt(&self.exact_f32),
            100.0 * self.same_top3
        )
    }
}

#[cfg(test)]
mod tests {
    use super::exact_top;

    #[test]
    fn exact_top_ranks_by_squared_distance_with_ties_to_the_lower_index() {
        let table = vec![
            vec![0.0, 1.0],
            vec![1.0, 0.0],
            vec![0.0, 1.0],
            vec![0.5, 0.5],
        ];
        assert_eq!(exact_top(&table, &[0.0, 1.0], 3), vec![0, 2, 3]);
        assert_eq!(exact_top(&table, &[1.0, 0.0], 10), vec![1, 3, 0, 2]);
    }
}
