//! Synthetic poses end to end: two frames' keypoints from one set of world points under known
//! poses, fitted, turned into candidates and fused; the query pose must come back.
#![allow(clippy::unwrap_used, missing_docs)]

mod synthetic;

use core::f64::consts::PI;
use floor_pose::*;
use synthetic::*;

/// Noise-free data: the projected position must be exact to this, metres.
const EXACT_POSITION_M: f64 = 1e-6;
/// Noise-free data: yaw to this, radians.
const EXACT_YAW_RAD: f64 = 1e-7;

fn check_exact<E: Estimator>(estimator: &E, query: Pose2, neighbour: Pose2, seed: u64) {
    let mut r = rng(seed);
    let floor = Floor::new(&mut r, 400, [query.x, query.y], 0.08);
    let pairs = floor.pairs(&query, &neighbour);
    assert!(pairs.len() >= 20, "only {} shared points", pairs.len());
    let fit = ransac(estimator, &pairs, &RansacConfig::default(), &mut r).unwrap();
    assert_eq!(fit.inliers, pairs.len());
    let cam = camera();
    let c = candidate(&fit, &cam, &neighbour, &cam).unwrap();
    let err = ((c.projected_position[0] - query.x).powi(2)
        + (c.projected_position[1] - query.y).powi(2))
    .sqrt();
    assert!(
        err < EXACT_POSITION_M,
        "{query:?} from {neighbour:?}: position error {err} m"
    );
    assert!(
        angle_distance(c.yaw, query.yaw) < EXACT_YAW_RAD,
        "{query:?} from {neighbour:?}: yaw {}",
        c.yaw
    );
    assert_eq!(c.neighbour_position, [neighbour.x, neighbour.y]);
}

#[test]
fn rigid_similarity_and_homography_recover_the_query_pose() {
    let cases = [
        (Pose2::new(1.0, 2.0, 0.3), Pose2::new(1.01, 1.995, 0.9)),
        (Pose2::new(-3.0, 0.5, -2.0), Pose2::new(-3.02, 0.51, 2.5)),
        // Across the wrap: query just below pi, neighbour just above -pi.
        (
            Pose2::new(10.0, -7.0, PI - 0.05),
            Pose2::new(10.005, -7.01, -PI + 0.1),
        ),
        (Pose2::new(0.0, 0.0, -PI), Pose2::new(0.0, 0.0, PI / 2.0)),
        // Same pose.
        (Pose2::new(4.0, 4.0, 1.0), Pose2::new(4.0, 4.0, 1.0)),
    ];
    for (i, (q, n)) in cases.into_iter().enumerate() {
        check_exact(&RigidEstimator, q, n, i as u64);
        check_exact(&SimilarityEstimator::default(), q, n, i as u64);
        check_exact(&HomographyEstimator, q, n, i as u64);
    }
}

#[test]
fn pixel_rotation_sign_is_the_v_flip() {
    // The query is the neighbour turned counter-clockwise by 0.5 rad in the world. Seen in
    // pixel coordinates (v down) the fit from query to neighbour pixels rotates by -0.5, and
    // the query yaw is the neighbour yaw minus that angle.
    let query = Pose2::new(0.0, 0.0, 0.2);
    let neighbour = Pose2::new(0.0, 0.0, 0.2 - 0.5);
    let mut r = rng(9);
    let floor = Floor::new(&mut r, 200, [0.0, 0.0], 0.05);
    let fit = ransac(
        &RigidEstimator,
        &floor.pairs(&query, &neighbour),
        &RansacConfig::default(),
        &mut r,
    )
    .unwrap();
    assert!((fit.model.angle + 0.5).abs() < 1e-9, "{:?}", fit.model);
    let c = candidate(&fit, &camera(), &neighbour, &camera()).unwrap();
    assert!(angle_distance(c.yaw, 0.2) < 1e-9);
}

/// The whole stage: descriptors matched per neighbour, RANSAC, candidates, fusion, with an
/// unrelated neighbour among the retrieved ones.
fn full_stage(noise_px: f64, seed: u64) -> (Pose2, Estimate, Estimate) {
    let mut r = rng(seed);
    let query = Pose2::new(2.0, 3.0, PI - 0.2);
    let floor = Floor::new(&mut r, 3000, [2.0, 3.0], 0.12);
    let (qk, qd) = floor.view(&mut r, &query, noise_px, 4, 256);
    let neighbours = [
        Pose2::new(2.01, 3.005, -PI + 0.3),
        Pose2::new(1.992, 2.997, PI - 0.4),
        Pose2::new(2.004, 3.012, 1.0),
    ];
    let elsewhere = Floor::new(&mut r, 3000, [9.0, 9.0], 0.12);
    let far = Pose2::new(9.0, 9.0, 0.0);
    let cam = camera();
    let mut cands: heapless::Vec<Candidate, 8> = heapless::Vec::new();
    let estimator = SimilarityEstimator::default();
    for (f, pose) in [
        (&floor, neighbours[0]),
        (&elsewhere, far),
        (&floor, neighbours[1]),
        (&floor, neighbours[2]),
    ] {
        let (nk, nd) = f.view(&mut r, &pose, noise_px, 4, 256);
        let q = FeaturesRef::new(&qk, &qd).unwrap();
        let n = FeaturesRef::new(&nk, &nd).unwrap();
        match fit_neighbour::<_, _, 256>(
            &estimator,
            &q,
            &n,
            &MatchConfig::default(),
            None,
            &RansacConfig::default(),
            &mut r,
        ) {
            Ok(fit) => cands
                .push(candidate(&fit, &cam, &pose, &cam).unwrap())
                .unwrap(),
            Err(e) => assert_eq!(e.kind(), ErrorKind::Failed, "{e}"),
        }
    }
    // The unrelated neighbour must not produce a candidate.
    assert_eq!(cands.len(), 3);
    let projected = fuse::<8>(&cands, &FusionConfig::default()).unwrap();
    let paper = fuse::<8>(
        &cands,
        &FusionConfig {
            mode: PositionMode::Neighbour,
            eps_m: 0.05,
            min_points: 1,
        },
    )
    .unwrap();
    (query, projected, paper)
}

#[test]
fn full_stage_without_noise_is_exact() {
    let (query, est, paper) = full_stage(0.0, 21);
    // Keypoints are f32: 808 px in f32 is exact to 6e-5 px = 8e-9 m, far below the tolerance.
    assert!(
        (est.pose.x - query.x).abs() < EXACT_POSITION_M
            && (est.pose.y - query.y).abs() < EXACT_POSITION_M,
        "{est:?}"
    );
    assert!(angle_distance(est.pose.yaw, query.yaw) < 1e-6);
    assert_eq!(est.cluster_size, 3);
    // The paper's mode: the mean of the three neighbour positions.
    assert!(
        (paper.pose.x - (2.01 + 1.992 + 2.004) / 3.0).abs() < 1e-12,
        "{paper:?}"
    );
    assert!((paper.pose.y - (3.005 + 2.997 + 3.012) / 3.0).abs() < 1e-12);
    assert!(paper.covariance[0][0] > est.covariance[0][0]);
}

#[test]
fn full_stage_with_pixel_noise() {
    // 0.3 px noise, about 100 inliers per neighbour, 3 neighbours: the centre is known to
    // about 0.3 / sqrt(300) px. Allow 0.15 px = 2e-5 m and 1e-3 rad.
    const NOISY_POSITION_M: f64 = 2e-5;
    const NOISY_YAW_RAD: f64 = 1e-3;
    let (query, est, _) = full_stage(0.3, 22);
    let err = ((est.pose.x - query.x).powi(2) + (est.pose.y - query.y).powi(2)).sqrt();
    assert!(err < NOISY_POSITION_M, "error {err} m");
    assert!(angle_distance(est.pose.yaw, query.yaw) < NOISY_YAW_RAD);
    // The covariance is positive and its position part is of the order of the error.
    assert!(est.covariance[0][0] > 0.0 && est.covariance[2][2] > 0.0);
    let sd = est.covariance[0][0].sqrt();
    assert!(sd < 10.0 * NOISY_POSITION_M && sd > 1e-9, "sd {sd}");
}
