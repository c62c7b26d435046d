//! RANSAC with every estimator, and the automatic model choice, on arbitrary correspondences:
//! never a panic, and a fit it reports is consistent (inliers within the pairs and above the
//! minimum, finite error, a finite local rotation where the model is defined).
#![no_main]

use floor_pose::{
    AutoConfig, Correspondence, Estimator, HomographyEstimator, RansacConfig, RigidEstimator,
    SimilarityEstimator, Transform2, fit_auto, ransac,
};
use libfuzzer_sys::fuzz_target;
use rand_core::SeedableRng;

#[derive(arbitrary::Arbitrary, Debug)]
struct Input {
    pairs: Vec<[f64; 4]>,
    threshold: f64,
    min_inliers: u8,
    seed: u64,
    estimator: u8,
}

fn check<E: Estimator>(estimator: &E, pairs: &[Correspondence], config: &RansacConfig, seed: u64) {
    let mut rng = rand_pcg::Pcg32::seed_from_u64(seed);
    if let Ok(fit) = ransac(estimator, pairs, config, &mut rng) {
        assert!(fit.inliers <= pairs.len());
        assert!(fit.inliers >= config.min_inliers.max(E::SAMPLE_SIZE + 1));
        assert!(fit.rms_px.is_finite());
        assert!(fit.model.matrix().iter().flatten().all(|v| v.is_finite()));
    }
}

fuzz_target!(|input: Input| {
    let pairs: Vec<Correspondence> = input
        .pairs
        .iter()
        .take(300)
        .map(|p| Correspondence::new([p[0], p[1]], [p[2], p[3]]))
        .collect();
    let config = RansacConfig {
        threshold_px: input.threshold,
        max_iterations: 200,
        min_inliers: usize::from(input.min_inliers),
        ..RansacConfig::default()
    };
    match input.estimator % 4 {
        3 => {
            let mut rng = rand_pcg::Pcg32::seed_from_u64(input.seed);
            if let Ok((fit, _)) = fit_auto(&pairs, &AutoConfig::default(), &config, 404.0, &mut rng)
            {
                assert!(fit.inliers <= pairs.len());
                assert!(fit.inliers >= config.min_inliers.max(3));
                assert!(fit.rms_px.is_finite());
                assert!(fit.model.matrix().iter().flatten().all(|v| v.is_finite()));
                if let Some(r) = fit.model.rotation_at(fit.centroid_px) {
                    assert!(r.is_finite());
                }
            }
        }
        0 => check(&RigidEstimator, &pairs, &config, input.seed),
        1 => {
            if let Ok(e) = SimilarityEstimator::new(0.5, 2.0) {
                check(&e, &pairs, &config, input.seed);
            }
        }
        _ => check(&HomographyEstimator, &pairs, &config, input.seed),
    }
});
