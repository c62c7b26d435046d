//! A synthetic floor of keypoints with exact ground truth, mapped and queried by hand.
#![allow(dead_code)]

use floor_db::{CameraInfo, MapBuilder, MapImage, Quantization};
use floor_gcn::{
    ModelConfig, Output, Pooling, Scratch as GcnScratch, Weights, WeightsRepr, embed, init_glorot,
};
use floor_graph::{Descriptor, EdgeWeight, Graph, ImageSize, Keypoint};
use floor_io::{CameraModel, Pose2};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg64;

pub const N: usize = 128;
pub const WIDTH: u32 = 404;
pub const HEIGHT: u32 = 304;
pub const MPP: f64 = 0.000_27;
pub const IMAGE: ImageSize = ImageSize::new(WIDTH, HEIGHT);

/// Features painted on the floor: world position, descriptor, strength.
pub struct Floor {
    pub points: Vec<([f64; 2], Descriptor, f32)>,
}

pub fn unit(rng: &mut Pcg64) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

impl Floor {
    /// `count` features uniformly over `[-margin, side + margin]^2`.
    pub fn random(rng: &mut Pcg64, side: f64, count: usize) -> Self {
        let margin = 0.08;
        let points = (0..count)
            .map(|_| {
                let p = [
                    unit(rng) * (side + 2.0 * margin) - margin,
                    unit(rng) * (side + 2.0 * margin) - margin,
                ];
                let mut d = [0u8; 128];
                for b in &mut d {
                    *b = (rng.next_u32() % 120) as u8;
                }
                (p, Descriptor(d), unit(rng) as f32 + 0.01)
            })
            .collect();
        Self { points }
    }

    /// What a camera at `pose` (x, y, yaw) sees, by DESIGN.md's convention written out here:
    /// `[u - cu, -(v - cv)] = R(-yaw) (p - t) / s`. `noise_px` is a per-axis offset amplitude.
    pub fn view(
        &self,
        pose: [f64; 3],
        noise_px: f64,
        rng: &mut Pcg64,
    ) -> (Vec<Keypoint>, Vec<Descriptor>) {
        let (cu, cv) = (
            (f64::from(WIDTH) - 1.0) / 2.0,
            (f64::from(HEIGHT) - 1.0) / 2.0,
        );
        let (s, c) = pose[2].sin_cos();
        let mut kps = Vec::new();
        let mut descs = Vec::new();
        for (p, d, r) in &self.points {
            let (dx, dy) = (p[0] - pose[0], p[1] - pose[1]);
            let a = (c * dx + s * dy) / MPP;
            let b = (-s * dx + c * dy) / MPP;
            let u = cu + a + noise_px * (2.0 * unit(rng) - 1.0);
            let v = cv - b + noise_px * (2.0 * unit(rng) - 1.0);
            if u >= 6.0 && v >= 6.0 && u <= f64::from(WIDTH) - 7.0 && v <= f64::from(HEIGHT) - 7.0 {
                kps.push(Keypoint::at(u as f32, v as f32, *r));
                descs.push(*d);
            }
        }
        (kps, descs)
    }
}

/// Seeded random weights: default widths, Gaussian edges, mean pooling, L2 output.
pub fn weights_file(seed: u64) -> Vec<u8> {
    let mut config = ModelConfig::paper();
    config.edge_weight = EdgeWeight::Gaussian { sigma: 0.1 };
    config.pooling = Pooling::Mean;
    config.output = Output::L2;
    let mut tensors = vec![0.0f32; config.tensor_len().unwrap()];
    init_glorot(&config, &mut Pcg64::seed_from_u64(seed), &mut tensors).unwrap();
    let repr = WeightsRepr::new(config, &tensors);
    let mut file = vec![0u8; repr.buffer_len().unwrap()];
    repr.emit(&mut file).unwrap();
    file
}

pub fn camera() -> CameraInfo {
    CameraInfo {
        width: WIDTH,
        height: HEIGHT,
        metres_per_pixel: MPP,
        mount: [0.0; 3],
    }
}

/// A map of a `grid x grid` zig-zag of images with `spacing` metres, random yaws.
pub fn map_file<const M: usize>(
    floor: &Floor,
    weights: &[u8],
    grid: usize,
    spacing: f64,
    mount: [f64; 3],
    rng: &mut Pcg64,
) -> (Vec<u8>, Vec<[f64; 3]>) {
    map_file_with::<M>(floor, weights, grid, spacing, mount, rng, |_| {})
}

/// As [`map_file`], with the builder's optional sections chosen by `configure`.
pub fn map_file_with<const M: usize>(
    floor: &Floor,
    weights: &[u8],
    grid: usize,
    spacing: f64,
    mount: [f64; 3],
    rng: &mut Pcg64,
    configure: impl FnOnce(&mut MapBuilder),
) -> (Vec<u8>, Vec<[f64; 3]>) {
    let w = Weights::parse(weights).unwrap();
    let cam = CameraInfo { mount, ..camera() };
    let mut builder = MapBuilder::new(
        cam,
        w.identity(),
        N as u16,
        w.config().embedding_len(),
        Quantization::SymmetricI8,
    )
    .unwrap();
    let mut scratch = Box::new(GcnScratch::<M>::new());
    let mut poses = Vec::new();
    for i in 0..grid {
        for j in 0..grid {
            let pose = [
                i as f64 * spacing,
                j as f64 * spacing,
                (unit(rng) * 2.0 - 1.0) * std::f64::consts::PI,
            ];
            let (kps, descs) = floor.view(pose, 0.0, rng);
            let graph = Graph::<M>::from_features(IMAGE, &kps, &descs).unwrap();
            let e = embed(&w, &graph, &mut scratch).unwrap();
            builder
                .add(&MapImage {
                    pose,
                    embedding: e.as_slice(),
                    keypoints: graph.keypoints(),
                    descriptors: graph.descriptors(),
                })
                .unwrap();
            poses.push(pose);
        }
    }
    configure(&mut builder);
    (builder.build().unwrap(), poses)
}

/// The camera of [`IMAGE`] at [`MPP`], as floor-io models it.
pub const CAMERA_MODEL: CameraModel = CameraModel {
    width: WIDTH,
    height: HEIGHT,
    meters_per_pixel: MPP,
};

/// Fraction of the query footprint (camera pose `q`) that a camera at pose `m` also sees:
/// floor-io's exact [`CameraModel::overlap`], DESIGN.md's retrieval relevance.
pub fn overlap(q: [f64; 3], m: [f64; 3]) -> f64 {
    CAMERA_MODEL.overlap(&Pose2::new(q[0], q[1], q[2]), &Pose2::new(m[0], m[1], m[2]))
}

/// Median (upper middle) of `v`, sorted in place; NaN when empty.
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

/// `count` query frames at random poses over the floor's inner 0.94 m square, any yaw,
/// keypoints offset by up to 0.05 px: each frame's true camera pose and its graph.
pub fn random_frames<const M: usize>(
    floor: &Floor,
    count: usize,
    rng: &mut Pcg64,
) -> Vec<([f64; 3], Box<Graph<M>>)> {
    (0..count)
        .map(|_| {
            let truth = [
                0.03 + 0.94 * unit(rng),
                0.03 + 0.94 * unit(rng),
                (unit(rng) * 2.0 - 1.0) * std::f64::consts::PI,
            ];
            let (kps, descs) = floor.view(truth, 0.05, rng);
            (
                truth,
                Box::new(Graph::<M>::from_features(IMAGE, &kps, &descs).unwrap()),
            )
        })
        .collect()
}
