//! The synthetic keypoint floor of these tests and examples ([`floor_fixture`], shared with
//! the embedded example and the `localize` fuzz target) at this crate's sizes, the exact
//! footprint overlap, and query frames.
#![allow(dead_code)]

use floor_db::MapBuilder;
pub use floor_fixture::{Floor, unit};
use floor_graph::{Graph, ImageSize};
use floor_io::{Camera, Pose2};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

pub const N: usize = 128;
pub const WIDTH: u32 = 404;
pub const HEIGHT: u32 = 304;
pub const MPP: f64 = 0.000_27;
pub const IMAGE: ImageSize = ImageSize::new(WIDTH, HEIGHT);
/// Features lie up to this far outside the mapped square, metres.
pub const MARGIN: f64 = 0.08;

/// The maps' and the queries' camera, mounted at the robot's origin.
pub const CAMERA: Camera = Camera::ideal(WIDTH, HEIGHT, MPP);

/// `count` features uniformly over `[-MARGIN, side + MARGIN]^2`.
pub fn square_floor(rng: &mut Pcg64, side: f64, count: usize) -> Floor {
    Floor::random(rng, count, side + 2.0 * MARGIN, MARGIN)
}

/// Seeded random weights: the paper's widths, Gaussian edges, mean pooling, L2 output.
pub fn weights_file(seed: u64) -> Vec<u8> {
    floor_fixture::weights_file(&mut Pcg64::seed_from_u64(seed)).unwrap()
}

/// A map of a `grid x grid` lattice of images `spacing` metres apart (random yaws) seen by
/// [`CAMERA`] with `mount`, with the builder's optional sections chosen by `configure`, and
/// the images' poses.
pub fn map_file<const M: usize>(
    floor: &Floor,
    weights: &[u8],
    grid: usize,
    spacing: f64,
    mount: [f64; 3],
    rng: &mut Pcg64,
    configure: impl FnOnce(&mut MapBuilder),
) -> (Vec<u8>, Vec<[f64; 3]>) {
    let map = floor_fixture::map_file::<M>(floor, weights, CAMERA, grid, spacing, rng, |b| {
        b.mount(Pose2::new(mount[0], mount[1], mount[2])).unwrap();
        configure(b);
    })
    .unwrap();
    (map.bytes, map.poses)
}

/// The camera of [`IMAGE`] at [`MPP`], as floor-io models it.
pub const CAMERA_MODEL: Camera = Camera::ideal(WIDTH, HEIGHT, MPP);

/// Fraction of the query footprint (camera pose `q`) that a camera at pose `m` also sees:
/// floor-io's exact [`Camera::overlap`], the retrieval relevance of docs/ARCHITECTURE.md,
/// "Retrieval".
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
            let (kps, descs) = floor.view(&CAMERA, truth, 0.05, M, rng);
            (
                truth,
                Box::new(Graph::<M>::from_features(IMAGE, &kps, &descs).unwrap()),
            )
        })
        .collect()
}
