//! From cached features to the dense matrices training works on: the descriptors `X` and
//! the normalised adjacency `Â` of the `N` strongest keypoints, built by floor-graph itself
//! (`Graph::from_features` and `NormalizedAdjacency::fill_dense`), so that node choice and
//! coefficients are exactly the ones inference uses. Augmentations act on the keypoint list
//! before the `N` strongest are chosen, as a different camera view would.

use faer::Mat;
use floor_graph::{EdgeWeight, Graph, GraphView, ImageSize, Keypoint, NormalizedAdjacency};
use rand_core::RngCore;

use crate::TrainError;
use crate::features::ImageFeatures;

/// Graph capacities the trainer supports (those of the paper's sweep, and a few more).
pub const SUPPORTED_NODES: &[usize] = &[16, 32, 48, 64, 96, 128, 192, 256, 320, 384, 512];

/// One graph as training sees it.
#[derive(Clone, Debug)]
pub struct DenseGraph {
    /// Descriptors times the input scale, `n x 128`.
    pub x: Mat<f32>,
    /// `Â`, `n x n`, symmetric.
    pub adj: Mat<f32>,
    /// The `n` descriptors chosen (for the mean-descriptor reference).
    pub n: usize,
}

/// Random changes to a view before its graph is built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Augment {
    /// Probability that each keypoint is dropped.
    pub dropout: f32,
    /// Probability that the view is rotated by a uniform angle about the image centre,
    /// keeping only the keypoints that stay inside the frame (what a camera at another yaw
    /// sees of the same floor, minus what this image never saw).
    pub rotate: f32,
    /// Smallest side fraction of a random crop (1 = no crop); the crop keeps its keypoints.
    pub crop_min: f32,
}

impl Augment {
    /// No augmentation.
    pub const NONE: Self = Self {
        dropout: 0.0,
        rotate: 0.0,
        crop_min: 1.0,
    };

    /// Whether this changes anything.
    pub fn is_none(&self) -> bool {
        self.dropout <= 0.0 && self.rotate <= 0.0 && self.crop_min >= 1.0
    }
}

pub(crate) fn unit(rng: &mut dyn RngCore) -> f32 {
    (rng.next_u32() >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

/// Applies `aug` to the features of an image of `size`; returns the kept keypoints and
/// descriptors.
pub fn augment(
    f: &ImageFeatures,
    size: ImageSize,
    aug: &Augment,
    rng: &mut dyn RngCore,
) -> ImageFeatures {
    let (w, h) = (size.width as f32, size.height as f32);
    let (cx, cy) = ((w - 1.0) * 0.5, (h - 1.0) * 0.5);
    let rotation = (unit(rng) < aug.rotate).then(|| {
        let a = unit(rng) * core::f32::consts::TAU;
        (a.cos(), a.sin())
    });
    let crop = (aug.crop_min < 1.0).then(|| {
        let fw = aug.crop_min + (1.0 - aug.crop_min) * unit(rng);
        let fh = aug.crop_min + (1.0 - aug.crop_min) * unit(rng);
        let x0 = (1.0 - fw) * unit(rng) * (w - 1.0);
        let y0 = (1.0 - fh) * unit(rng) * (h - 1.0);
        (x0, y0, x0 + fw * (w - 1.0), y0 + fh * (h - 1.0))
    });
    let mut out = ImageFeatures::default();
    for (k, d) in f.keypoints.iter().zip(&f.descriptors) {
        if aug.dropout > 0.0 && unit(rng) < aug.dropout {
            continue;
        }
        let mut k: Keypoint = *k;
        if let Some((c, s)) = rotation {
            let (dx, dy) = (k.x - cx, k.y - cy);
            k.x = cx + c * dx - s * dy;
            k.y = cy + s * dx + c * dy;
            if !size.contains(k.x, k.y) {
                continue;
            }
        }
        if let Some((x0, y0, x1, y1)) = crop
            && (k.x < x0 || k.x > x1 || k.y < y0 || k.y > y1)
        {
            continue;
        }
        out.keypoints.push(k);
        out.descriptors.push(*d);
    }
    out
}

/// The capacity of the trainer's graph storage: the largest of [`SUPPORTED_NODES`]. Every
/// node count is built in a `Graph<MAX_NODES>` with that count as its capacity.
pub const MAX_NODES: usize = 512;

const _: () = assert!(SUPPORTED_NODES[SUPPORTED_NODES.len() - 1] <= MAX_NODES);

/// `nodes` checked against [`SUPPORTED_NODES`].
///
/// # Errors
/// [`TrainError::Invalid`] for another count.
pub(crate) fn check_nodes(nodes: usize) -> Result<(), TrainError> {
    if SUPPORTED_NODES.contains(&nodes) {
        Ok(())
    } else {
        Err(TrainError::invalid(format!(
            "unsupported graph size {nodes}; use one of {SUPPORTED_NODES:?}"
        )))
    }
}

/// The [`Graph`] of capacity `nodes` (one of [`SUPPORTED_NODES`]) of `f`.
fn graph(
    f: &ImageFeatures,
    size: ImageSize,
    nodes: usize,
) -> Result<Box<Graph<MAX_NODES>>, TrainError> {
    check_nodes(nodes)?;
    let mut g = Box::new(Graph::new());
    g.rebuild_with_capacity(nodes, size, &f.keypoints, &f.descriptors)?;
    Ok(g)
}

fn dense(g: GraphView<'_>, edge: EdgeWeight, input_scale: f32) -> Result<DenseGraph, TrainError> {
    let n = g.len();
    let mut buffer = vec![0.0f32; NormalizedAdjacency::FLOATS_PER_NODE * n];
    let adjacency = NormalizedAdjacency::new(g, edge, &mut buffer)?;
    let mut full = vec![0.0f32; n * n];
    adjacency.fill_dense(&mut full)?;
    let adj = Mat::from_fn(n, n, |i, j| full[i * n + j]);
    let descs = g.descriptors();
    let x = Mat::from_fn(n, floor_graph::DESCRIPTOR_LEN, |i, j| {
        f32::from(descs[i].0[j]) * input_scale
    });
    Ok(DenseGraph { x, adj, n })
}

/// The dense graph of the `nodes` strongest of `f`'s keypoints.
///
/// # Errors
/// [`TrainError::Graph`] for fewer than 3 keypoints or bad edge parameters; [`TrainError::Invalid`] for an
/// unsupported `nodes`.
pub fn dense_graph(
    f: &ImageFeatures,
    size: ImageSize,
    nodes: usize,
    edge: EdgeWeight,
    input_scale: f32,
) -> Result<DenseGraph, TrainError> {
    dense(graph(f, size, nodes)?.view(), edge, input_scale)
}

/// The mean of the `nodes` strongest descriptors (as bytes, not scaled): the reference
/// embedding that needs no learning.
///
/// # Errors
/// As [`dense_graph`].
pub fn mean_descriptor(
    f: &ImageFeatures,
    size: ImageSize,
    nodes: usize,
) -> Result<Vec<f32>, TrainError> {
    let g = graph(f, size, nodes)?;
    let mut m = vec![0.0f32; floor_graph::DESCRIPTOR_LEN];
    for d in g.descriptors() {
        for (s, &b) in m.iter_mut().zip(&d.0) {
            *s += f32::from(b);
        }
    }
    let inv = 1.0 / g.len().max(1) as f32;
    m.iter_mut().for_each(|v| *v *= inv);
    Ok(m)
}
