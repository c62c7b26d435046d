//! Fusion: cluster choice, tie-breaks, the yaw across the wrap, the covariance against a dense
//! textbook formula.
#![allow(clippy::unwrap_used, missing_docs)]

use core::f64::consts::PI;
use floor_pose::*;

fn cand(x: f64, y: f64, yaw: f64, inliers: usize) -> Candidate {
    Candidate {
        yaw,
        neighbour_position: [x + 0.01, y - 0.01],
        projected_position: [x, y],
        inliers,
        position_variance: 1e-10,
        yaw_variance: 1e-6,
        model: ModelKind::Rigid,
    }
}

#[test]
fn largest_cluster_wins_and_outliers_are_ignored() {
    let cands = [
        cand(1.0, 1.0, 0.1, 30),
        cand(5.0, 5.0, 0.2, 500),
        cand(1.001, 1.0, 0.12, 30),
        cand(1.0, 1.002, 0.11, 30),
    ];
    let est = fuse::<8>(&cands, &FusionConfig::default()).unwrap();
    assert_eq!((est.cluster_size, est.inliers, est.candidates), (3, 90, 4));
    assert!((est.pose.x - 3.001 / 3.0).abs() < 1e-12 && (est.pose.y - 3.002 / 3.0).abs() < 1e-12);
    // Median of 0.1, 0.2, 0.12, 0.11 (even count): the middle of 0.11 and 0.12.
    assert!((est.pose.yaw - 0.115).abs() < 1e-12);
}

#[test]
fn ties_go_to_the_larger_inlier_sum() {
    let cands = [
        cand(0.0, 0.0, 0.0, 10),
        cand(1.0, 0.0, 0.0, 40),
        cand(2.0, 0.0, 0.0, 20),
    ];
    let est = fuse::<4>(&cands, &FusionConfig::default()).unwrap();
    assert_eq!(est.pose.x, 1.0);
    assert_eq!(est.cluster_size, 1);
    // Equal sums: the first cluster found.
    let cands = [cand(0.0, 0.0, 0.0, 40), cand(1.0, 0.0, 0.0, 40)];
    assert_eq!(
        fuse::<4>(&cands, &FusionConfig::default()).unwrap().pose.x,
        0.0
    );
}

#[test]
fn yaw_across_the_wrap() {
    let cands = [
        cand(0.0, 0.0, PI - 0.01, 10),
        cand(0.0, 0.0, -PI + 0.01, 10),
        cand(0.0, 0.0, -PI + 0.03, 10),
    ];
    let est = fuse::<4>(&cands, &FusionConfig::default()).unwrap();
    assert!(
        angle_distance(est.pose.yaw, -PI + 0.01) < 1e-12,
        "{}",
        est.pose.yaw
    );
    // The yaw spread enters the covariance through wrapped offsets: of the order of 0.02^2,
    // not of (2 pi)^2.
    assert!(est.covariance[2][2] < 1e-3, "{:?}", est.covariance);
}

#[test]
fn failures() {
    let cands = [cand(0.0, 0.0, 0.0, 10), cand(1.0, 0.0, 0.0, 10)];
    let strict = FusionConfig {
        min_points: 2,
        ..FusionConfig::default()
    };
    assert_eq!(fuse::<4>(&cands, &strict).err(), Some(PoseError::NoCluster));
    assert_eq!(
        fuse::<4>(&[], &FusionConfig::default()).err(),
        Some(PoseError::NoCandidates)
    );
    assert_eq!(
        fuse::<1>(&cands, &FusionConfig::default()).err(),
        Some(PoseError::CapacityExceeded {
            found: 2,
            capacity: 1
        })
    );
    let mut bad = cands;
    bad[1].yaw = f64::NAN;
    assert_eq!(
        fuse::<4>(&bad, &FusionConfig::default()).err(),
        Some(PoseError::NonFinite { index: 1 })
    );
    let neg = FusionConfig {
        eps_m: -1.0,
        ..FusionConfig::default()
    };
    assert_eq!(
        fuse::<4>(&cands, &neg).err().map(|e| e.kind()),
        Some(ErrorKind::InvalidInput)
    );
}

#[test]
fn covariance_matches_the_dense_formula() {
    const COV_TOL: f64 = 1e-15;
    let cands = [
        cand(1.000, 2.000, 0.50, 10),
        cand(1.003, 1.999, 0.52, 20),
        cand(0.998, 2.004, 0.47, 30),
        cand(1.001, 2.002, 0.51, 40),
    ];
    for mode in [PositionMode::Projected, PositionMode::Neighbour] {
        let est = fuse::<4>(
            &cands,
            &FusionConfig {
                mode,
                eps_m: 0.05,
                min_points: 1,
            },
        )
        .unwrap();
        // Dense reference: stack z_i = (x, y, yaw - median) as rows of a 4x3 matrix Z, centre
        // it, S = Z_c^T Z_c / (n - 1); covariance = S / n + diag(residual terms) / n^2.
        let n = 4.0;
        let rows: Vec<[f64; 3]> = cands
            .iter()
            .map(|c| {
                let p = if mode == PositionMode::Projected {
                    c.projected_position
                } else {
                    c.neighbour_position
                };
                [p[0], p[1], c.yaw - est.pose.yaw]
            })
            .collect();
        let mean: Vec<f64> = (0..3)
            .map(|j| rows.iter().map(|r| r[j]).sum::<f64>() / n)
            .collect();
        for i in 0..3 {
            for j in 0..3 {
                let s: f64 = rows
                    .iter()
                    .map(|r| (r[i] - mean[i]) * (r[j] - mean[j]))
                    .sum::<f64>()
                    / (n - 1.0);
                let mut expect = s / n;
                if i == j {
                    let per: f64 = cands
                        .iter()
                        .map(|c| match (i, mode) {
                            (2, _) => c.yaw_variance,
                            (_, PositionMode::Projected) => c.position_variance,
                            (_, PositionMode::Neighbour) => {
                                c.position_variance + 0.5 * (0.01f64.powi(2) * 2.0)
                            }
                        })
                        .sum();
                    expect += per / (n * n);
                }
                assert!(
                    (est.covariance[i][j] - expect).abs() < COV_TOL,
                    "{mode:?} [{i}][{j}]: {} vs {expect}",
                    est.covariance[i][j]
                );
            }
        }
    }
}
