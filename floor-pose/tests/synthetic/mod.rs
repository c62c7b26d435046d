//! Synthetic cameras, keypoints, descriptors and correspondences shared by the integration tests.
#![allow(dead_code, clippy::unwrap_used)]

use floor_graph::{DESCRIPTOR_LEN, Descriptor, Keypoint};
use floor_pose::{Camera, Correspondence, Pose2};
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg64;

pub const WIDTH: u32 = 808;
pub const HEIGHT: u32 = 608;
/// The paper's camera: 0.135 mm per pixel.
pub const MPP: f64 = 1.35e-4;

pub fn camera() -> Camera {
    Camera::ideal(WIDTH, HEIGHT, MPP)
}

/// A proptest runner with `cases` cases from a fixed seed, never persisting failures.
pub fn runner(seed: u8, cases: u32) -> TestRunner {
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(
        config,
        TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]),
    )
}

pub fn rng(seed: u64) -> Pcg64 {
    Pcg64::seed_from_u64(seed)
}

/// Uniform in `[lo, hi)` from one `next_u64` (53 bits), floor-graph's draw.
pub use floor_graph::random::uniform_f64;

/// A standard normal draw (Box-Muller).
pub fn gaussian(rng: &mut Pcg64) -> f64 {
    let u1 = uniform_f64(rng, f64::MIN_POSITIVE, 1.0);
    let u2 = uniform_f64(rng, 0.0, 1.0);
    (-2.0 * u1.ln()).sqrt() * (2.0 * core::f64::consts::PI * u2).cos()
}

/// A floor: world points with one descriptor each.
pub struct Floor {
    pub points: Vec<[f64; 2]>,
    pub descriptors: Vec<Descriptor>,
}

impl Floor {
    /// `n` points uniform in the square of half-side `half` metres around `centre`.
    pub fn new(rng: &mut Pcg64, n: usize, centre: [f64; 2], half: f64) -> Self {
        let points = (0..n)
            .map(|_| {
                [
                    centre[0] + uniform_f64(rng, -half, half),
                    centre[1] + uniform_f64(rng, -half, half),
                ]
            })
            .collect();
        let descriptors = (0..n)
            .map(|_| {
                let mut d = [0u8; DESCRIPTOR_LEN];
                rng.fill_bytes(&mut d);
                Descriptor(d)
            })
            .collect();
        Self {
            points,
            descriptors,
        }
    }

    /// The keypoints a frame with `pose` sees (at most `max`), with Gaussian pixel noise of
    /// `noise_px` and descriptor noise of up to `+-desc_noise` per byte.
    pub fn view(
        &self,
        rng: &mut Pcg64,
        pose: &Pose2,
        noise_px: f64,
        desc_noise: u32,
        max: usize,
    ) -> (Vec<Keypoint>, Vec<Descriptor>) {
        let cam = camera();
        let (mut kps, mut ds) = (Vec::new(), Vec::new());
        for (p, d) in self.points.iter().zip(&self.descriptors) {
            let uv = cam.world_to_pixel(pose, *p).unwrap();
            let uv = [
                uv[0] + noise_px * gaussian(rng),
                uv[1] + noise_px * gaussian(rng),
            ];
            if uv[0] < 0.0
                || uv[1] < 0.0
                || uv[0] > f64::from(WIDTH - 1)
                || uv[1] > f64::from(HEIGHT - 1)
            {
                continue;
            }
            let mut d = *d;
            if desc_noise > 0 {
                for b in d.0.iter_mut() {
                    let n = (rng.next_u32() % (2 * desc_noise + 1)) as i32 - desc_noise as i32;
                    *b = (i32::from(*b) + n).clamp(0, 255) as u8;
                }
            }
            kps.push(Keypoint::at(uv[0] as f32, uv[1] as f32, 1.0));
            ds.push(d);
            if kps.len() == max {
                break;
            }
        }
        (kps, ds)
    }

    /// Exact correspondences (query pixel, neighbour pixel) of the points both frames see.
    pub fn pairs(&self, query: &Pose2, neighbour: &Pose2) -> Vec<Correspondence> {
        let cam = camera();
        let inside = |uv: [f64; 2]| {
            uv[0] >= 0.0
                && uv[1] >= 0.0
                && uv[0] <= f64::from(WIDTH - 1)
                && uv[1] <= f64::from(HEIGHT - 1)
        };
        self.points
            .iter()
            .filter_map(|p| {
                let a = cam.world_to_pixel(query, *p).unwrap();
                let b = cam.world_to_pixel(neighbour, *p).unwrap();
                (inside(a) && inside(b)).then_some(Correspondence::new(a, b))
            })
            .collect()
    }
}
