//! Every retrieval strategy on the synthetic keypoint floor: voting, re-ranking, the pose
//! prior, compressed keypoints; and refusals of maps that lack the index a strategy needs.

mod common;

use common::*;
use floor_db::{CompressOptions, Map, VoteOptions};
use floor_gcn::Weights;
use floor_graph::Graph;
use floor_localize::{
    Config, FeatureVoting, LocalizeError, Localizer, Prediction, Prior, Scratch, Status, Strategy,
};
use floor_pose::Pose2;
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

const POSITION_TOL_M: f64 = 5e-6;

struct Setup {
    floor: Floor,
    weights: Vec<u8>,
    plain: Vec<u8>,
    indexed: Vec<u8>,
    compressed: Vec<u8>,
}

fn setup() -> Setup {
    let floor = square_floor(&mut Pcg64::seed_from_u64(11), 0.1, 6000);
    let weights = weights_file(5);
    let build = |configure: &dyn Fn(&mut floor_db::MapBuilder)| {
        map_file::<N>(
            &floor,
            &weights,
            5,
            0.025,
            [0.0; 3],
            &mut Pcg64::seed_from_u64(12),
            |b| configure(b),
        )
        .0
    };
    let plain = build(&|_| {});
    let indexed = build(&|b| {
        b.vote_index(VoteOptions::default()).unwrap();
        b.spatial_cells(0.02).unwrap();
        b.inverted_file(4, 7).unwrap();
    });
    let compressed = build(&|b| {
        b.vote_index(VoteOptions::default()).unwrap();
        b.compress_keypoints(CompressOptions {
            dims: 24,
            max_keypoints: 64,
            ..CompressOptions::default()
        })
        .unwrap();
    });
    Setup {
        floor,
        weights,
        plain,
        indexed,
        compressed,
    }
}

fn query(floor: &Floor, rng: &mut Pcg64) -> ([f64; 3], Box<Graph<N>>) {
    let truth = [
        0.01 + unit(rng) * 0.08,
        0.01 + unit(rng) * 0.08,
        (unit(rng) * 2.0 - 1.0) * std::f64::consts::PI,
    ];
    let (kps, descs) = floor.view(&CAMERA, truth, 0.05, N, rng);
    (
        truth,
        Box::new(Graph::<N>::from_features(IMAGE, &kps, &descs).unwrap()),
    )
}

fn error(fix: &floor_localize::Fix, truth: [f64; 3]) -> f64 {
    ((fix.pose.x - truth[0]).powi(2) + (fix.pose.y - truth[1]).powi(2)).sqrt()
}

#[test]
fn voting_reranking_and_prior_recover_random_poses() {
    let s = setup();
    let weights = Weights::parse(&s.weights).unwrap();
    let map = Map::parse(&s.indexed).unwrap();
    let voting = Strategy::Voting(FeatureVoting::default());
    let configs = [
        ("voting", voting, None),
        ("voting, re-ranked 8 -> 3", voting, Some(8)),
        (
            "embedding, re-ranked 25 -> 3",
            Strategy::Embedding { probes: None },
            Some(25),
        ),
    ];
    let mut scratch = Box::new(Scratch::<N>::new());
    let mut rng = Pcg64::seed_from_u64(3);
    for (name, strategy, rerank) in configs {
        let config = Config {
            strategy,
            rerank,
            ..Config::default()
        };
        let localizer = Localizer::new(weights, map, config).unwrap();
        for _ in 0..6 {
            let (truth, graph) = query(&s.floor, &mut rng);
            let fix = localizer
                .locate(graph.view(), &mut *scratch, &mut rng)
                .unwrap();
            assert_eq!(fix.status, Status::Ok, "{name}");
            assert!(
                error(&fix, truth) < POSITION_TOL_M,
                "{name}: {}",
                error(&fix, truth)
            );
            assert_eq!(fix.neighbours.len(), 3, "{name}");
            // With a prior around the truth, every neighbour lies within its radius.
            let prior = Prior {
                x: truth[0] + 0.003,
                y: truth[1] - 0.002,
                radius: 0.03,
            };
            let fix = localizer
                .locate_near(graph.view(), &prior, &mut *scratch, &mut rng)
                .unwrap();
            assert_eq!(fix.status, Status::Ok, "{name} with prior");
            assert!(error(&fix, truth) < POSITION_TOL_M);
            for &i in &fix.neighbours {
                let p = map.pose(i as usize).unwrap();
                assert!((p[0] - prior.x).hypot(p[1] - prior.y) <= prior.radius);
            }
        }
    }
}

#[test]
fn a_prior_far_away_fails_rather_than_guesses() {
    let s = setup();
    let weights = Weights::parse(&s.weights).unwrap();
    let map = Map::parse(&s.indexed).unwrap();
    let mut rng = Pcg64::seed_from_u64(5);
    let (_, graph) = query(&s.floor, &mut rng);
    let mut scratch = Box::new(Scratch::<N>::new());
    for strategy in [
        Strategy::Voting(FeatureVoting::default()),
        Strategy::Embedding { probes: None },
    ] {
        let config = Config {
            strategy,
            ..Config::default()
        };
        let localizer = Localizer::new(weights, map, config).unwrap();
        let prior = Prior {
            x: 5.0,
            y: 5.0,
            radius: 0.01,
        };
        let fix = localizer
            .locate_near(graph.view(), &prior, &mut *scratch, &mut rng)
            .unwrap();
        assert_eq!(fix.status, Status::NoVerifiedCandidate);
        assert!(fix.neighbours.is_empty());
    }
}

#[test]
fn inverted_file_with_every_list_probed_scores_every_image() {
    let s = setup();
    let weights = Weights::parse(&s.weights).unwrap();
    let map = Map::parse(&s.indexed).unwrap();
    let ivf = Localizer::new(
        weights,
        map,
        Config {
            k: map.len(),
            strategy: Strategy::Embedding { probes: Some(4) },
            ..Config::default()
        },
    )
    .unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    let mut rng = Pcg64::seed_from_u64(6);
    for _ in 0..3 {
        let (_, graph) = query(&s.floor, &mut rng);
        let mut got: Vec<u32> = ivf
            .retrieve(graph.view(), &mut *scratch, None)
            .unwrap()
            .to_vec();
        got.sort_unstable();
        assert_eq!(got, (0..map.len() as u32).collect::<Vec<_>>());
    }
}

#[test]
fn compressed_keypoints_keep_the_pose_exact() {
    let s = setup();
    let weights = Weights::parse(&s.weights).unwrap();
    let map = Map::parse(&s.compressed).unwrap();
    assert_eq!(map.keypoint_code_dims(), Some(24));
    assert!(
        s.compressed.len() * 3 < s.plain.len(),
        "{} vs {}",
        s.compressed.len(),
        s.plain.len()
    );
    let config = Config {
        strategy: Strategy::Voting(FeatureVoting::default()),
        ..Config::default()
    };
    let localizer = Localizer::new(weights, map, config).unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    let mut rng = Pcg64::seed_from_u64(7);
    for _ in 0..6 {
        let (truth, graph) = query(&s.floor, &mut rng);
        let fix = localizer
            .locate(graph.view(), &mut *scratch, &mut rng)
            .unwrap();
        assert_eq!(fix.status, Status::Ok);
        assert!(
            error(&fix, truth) < 2.0 * POSITION_TOL_M,
            "{}",
            error(&fix, truth)
        );
    }
}

#[test]
fn strategies_refuse_maps_without_their_index() {
    let s = setup();
    let weights = Weights::parse(&s.weights).unwrap();
    let plain = Map::parse(&s.plain).unwrap();
    for strategy in [
        Strategy::Voting(FeatureVoting::default()),
        Strategy::Embedding { probes: Some(2) },
    ] {
        let config = Config {
            strategy,
            ..Config::default()
        };
        assert!(matches!(
            Localizer::new(weights, plain, config),
            Err(LocalizeError::Map(_))
        ));
    }
    for bad in [0, 33] {
        let config = Config {
            rerank: Some(bad),
            ..Config::default()
        };
        assert_eq!(
            Localizer::new(weights, plain, config).unwrap_err(),
            LocalizeError::BadK { k: bad }
        );
    }
}

#[test]
fn the_default_votes_where_the_map_has_an_index_and_embeds_elsewhere() {
    let s = setup();
    let weights = Weights::parse(&s.weights).unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    let mut rng = Pcg64::seed_from_u64(9);
    let (_, graph) = query(&s.floor, &mut rng);
    for (bytes, explicit) in [
        (&s.indexed, Strategy::Voting(FeatureVoting::default())),
        (&s.plain, Strategy::Embedding { probes: None }),
    ] {
        let map = Map::parse(bytes).unwrap();
        let auto = Localizer::new(weights, map, Config::default()).unwrap();
        let config = Config {
            strategy: explicit,
            ..Config::default()
        };
        let same = Localizer::new(weights, map, config).unwrap();
        assert_eq!(
            auto.retrieve(graph.view(), &mut *scratch, None).unwrap(),
            same.retrieve(graph.view(), &mut *scratch, None).unwrap()
        );
    }
}

#[test]
fn tracking_verifies_the_images_nearest_the_prior_with_or_without_cells() {
    let s = setup();
    let weights = Weights::parse(&s.weights).unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    for bytes in [&s.plain, &s.indexed] {
        let map = Map::parse(bytes).unwrap();
        let localizer = Localizer::new(weights, map, Config::default()).unwrap();
        let mut rng = Pcg64::seed_from_u64(11);
        let (truth, graph) = query(&s.floor, &mut rng);
        // A prediction a few millimetres off, as a motion model gives.
        let prior = Prior {
            x: truth[0] + 0.004,
            y: truth[1] - 0.003,
            radius: 0.05,
        };
        let fix = localizer
            .track(graph.view(), &prior, None, &mut *scratch, &mut rng)
            .unwrap();
        assert_eq!(fix.status, Status::Ok, "cells: {}", map.cells().is_some());
        assert!(error(&fix, truth) < POSITION_TOL_M);
        // The images verified are the nearest ones, nearest first, all within the radius.
        let distance = |i: u32| {
            let p = map.pose(i as usize).unwrap();
            (p[0] - prior.x).hypot(p[1] - prior.y)
        };
        let got: Vec<u32> = fix.neighbours.iter().copied().collect();
        let mut all: Vec<u32> = (0..map.len() as u32)
            .filter(|&i| distance(i) <= prior.radius)
            .collect();
        all.sort_by(|&a, &b| distance(a).total_cmp(&distance(b)));
        all.truncate(Config::default().k);
        assert_eq!(got, all);
        // A prior over unmapped floor finds nothing to verify and says so.
        let away = Prior {
            x: 4.0,
            y: -4.0,
            radius: 0.05,
        };
        let fix = localizer
            .track(graph.view(), &away, None, &mut *scratch, &mut rng)
            .unwrap();
        assert_eq!(fix.status, Status::NoVerifiedCandidate);
        assert!(fix.neighbours.is_empty());
    }
}

#[test]
fn guided_tracking_agrees_with_exhaustive_matching_and_refuses_a_wrong_prediction() {
    let s = setup();
    let weights = Weights::parse(&s.weights).unwrap();
    let map = Map::parse(&s.indexed).unwrap();
    let localizer = Localizer::new(weights, map, Config::default()).unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    let mut rng = Pcg64::seed_from_u64(23);
    for _ in 0..8 {
        let (truth, graph) = query(&s.floor, &mut rng);
        let prior = Prior {
            x: truth[0] + 0.001,
            y: truth[1],
            radius: 0.05,
        };
        // A motion model's prediction: a millimetre and a degree off, within its tolerance.
        let near = Prediction {
            camera_pose: Pose2::new(truth[0] + 0.001, truth[1] - 0.0005, truth[2] + 0.017),
            position_m: 0.002,
            yaw_rad: 0.035,
        };
        let exhaustive = localizer
            .track(graph.view(), &prior, None, &mut *scratch, &mut rng)
            .unwrap();
        let guided = localizer
            .track(graph.view(), &prior, Some(&near), &mut *scratch, &mut rng)
            .unwrap();
        assert_eq!(exhaustive.status, Status::Ok);
        assert_eq!(guided.status, Status::Ok);
        assert!(
            error(&guided, truth) < POSITION_TOL_M,
            "{}",
            error(&guided, truth)
        );
        assert_eq!(guided.neighbours, exhaustive.neighbours);
        // Nearly all the exhaustive inliers are found in the windows too.
        assert!(
            guided.inliers * 10 >= exhaustive.inliers * 9,
            "guided {} of exhaustive {} inliers",
            guided.inliers,
            exhaustive.inliers
        );

        // A prediction 20 mm off that claims to be good to 1 mm: the windows hold no true
        // match, and the frame is not placed (rather than placed wrong).
        let wrong = Prediction {
            camera_pose: Pose2::new(truth[0] + 0.02, truth[1], truth[2]),
            position_m: 0.001,
            yaw_rad: 0.0,
        };
        let fix = localizer
            .track(graph.view(), &prior, Some(&wrong), &mut *scratch, &mut rng)
            .unwrap();
        assert!(
            fix.status != Status::Ok || error(&fix, truth) < POSITION_TOL_M,
            "a wrong prediction gave a wrong fix ({} m off)",
            error(&fix, truth)
        );
    }
}
