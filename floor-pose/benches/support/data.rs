//! Workloads shared by the criterion benches and the CPU-time bench.
#![allow(dead_code)]

use std::f64::consts::PI;

use floor_graph::random::uniform_f64;
use floor_graph::{DESCRIPTOR_LEN, Descriptor, Keypoint};
use floor_pose::{Camera, Candidate, ModelKind, Pose2};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg64;

/// Keypoints and descriptors of one image.
pub type View = (Vec<Keypoint>, Vec<Descriptor>);

/// 256 query and 256 train descriptors; half the query are noisy copies of train ones.
pub fn descriptors() -> (Vec<Descriptor>, Vec<Descriptor>) {
    let mut rng = Pcg64::seed_from_u64(1);
    let train: Vec<Descriptor> = (0..256)
        .map(|_| {
            let mut d = [0u8; DESCRIPTOR_LEN];
            rng.fill_bytes(&mut d);
            Descriptor(d)
        })
        .collect();
    let query = (0..256)
        .map(|i| {
            let mut d = [0u8; DESCRIPTOR_LEN];
            rng.fill_bytes(&mut d);
            if i % 2 == 0 {
                d = train[(i * 7) % 256].0;
                for b in d.iter_mut() {
                    *b = b.saturating_add((rng.next_u32() % 8) as u8);
                }
            }
            Descriptor(d)
        })
        .collect();
    (query, train)
}

/// A synthetic floor seen from two overlapping poses with the paper's camera: 256 keypoints
/// each, +-0.5 px position noise, +-4 descriptor noise, and every third neighbour keypoint
/// moved to a random place (mismatches, so RANSAC has outliers to reject).
pub fn views() -> (View, View) {
    let mut rng = Pcg64::seed_from_u64(7);
    let cam = Camera::ideal(808, 608, 1.35e-4);
    let points: Vec<([f64; 2], Descriptor)> = (0..3000)
        .map(|_| {
            let mut d = [0u8; DESCRIPTOR_LEN];
            rng.fill_bytes(&mut d);
            let p = [
                uniform_f64(&mut rng, -0.12, 0.12),
                uniform_f64(&mut rng, -0.12, 0.12),
            ];
            (p, Descriptor(d))
        })
        .collect();
    let view = |pose: Pose2, rng: &mut Pcg64| {
        let (mut k, mut ds) = (Vec::new(), Vec::new());
        for (p, d) in &points {
            let uv = cam.world_to_pixel(&pose, *p).unwrap();
            let uv = [
                uv[0] + uniform_f64(rng, -0.5, 0.5),
                uv[1] + uniform_f64(rng, -0.5, 0.5),
            ];
            if uv[0] < 0.0 || uv[1] < 0.0 || uv[0] > 807.0 || uv[1] > 607.0 || k.len() == 256 {
                continue;
            }
            let mut d = *d;
            for b in d.0.iter_mut() {
                *b = (i32::from(*b) + (rng.next_u32() % 9) as i32 - 4).clamp(0, 255) as u8;
            }
            k.push(Keypoint::at(uv[0] as f32, uv[1] as f32, 1.0));
            ds.push(d);
        }
        (k, ds)
    };
    let query = view(Pose2::new(0.0, 0.0, 0.4), &mut rng);
    let (mut nk, nd) = view(Pose2::new(0.01, -0.005, PI - 0.3), &mut rng);
    for k in nk.iter_mut().step_by(3) {
        *k = Keypoint::at(
            uniform_f64(&mut rng, 0.0, 807.0) as f32,
            uniform_f64(&mut rng, 0.0, 607.0) as f32,
            1.0,
        );
    }
    (query, (nk, nd))
}

/// `k` candidates near (1, 2), one in four an outlier 0.5 m away.
pub fn candidates(k: usize) -> Vec<Candidate> {
    let mut rng = Pcg64::seed_from_u64(k as u64);
    (0..k)
        .map(|i| {
            let off = if i % 4 == 3 { 0.5 } else { 0.0 };
            Candidate {
                yaw: 3.1 + uniform_f64(&mut rng, -0.01, 0.01),
                neighbour_position: [
                    1.0 + uniform_f64(&mut rng, -0.01, 0.01) + off,
                    2.0 + uniform_f64(&mut rng, -0.01, 0.01),
                ],
                projected_position: [
                    1.0 + uniform_f64(&mut rng, -1e-5, 1e-5) + off,
                    2.0 + uniform_f64(&mut rng, -1e-5, 1e-5),
                ],
                inliers: 50 + i,
                position_variance: 1e-12,
                yaw_variance: 1e-8,
                model: ModelKind::Rigid,
            }
        })
        .collect()
}
