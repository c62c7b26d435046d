//! One neighbour: matching 256 x 256 descriptors plus RANSAC (goal: at most 0.5 ms), and
//! RANSAC alone, for each model and for the automatic choice.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use floor_pose::{
    AutoConfig, Correspondence, Estimator, FeaturesRef, HomographyEstimator, MatchConfig,
    RansacConfig, RigidEstimator, SimilarityEstimator, correspondences, fit_auto, fit_neighbour,
    match_descriptors, ransac,
};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

#[path = "support/data.rs"]
mod data;

fn one<E: Estimator>(c: &mut Criterion, name: &str, estimator: &E) {
    let ((qk, qd), (nk, nd)) = data::views();
    let q = FeaturesRef::new(&qk, &qd).unwrap();
    let n = FeaturesRef::new(&nk, &nd).unwrap();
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
                None,
                &cfg,
                &mut rng,
            )
        })
    });
    c.bench_function(&format!("ransac_only_{name}"), |b| {
        b.iter(|| ransac(estimator, black_box(&pairs), &cfg, &mut rng))
    });
}

/// The per-neighbour model choice on the same pairs: the similarity RANSAC, the homography
/// grown from it and the F-tests.
fn auto(c: &mut Criterion) {
    let ((qk, qd), (nk, nd)) = data::views();
    let matches = match_descriptors::<256>(&qd, &nd, &MatchConfig::default()).unwrap();
    let pairs: heapless::Vec<Correspondence, 256> = correspondences(&qk, &nk, &matches).unwrap();
    let (cfg, auto) = (RansacConfig::default(), AutoConfig::default());
    let mut rng = Pcg64::seed_from_u64(1);
    let (fit, kind) = fit_auto(&pairs, &auto, &cfg, 404.0, &mut rng).unwrap();
    eprintln!("auto: {} inliers, chose {}", fit.inliers, kind.name());
    c.bench_function("ransac_only_auto", |b| {
        b.iter(|| fit_auto(black_box(&pairs), &auto, &cfg, 404.0, &mut rng))
    });
}

fn bench(c: &mut Criterion) {
    auto(c);
    one(c, "rigid", &RigidEstimator);
    one(c, "similarity", &SimilarityEstimator::default());
    one(c, "homography", &HomographyEstimator);
}

criterion_group!(benches, bench);
criterion_main!(benches);
