//! Training floors: frames with poses and features, footprint overlaps, and the pairs of the
//! curriculum.

use std::ops::Range;
use std::path::Path;

use floor_graph::ImageSize;
use floor_io::{CameraModel, Dataset, Pose2};
use rand_core::RngCore;

use crate::Error;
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
    pub camera: CameraModel,
    /// Map frames.
    pub map: Vec<Frame>,
    /// Query frames (those with ground truth).
    pub queries: Vec<Frame>,
}

fn frames(dataset: &Dataset, cache: &FeatureCache) -> Result<(Vec<Frame>, usize), Error> {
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
    /// Dataset, image and SIFT errors; [`Error::Invalid`] if the sets' cameras differ.
    pub fn open(root: &Path, cache: &FeatureCache) -> Result<(Self, usize), Error> {
        let map_set = Dataset::open_map(root.join("map"))?;
        let camera = map_set.meta().camera;
        let (map, mut fresh) = frames(&map_set, cache)?;
        let query_root = root.join("query");
        let queries = if query_root.join("dataset.toml").exists() {
            let set = Dataset::open(&query_root)?;
            if set.meta().camera != camera {
                return Err(Error::invalid(format!(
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

/// Fraction of the footprint of a camera at `a` that the footprint of a camera at `b` covers
/// (both with `camera`), estimated on a 16 x 12 grid of points over `a`'s image: DESIGN.md's
/// relevance is `overlap(query, map) >= 0.5`.
pub fn overlap(camera: &CameraModel, a: &Pose2, b: &Pose2) -> f32 {
    let (w, h) = (f64::from(camera.width), f64::from(camera.height));
    let s = camera.meters_per_pixel;
    let (dx, dy) = (a.x - b.x, a.y - b.y);
    let diag = s * (w * w + h * h).sqrt();
    if dx * dx + dy * dy > diag * diag {
        return 0.0;
    }
    let (cu, cv) = ((w - 1.0) * 0.5, (h - 1.0) * 0.5);
    let (sa, ca) = a.yaw.sin_cos();
    let (sb, cb) = b.yaw.sin_cos();
    const GX: usize = 16;
    const GY: usize = 12;
    let mut inside = 0usize;
    for gy in 0..GY {
        for gx in 0..GX {
            let u = (gx as f64 + 0.5) / GX as f64 * w - 0.5;
            let v = (gy as f64 + 0.5) / GY as f64 * h - 0.5;
            let (lx, ly) = (s * (u - cu), -s * (v - cv));
            let px = a.x + ca * lx - sa * ly;
            let py = a.y + sa * lx + ca * ly;
            let (qx, qy) = (px - b.x, py - b.y);
            let bx = (cb * qx + sb * qy) / s;
            let by = (-sb * qx + cb * qy) / s;
            let (ub, vb) = (bx + cu, cv - by);
            if (-0.5..=w - 0.5).contains(&ub) && (-0.5..=h - 0.5).contains(&vb) {
                inside += 1;
            }
        }
    }
    inside as f32 / (GX * GY) as f32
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

/// Pair-selection thresholds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairRules {
    /// A positive must cover at least this fraction of the anchor's footprint.
    pub positive_overlap: f32,
    /// A negative must cover at most this fraction.
    pub negative_overlap: f32,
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
            let mut ranked: Vec<(f64, u32, f32)> = floor
                .map
                .iter()
                .enumerate()
                .filter(|&(j, m)| (query || j != index) && usable(m))
                .map(|(j, m)| {
                    let d = (m.pose.x - pose.x).hypot(m.pose.y - pose.y);
                    (d, j as u32, overlap(&floor.camera, &pose, &m.pose))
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
