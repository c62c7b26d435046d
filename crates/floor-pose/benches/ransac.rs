//! One neighbour: matching 256 x 256 descriptors plus RANSAC (goal: at most 0.5 ms), and
//! RANSAC alone, for each model.

use std::f64::consts::PI;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};

#[path = "support/cpu_time.rs"]
mod cpu_time;
use cpu_time::CpuTime;
use floor_graph::{DESCRIPTOR_LEN, Descriptor, Keypoint};
use floor_pose::{
    Camera, Correspondence, Estimator, Features, HomographyEstimator, MatchConfig, Pose2,
    RansacConfig, RigidEstimator, SimilarityEstimator, correspondences, fit_neighbour,
    match_descriptors, ransac,
};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg64;

fn uniform(rng: &mut Pcg64, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// A synthetic floor seen from two overlapping poses, 256 keypoints each, 0.3 px noise,
/// descriptor noise +-4 (the paper's camera).
type View = (Vec<Keypoint>, Vec<Descriptor>);

fn views() -> (View, View) {
    let mut rng = Pcg64::seed_from_u64(7);
    let cam = Camera::new(808, 608, 1.35e-4).unwrap();
    let points: Vec<([f64; 2], Descriptor)> = (0..3000)
        .map(|_| {
            let mut d = [0u8; DESCRIPTOR_LEN];
            rng.fill_bytes(&mut d);
            (
                [
                    uniform(&mut rng, -0.12, 0.12),
                    uniform(&mut rng, -0.12, 0.12),
                ],
                Descriptor(d),
            )
        })
        .collect();
    let mut view = |pose: Pose2| {
        let (mut k, mut ds) = (Vec::new(), Vec::new());
        for (p, d) in &points {
            let uv = cam.world_to_pixel(&pose, *p);
            let uv = [
                uv[0] + uniform(&mut rng, -0.5, 0.5),
                uv[1] + uniform(&mut rng, -0.5, 0.5),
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
    (
        view(Pose2::new(0.0, 0.0, 0.4)),
        view(Pose2::new(0.01, -0.005, PI - 0.3)),
    )
}

fn one<E: Estimator>(c: &mut Criterion<CpuTime>, name: &str, estimator: &E) {
    let ((qk, qd), (nk, nd)) = views();
    let q = Features::new(&qk, &qd).unwrap();
    let n = Features::new(&nk, &nd).unwrap();
    let cfg = RansacConfig::default();
    let matches = match_descriptors::<256>(&qd, &nd, &MatchConfig::default()).unwrap();
    let pairs: heapless::Vec<Correspondence, 256> = correspondences(&qk, &nk, &matches).unwrap();
    let mut rng = Pcg64::seed_from_u64(1);
    let fit = ransac(estimator, &pairs, &cfg, &mut rng).unwrap();
    eprintln!(
        "{name}: {} matches, {} inliers, {} iterations",
        pairs.len(),
        fit.inliers,
        fit.iterations
    );
    c.bench_function(&format!("match_and_ransac_{name}"), |b| {
        b.iter(|| {
            fit_neighbour::<_, _, 256>(
                estimator,
                black_box(&q),
                black_box(&n),
                &MatchConfig::default(),
                &cfg,
                &mut rng,
            )
        })
    });
    c.bench_function(&format!("ransac_only_{name}"), |b| {
        b.iter(|| ransac(estimator, black_box(&pairs), &cfg, &mut rng))
    });
}

fn bench(c: &mut Criterion<CpuTime>) {
    one(c, "rigid", &RigidEstimator);
    one(c, "similarity", &SimilarityEstimator::default());
    one(c, "homography", &HomographyEstimator);
}

criterion_group! {
    name = benches;
    config = cpu_time::criterion();
    targets = bench
}
criterion_main!(benches);
