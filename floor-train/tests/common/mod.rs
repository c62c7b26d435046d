//! Seeded tiny inputs shared by the tests.
#![allow(dead_code, missing_docs)]

use floor_graph::{Descriptor, ImageSize, Keypoint};
use floor_train::features::ImageFeatures;
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg64;

pub const SIZE: ImageSize = ImageSize::new(96, 72);

/// `n` random keypoints with random descriptors (seeded).
pub fn features(n: usize, seed: u64) -> ImageFeatures {
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut unit = || (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32;
    let mut f = ImageFeatures::default();
    for _ in 0..n {
        let k = Keypoint::at(unit() * 95.0, unit() * 71.0, 0.01 + unit());
        f.keypoints.push(k);
        let mut d = [0u8; 128];
        for v in d.iter_mut() {
            *v = (unit() * 160.0) as u8;
        }
        f.descriptors.push(Descriptor(d));
    }
    f
}

/// A tiny `floor synth`-like folder (map zig-zag and random queries) under `dir`.
pub fn tiny_floor(dir: &std::path::Path, seed: u64) {
    use floor_io::synth::Area;
    use floor_io::synth::path::{random_poses, zigzag};
    use floor_io::synth::{CameraSim, ProceduralFloor, TextureKind, render_dataset};
    use floor_io::{Camera, Pose2};
    let camera = Camera::ideal(96, 72, 0.00027);
    let floor = ProceduralFloor::new(TextureKind::Epoxy, seed, 0.000135).unwrap();
    let sim = CameraSim::new(camera);
    let area = Area::from_size(0.04, 0.03);
    let map: Vec<(f64, Pose2)> = zigzag(&area, 0.005)
        .unwrap()
        .into_iter()
        .enumerate()
        .map(|(i, p)| (i as f64, p))
        .collect();
    let mut rng = Pcg64::seed_from_u64(seed);
    let queries: Vec<(f64, Pose2)> = random_poses(&area, 12, &mut rng)
        .unwrap()
        .into_iter()
        .enumerate()
        .map(|(i, p)| (i as f64, p))
        .collect();
    render_dataset(
        &dir.join("map"),
        &sim,
        &floor,
        &map,
        Pose2::IDENTITY,
        seed,
        &|| {},
    )
    .unwrap();
    render_dataset(
        &dir.join("query"),
        &sim,
        &floor,
        &queries,
        Pose2::IDENTITY,
        seed + 1,
        &|| {},
    )
    .unwrap();
}
