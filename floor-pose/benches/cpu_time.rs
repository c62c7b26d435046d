//! CPU time per call of the benchmarked workloads, from this thread's scheduler statistics
//! (`/proc/thread-self/schedstat`, Linux; floor-bench-support's harness). On a shared, loaded machine criterion's wall-clock
//! figures include the time spent waiting for a core; these do not. Each figure is the median
//! over 9 rounds of at least 0.5 s CPU each (the counter's granularity is one scheduler tick,
//! so a round's error is below 1 %). `cargo bench -p floor-pose --bench cpu_time`

use std::hint::black_box;

use floor_bench_support::{benching, median_cpu_ns};
use floor_pose::{
    Correspondence, Estimator, FeaturesRef, FusionConfig, HomographyEstimator, MatchConfig,
    RansacConfig, RigidEstimator, SimilarityEstimator, correspondences, fit_neighbour, fuse,
    match_descriptors, ransac,
};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

#[path = "support/data.rs"]
mod data;

fn neighbour<E: Estimator>(name: &str, estimator: &E) {
    let ((qk, qd), (nk, nd)) = data::views();
    let q = FeaturesRef::new(&qk, &qd).unwrap();
    let n = FeaturesRef::new(&nk, &nd).unwrap();
    let mut rng = Pcg64::seed_from_u64(1);
    let cfg = RansacConfig::default();
    let matches = match_descriptors::<256>(&qd, &nd, &MatchConfig::default()).unwrap();
    let pairs: heapless::Vec<Correspondence, 256> = correspondences(&qk, &nk, &matches).unwrap();
    median_cpu_ns(&format!("ransac_only_{name}"), || {
        black_box(ransac(estimator, black_box(&pairs), &cfg, &mut rng).ok());
    });
    median_cpu_ns(&format!("match_and_ransac_{name}"), || {
        black_box(
            fit_neighbour::<_, _, 256>(
                estimator,
                black_box(&q),
                black_box(&n),
                &MatchConfig::default(),
                None,
                &cfg,
                &mut rng,
            )
            .ok(),
        );
    });
}

fn main() {
    // `cargo test --benches` only checks that it runs.
    if !benching() {
        return;
    }
    let (query, train) = data::descriptors();
    median_cpu_ns("match_256x256_ratio_mutual", || {
        black_box(
            match_descriptors::<256>(
                black_box(&query),
                black_box(&train),
                &MatchConfig::default(),
            )
            .ok(),
        );
    });
    neighbour("rigid", &RigidEstimator);
    neighbour("similarity", &SimilarityEstimator::default());
    neighbour("homography", &HomographyEstimator);
    for k in [3usize, 19] {
        let cands = data::candidates(k);
        median_cpu_ns(&format!("fuse_{k}_projected"), || {
            black_box(fuse::<32>(black_box(&cands), &FusionConfig::default()).ok());
        });
    }
}
