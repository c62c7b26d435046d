//! End to end on a synthetic floor of keypoints: the localizers recover the exact pose.

mod common;

use common::*;
use floor_db::Map;
use floor_gcn::Weights;
use floor_graph::Graph;
use floor_localize::{
    BaselineLocalizer, Config, EstimatorKind, LocalizeError, Localizer, Scratch, Status, Strategy,
};
use floor_pose::{PositionMode, angle_distance};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg64;

/// Position tolerance with 0.05 px keypoint noise: a few hundredths of a pixel (0.27 mm/px)
/// averaged over the inliers.
const POSITION_TOL_M: f64 = 5e-6;
const YAW_TOL_RAD: f64 = 2e-4;

struct Setup {
    floor: Floor,
    weights: Vec<u8>,
    map: Vec<u8>,
}

fn setup(mount: [f64; 3]) -> Setup {
    let mut rng = Pcg64::seed_from_u64(11);
    let floor = square_floor(&mut rng, 0.1, 6000);
    let weights = weights_file(5);
    let (map, _) = map_file::<N>(&floor, &weights, 5, 0.025, mount, &mut rng, |_| {});
    Setup {
        floor,
        weights,
        map,
    }
}

fn query(setup: &Setup, rng: &mut Pcg64) -> ([f64; 3], Box<Graph<N>>) {
    let truth = [
        unit(rng) * 0.1,
        unit(rng) * 0.1,
        (unit(rng) * 2.0 - 1.0) * std::f64::consts::PI,
    ];
    let (kps, descs) = setup.floor.view(&CAMERA, truth, 0.05, N, rng);
    (
        truth,
        Box::new(Graph::<N>::from_features(IMAGE, &kps, &descs).unwrap()),
    )
}

#[test]
fn both_localizers_recover_random_poses() {
    let setup = setup([0.0; 3]);
    let weights = Weights::parse(&setup.weights).unwrap();
    let map = Map::parse(&setup.map).unwrap();
    // k = every map image, so the embedding of random weights cannot miss the overlap.
    let all = Config {
        k: map.len(),
        ..Config::default()
    };
    let localizer = Localizer::new(weights, map, all).unwrap();
    let baseline = BaselineLocalizer::new(
        map,
        Config {
            k: 3,
            ..Config::default()
        },
    )
    .unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    let mut rng = Pcg64::seed_from_u64(3);
    for _ in 0..8 {
        let (truth, graph) = query(&setup, &mut rng);
        for (name, fix) in [
            (
                "localizer",
                localizer
                    .locate(graph.view(), &mut *scratch, &mut rng)
                    .unwrap(),
            ),
            (
                "baseline",
                baseline
                    .locate(graph.view(), &mut *scratch, &mut rng)
                    .unwrap(),
            ),
        ] {
            assert_eq!(fix.status, Status::Ok, "{name}");
            let error = ((fix.pose.x - truth[0]).powi(2) + (fix.pose.y - truth[1]).powi(2)).sqrt();
            assert!(error < POSITION_TOL_M, "{name}: position error {error} m");
            assert!(
                angle_distance(fix.pose.yaw, truth[2]) < YAW_TOL_RAD,
                "{name}: yaw"
            );
            assert!(fix.inliers >= 8 && fix.used >= 1);
        }
    }
}

#[test]
fn paper_position_mode_is_bounded_by_the_map_spacing() {
    let setup = setup([0.0; 3]);
    let map = Map::parse(&setup.map).unwrap();
    let mut config = Config {
        k: 3,
        ..Config::default()
    };
    config.fusion.mode = PositionMode::Neighbour;
    config.fusion.eps_m = 0.05;
    let baseline = BaselineLocalizer::new(map, config).unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    let mut rng = Pcg64::seed_from_u64(4);
    let (truth, graph) = query(&setup, &mut rng);
    let fix = baseline
        .locate(graph.view(), &mut *scratch, &mut rng)
        .unwrap();
    assert_eq!(fix.status, Status::Ok);
    let error = ((fix.pose.x - truth[0]).powi(2) + (fix.pose.y - truth[1]).powi(2)).sqrt();
    // The mean of neighbour positions: within the grid spacing, far above the refined mode.
    assert!(error < 0.025 && error > POSITION_TOL_M, "error {error} m");
}

#[test]
fn every_estimator_agrees() {
    let setup = setup([0.0; 3]);
    let map = Map::parse(&setup.map).unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    let mut rng = Pcg64::seed_from_u64(8);
    let (truth, graph) = query(&setup, &mut rng);
    for estimator in [
        EstimatorKind::Rigid,
        EstimatorKind::Similarity,
        EstimatorKind::Homography,
    ] {
        let config = Config {
            k: 3,
            estimator,
            ..Config::default()
        };
        let fix = BaselineLocalizer::new(map, config)
            .unwrap()
            .locate(graph.view(), &mut *scratch, &mut rng)
            .unwrap();
        let error = ((fix.pose.x - truth[0]).powi(2) + (fix.pose.y - truth[1]).powi(2)).sqrt();
        assert!(error < 4.0 * POSITION_TOL_M, "{estimator:?}: {error} m");
    }
}

#[test]
fn the_camera_mount_is_taken_out() {
    let mount = [0.01, -0.005, 0.3];
    let setup = setup(mount);
    let map = Map::parse(&setup.map).unwrap();
    let baseline = BaselineLocalizer::new(map, Config::default()).unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    let mut rng = Pcg64::seed_from_u64(9);
    let (camera_truth, graph) = query(&setup, &mut rng);
    let fix = baseline
        .locate(graph.view(), &mut *scratch, &mut rng)
        .unwrap();
    // base_link = camera o mount^-1, so base o mount = camera.
    let (s, c) = fix.pose.yaw.sin_cos();
    let x = fix.pose.x + c * mount[0] - s * mount[1];
    let y = fix.pose.y + s * mount[0] + c * mount[1];
    assert!(
        ((x - camera_truth[0]).powi(2) + (y - camera_truth[1]).powi(2)).sqrt() < POSITION_TOL_M
    );
    assert!(angle_distance(fix.pose.yaw + mount[2], camera_truth[2]) < YAW_TOL_RAD);
}

#[test]
fn bad_frames_and_maps_are_refused_or_failed() {
    let setup = setup([0.0; 3]);
    let weights = Weights::parse(&setup.weights).unwrap();
    let map = Map::parse(&setup.map).unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    let mut rng = Pcg64::seed_from_u64(10);

    // Other weights.
    let other = weights_file(6);
    let other = Weights::parse(&other).unwrap();
    assert!(matches!(
        Localizer::new(other, map, Config::default()),
        Err(LocalizeError::Map(_))
    ));
    assert_eq!(
        Localizer::new(
            weights,
            map,
            Config {
                k: 0,
                ..Config::default()
            }
        )
        .unwrap_err(),
        LocalizeError::BadK { k: 0 }
    );

    // A frame from another camera size.
    let (kps, descs) = setup
        .floor
        .view(&CAMERA, [0.05, 0.05, 0.0], 0.0, N, &mut rng);
    let wrong =
        Graph::<N>::from_features(floor_graph::ImageSize::new(808, 608), &kps, &descs).unwrap();
    let localizer = Localizer::new(weights, map, Config::default()).unwrap();
    assert!(matches!(
        localizer.locate(wrong.view(), &mut *scratch, &mut rng),
        Err(LocalizeError::CameraMismatch {
            frame: (808, 608),
            map: (404, 304)
        })
    ));

    // A frame of somewhere else entirely: unrelated features give no consensus -> failed.
    let mut elsewhere_rng = Pcg64::seed_from_u64(99);
    let elsewhere = square_floor(&mut elsewhere_rng, 0.1, 6000);
    let (kps, descs) = elsewhere.view(&CAMERA, [0.05, 0.05, 0.0], 0.0, N, &mut rng);
    let graph = Graph::<N>::from_features(IMAGE, &kps, &descs).unwrap();
    let fix = localizer
        .locate(graph.view(), &mut *scratch, &mut rng)
        .unwrap();
    assert!(!fix.status.is_ok(), "{:?}", fix.status);
    // Re-ranking (on by default) keeps only images with a fit: here none, or a few spurious.
    assert!(fix.neighbours.len() <= 3);
}

#[test]
fn the_baseline_strategy_is_the_baseline_localizer() {
    let setup = setup([0.0; 3]);
    let weights = Weights::parse(&setup.weights).unwrap();
    let map = Map::parse(&setup.map).unwrap();
    let config = Config {
        k: 3,
        strategy: Strategy::Baseline,
        rerank: None,
        ..Config::default()
    };
    let baseline = BaselineLocalizer::new(map, Config::default()).unwrap();
    let weighted = Localizer::new(weights, map, config).unwrap();
    let unweighted = Localizer::baseline(map, config).unwrap();
    assert_eq!(unweighted.config(), &config);
    let mut scratch = Box::new(Scratch::<N>::new());
    let mut rng = Pcg64::seed_from_u64(12);
    for _ in 0..3 {
        let (_, graph) = query(&setup, &mut rng);
        let seed = rng.next_u64();
        let fixes = [
            baseline.locate(graph.view(), &mut *scratch, &mut Pcg64::seed_from_u64(seed)),
            weighted.locate(graph.view(), &mut *scratch, &mut Pcg64::seed_from_u64(seed)),
            unweighted.locate(graph.view(), &mut *scratch, &mut Pcg64::seed_from_u64(seed)),
        ]
        .map(Result::unwrap);
        assert_eq!(fixes[0].status, Status::Ok);
        assert_eq!(fixes[0], fixes[1]);
        assert_eq!(fixes[0], fixes[2]);
    }
}
