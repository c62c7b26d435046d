//! Training floors: frames with poses and features, and the pairs of the curriculum.
//!
//! Footprint overlap is floor-io's exact one, [`Camera::overlap`] (the two footprint
//! rectangles clipped against each other): the fraction of an anchor's footprint a map image
//! covers. The retrieval relevance (docs/ARCHITECTURE.md, "Retrieval") is
//! `camera.is_relevant(query, map image)` (floor-graph's `RELEVANT_OVERLAP`).

use std::ops::Range;
use std::path::Path;

use floor_graph::ImageSize;
use floor_io::{Camera, Dataset, Pose2};
use rand_core::RngCore;

use crate::TrainError;
use crate::features::{FeatureCache, ImageFeatures};

/// One image: where the camera was and what SIFT found.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Camera pose (image centre on the floor, yaw of `+u`).
    pub pose: Pose2,
    /// Features.
    pub features: ImageFeatures,
}

/// A synthetic floor as `floor synth` writes it: a map set and (optionally) a query set.
#[derive(Clone, Debug)]
pub struct Floor {
    /// The folder.
    pub name: String,
    /// Camera of both sets.
    pub camera: Camera,
    /// Map frames.
    pub map: Vec<Frame>,
    /// Query frames (those with ground truth).
    pub queries: Vec<Frame>,
}

fn frames(dataset: &Dataset, cache: &FeatureCache) -> Result<(Vec<Frame>, usize), TrainError> {
    let (features, fresh) = cache.load(dataset)?;
    let frames = features
        .into_iter()
        .enumerate()
        .filter_map(|(i, features)| dataset.camera_pose(i).map(|pose| Frame { pose, features }))
        .collect();
    Ok((frames, fresh))
}

impl Floor {
    /// Opens `root/map` (required) and `root/query` (if present) with features from `cache`.
    /// Returns the floor and the number of images whose features had to be computed.
    ///
    /// # Errors
    /// Dataset, image and SIFT errors; [`TrainError::Invalid`] if the sets' cameras differ.
    pub fn open(root: &Path, cache: &FeatureCache) -> Result<(Self, usize), TrainError> {
        let map_set = Dataset::open_map(root.join("map"))?;
        let camera = map_set.meta().camera;
        let (map, mut fresh) = frames(&map_set, cache)?;
        let query_root = root.join("query");
        let queries = if query_root.join("dataset.toml").exists() {
            let set = Dataset::open(&query_root)?;
            if set.meta().camera != camera {
                return Err(TrainError::invalid(format!(
                    "{}: query camera differs from the map camera",
                    root.display()
                )));
            }
            let (q, f) = frames(&set, cache)?;
            fresh += f;
            q
        } else {
            Vec::new()
        };
        Ok((
            Self {
                name: root.display().to_string(),
                camera,
                map,
                queries,
            },
            fresh,
        ))
    }

    /// The image size.
    pub fn image_size(&self) -> ImageSize {
        ImageSize::new(self.camera.width, self.camera.height)
    }
}

/// Curriculum levels (paper, section 5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// Clear positives (one of the two most overlapping images) and clear negatives (one of
    /// the 10 furthest).
    Easy,
    /// Positive: one of the 5 nearest; negative: the 10th to 100th furthest.
    Medium,
    /// Positive: the 3rd to 5th nearest; negative: the 100th to 1000th furthest.
    Hard,
    /// Each anchor draws its level uniformly (training without curriculum).
    Mixed,
}

/// Pair-selection thresholds on the exact footprint overlap ([`Camera::overlap`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairRules {
    /// A positive must cover at least this fraction of the anchor's footprint.
    pub positive_overlap: f64,
    /// A negative must cover at most this fraction.
    pub negative_overlap: f64,
}

/// An anchor's candidates on its floor: map images by distance, with their overlaps.
#[derive(Clone, Debug)]
pub struct Candidates {
    /// Map indices of positives (overlap >= threshold), nearest first.
    pub positives: Vec<u32>,
    /// Map indices of negatives (overlap <= threshold), furthest first.
    pub negatives: Vec<u32>,
}

/// Which frame of which floor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameRef {
    /// Floor index.
    pub floor: usize,
    /// `true` for a query frame, `false` for a map frame.
    pub query: bool,
    /// Index in the set.
    pub index: usize,
}

/// A training anchor and its candidates.
#[derive(Clone, Debug)]
pub struct Anchor {
    /// The anchor frame.
    pub frame: FrameRef,
    /// Its candidates on the same floor.
    pub candidates: Candidates,
}

/// The anchors of `floors`: every map frame, and the query frames in `queries`, each with at
/// least one positive and one negative.
pub fn anchors(floors: &[Floor], queries: &Range<usize>, rules: &PairRules) -> Vec<Anchor> {
    let mut out = Vec::new();
    for (fi, floor) in floors.iter().enumerate() {
        let maps = (0..floor.map.len()).map(|i| (false, i));
        let qs = queries
            .clone()
            .filter(|&i| i < floor.queries.len())
            .map(|i| (true, i));
        let usable = |f: &Frame| f.features.keypoints.len() >= floor_graph::MIN_NODES;
        for (query, index) in maps.chain(qs) {
            let frame = if query {
                &floor.queries[index]
            } else {
                &floor.map[index]
            };
            if !usable(frame) {
                continue;
            }
            let pose = frame.pose;
            let mut ranked: Vec<(f64, u32, f64)> = floor
                .map
                .iter()
                .enumerate()
                .filter(|&(j, m)| (query || j != index) && usable(m))
                .map(|(j, m)| {
                    let d = (m.pose.x - pose.x).hypot(m.pose.y - pose.y);
                    (d, j as u32, floor.camera.overlap(&pose, &m.pose))
                })
                .collect();
            ranked.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let positives: Vec<u32> = ranked
                .iter()
                .filter(|r| r.2 >= rules.positive_overlap)
                .map(|r| r.1)
                .collect();
            let negatives: Vec<u32> = ranked
                .iter()
                .rev()
                .filter(|r| r.2 <= rules.negative_overlap)
                .map(|r| r.1)
                .collect();
            if !positives.is_empty() && !negatives.is_empty() {
                out.push(Anchor {
                    frame: FrameRef {
                        floor: fi,
                        query,
                        index,
                    },
                    candidates: Candidates {
                        positives,
                        negatives,
                    },
                });
            }
        }
    }
    out
}

fn pick(range: Range<usize>, len: usize, rng: &mut dyn RngCore) -> usize {
    // Ranks past the end of a small map fall back to its last tenth (at least one).
    let end = range.end.min(len);
    let start = if range.start < end {
        range.start
    } else {
        len.saturating_sub((len / 10).max(1))
    };
    let span = (end.max(start + 1) - start).max(1);
    (start + (rng.next_u64() % span as u64) as usize).min(len - 1)
}

/// The (positive, negative) map indices for `anchor` at `level`.
pub fn sample_pair(anchor: &Anchor, level: Level, rng: &mut dyn RngCore) -> (u32, u32) {
    let level = if level == Level::Mixed {
        [Level::Easy, Level::Medium, Level::Hard][(rng.next_u32() % 3) as usize]
    } else {
        level
    };
    let (pos, neg) = match level {
        Level::Easy => (0..2, 0..10),
        Level::Medium | Level::Mixed => (0..5, 10..100),
        Level::Hard => (2..5, 100..1000),
    };
    let c = &anchor.candidates;
    let p = c.positives[pick(pos, c.positives.len(), rng)];
    let n = c.negatives[pick(neg, c.negatives.len(), rng)];
    (p, n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use floor_graph::{Descriptor, Keypoint};

    fn frame(pose: Pose2) -> Frame {
        Frame {
            pose,
            features: crate::features::ImageFeatures {
                keypoints: vec![Keypoint::default(); floor_graph::MIN_NODES],
                descriptors: vec![Descriptor::ZERO; floor_graph::MIN_NODES],
            },
        }
    }

    /// Map images shifted along the anchor's `+u` axis by 0.51 and 0.74 of the footprint
    /// width cover exactly 0.49 and 0.26 of it. A 16 x 12 point grid over the anchor counts
    /// 8 and 4 of its 16 columns, 0.50 and 0.25, and would call the first a positive and the
    /// second a negative; the exact overlap calls them neither.
    #[test]
    fn pair_rules_use_the_exact_overlap() {
        let camera = Camera::HALF;
        let [fw, _] = camera.footprint();
        let anchor = Pose2::new(0.1, 0.1, 0.3);
        let (s, c) = anchor.yaw.sin_cos();
        let shifted = |f: f64| Pose2::new(anchor.x + c * f * fw, anchor.y + s * f * fw, anchor.yaw);
        let shifts = [0.0, 0.49, 0.51, 0.74, 0.76, 3.0];
        let exact: Vec<f64> = shifts
            .iter()
            .map(|&f| camera.overlap(&anchor, &shifted(f)))
            .collect();
        for (o, want) in exact.iter().zip([1.0, 0.51, 0.49, 0.26, 0.24, 0.0]) {
            assert!((o - want).abs() < 1e-9, "{exact:?}");
        }
        let floor = Floor {
            name: "test".to_owned(),
            camera,
            map: shifts.iter().map(|&f| frame(shifted(f))).collect(),
            queries: vec![frame(anchor)],
        };
        let rules = PairRules {
            positive_overlap: 0.5,
            negative_overlap: 0.25,
        };
        let all = anchors(std::slice::from_ref(&floor), &(0..1), &rules);
        let query = all
            .iter()
            .find(|a| a.frame.query)
            .expect("the query is an anchor");
        // Positives nearest first, negatives furthest first.
        assert_eq!(query.candidates.positives, [0, 1]);
        assert_eq!(query.candidates.negatives, [5, 4]);
    }
}
