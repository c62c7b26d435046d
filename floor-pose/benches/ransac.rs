//! One neighbour: matching 256 x 256 descriptors plus RANSAC (goal: at most 0.5 ms), and
//! RANSAC alone, for each model.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use floor_pose::{
    Correspondence, Estimator, Features, HomographyEstimator, MatchConfig, RansacConfig,
    RigidEstimator, SimilarityEstimator, correspondences, fit_neighbour, match_descriptors, ransac,
};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

#[path = "support/data.rs"]
mod data;

fn one<E: Estimator>(c: &mut Criterion, name: &str, estimator: &E) {
    let ((qk, qd), (nk, nd)) = data::views();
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

fn bench(c: &mut Criterion) {
    one(c, "rigid", &RigidEstimator);
    one(c, "similarity", &SimilarityEstimator::default());
    one(c, "homography", &HomographyEstimator);
}

criterion_group!(benches, bench);
criterion_main!(benches);
