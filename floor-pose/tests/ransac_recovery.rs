//! Property tests: random true transforms, 0-70 % outliers, 0.3 px noise; RANSAC must recover
//! the true model. Seeded: the same cases run every time.
#![allow(clippy::unwrap_used, missing_docs)]

mod synthetic;

use floor_pose::*;
use proptest::prelude::*;
use synthetic::*;

const NOISE_PX: f64 = 0.3;
const POINTS: usize = 150;
/// Largest allowed transfer difference between the fitted and the true model over the image
/// corners and centre, pixels. About 4 sigma of the least-squares error with 45 inliers.
const RIGID_TOL_PX: f64 = 0.6;
const SIMILARITY_TOL_PX: f64 = 0.6;
/// The homography has 8 DoF and extrapolates to the corners: looser.
const HOMOGRAPHY_TOL_PX: f64 = 2.0;

/// Inliers through `truth` with noise, outliers uniform over the image; returns the pairs and
/// the number of inliers.
fn data<M: Transform2>(
    truth: &M,
    outlier_fraction: f64,
    seed: u64,
) -> (Vec<Correspondence>, usize) {
    let mut r = rng(seed);
    let outliers = (POINTS as f64 * outlier_fraction).round() as usize;
    let mut pairs = Vec::new();
    for i in 0..POINTS {
        let src = [
            uniform_f64(&mut r, 0.0, f64::from(WIDTH - 1)),
            uniform_f64(&mut r, 0.0, f64::from(HEIGHT - 1)),
        ];
        let dst = if i < outliers {
            [
                uniform_f64(&mut r, 0.0, f64::from(WIDTH - 1)),
                uniform_f64(&mut r, 0.0, f64::from(HEIGHT - 1)),
            ]
        } else {
            let d = truth.apply(src).unwrap();
            [
                d[0] + NOISE_PX * gaussian(&mut r),
                d[1] + NOISE_PX * gaussian(&mut r),
            ]
        };
        pairs.push(Correspondence::new(src, dst));
    }
    (pairs, POINTS - outliers)
}

fn model_error<A: Transform2, B: Transform2>(fitted: &A, truth: &B) -> f64 {
    let (w, h) = (f64::from(WIDTH - 1), f64::from(HEIGHT - 1));
    [[0.0, 0.0], [w, 0.0], [0.0, h], [w, h], [w / 2.0, h / 2.0]]
        .iter()
        .map(|&p| {
            let (a, b) = (fitted.apply(p).unwrap(), truth.apply(p).unwrap());
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

fn check<E: Estimator, T: Transform2>(
    estimator: &E,
    truth: &T,
    outlier_fraction: f64,
    seed: u64,
    tol: f64,
) -> Result<(), TestCaseError> {
    let (pairs, true_inliers) = data(truth, outlier_fraction, seed);
    let mut r = rng(seed ^ 0x5eed);
    let fit = ransac(estimator, &pairs, &RansacConfig::default(), &mut r).unwrap();
    let err = model_error(&fit.model, truth);
    prop_assert!(
        err < tol,
        "model error {} px, {:?} vs {:?}",
        err,
        fit.model,
        truth
    );
    // 3 px is 10 sigma: every true inlier is found; an outlier rarely lands within 3 px.
    prop_assert!(
        fit.inliers >= true_inliers && fit.inliers <= true_inliers + 3,
        "{} inliers, {} true",
        fit.inliers,
        true_inliers
    );
    prop_assert!(fit.rms_px < 3.0 * NOISE_PX);
    Ok(())
}

#[test]
fn rigid_is_recovered() {
    let strategy = (
        -3.2f64..3.2,
        -200.0f64..200.0,
        -200.0f64..200.0,
        0.0f64..0.7,
        any::<u64>(),
    );
    runner(1, 128)
        .run(&strategy, |(angle, tx, ty, out, seed)| {
            check(
                &RigidEstimator,
                &Rigid { angle, t: [tx, ty] },
                out,
                seed,
                RIGID_TOL_PX,
            )
        })
        .unwrap();
}

#[test]
fn similarity_is_recovered() {
    let strategy = (
        0.8f64..1.25,
        -3.2f64..3.2,
        -200.0f64..200.0,
        -200.0f64..200.0,
        0.0f64..0.7,
        any::<u64>(),
    );
    runner(2, 128)
        .run(&strategy, |(scale, angle, tx, ty, out, seed)| {
            check(
                &SimilarityEstimator::default(),
                &Similarity {
                    scale,
                    angle,
                    t: [tx, ty],
                },
                out,
                seed,
                SIMILARITY_TOL_PX,
            )
        })
        .unwrap();
}

#[test]
fn homography_is_recovered() {
    // A similarity with shear and a mild perspective (the scale varies by up to about 10 %
    // across the image).
    let strategy = (
        (
            0.9f64..1.1,
            -3.2f64..3.2,
            -100.0f64..100.0,
            -100.0f64..100.0,
        ),
        (-0.05f64..0.05, -1e-4f64..1e-4, -1e-4f64..1e-4),
        0.0f64..0.7,
        any::<u64>(),
    );
    runner(3, 64)
        .run(
            &strategy,
            |((scale, angle, tx, ty), (shear, p, q), out, seed)| {
                let (s, c) = (angle.sin(), angle.cos());
                let a = [
                    [scale * c, scale * (c * shear - s)],
                    [scale * s, scale * (s * shear + c)],
                ];
                let truth = Homography {
                    h: [[a[0][0], a[0][1], tx], [a[1][0], a[1][1], ty], [p, q, 1.0]],
                };
                check(&HomographyEstimator, &truth, out, seed, HOMOGRAPHY_TOL_PX)
            },
        )
        .unwrap();
}
