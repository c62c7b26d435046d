//! Localization against the landmark map on the synthetic keypoint floor: the kidnapped
//! search and tracking recover the pose, a frame of another floor fails instead of getting a
//! wrong pose, and bad input is refused.

mod common;

use common::{CAMERA, IMAGE, N, map_file, square_floor, unit, weights_file};
use floor_db::{LandmarkOptions, Map};
use floor_localize::{
    Config, Consensus, Frame, LandmarkConfig, LandmarkLocalizer, LandmarkScratch, LocalizeError,
    Prediction, Status,
};
use floor_pose::Pose2;
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

struct Setup {
    floor: common::Floor,
    map: Vec<u8>,
}

/// A 0.1 m square mapped by a 5 x 5 lattice, with landmarks.
fn setup() -> Setup {
    let mut rng = Pcg64::seed_from_u64(21);
    let floor = square_floor(&mut rng, 0.1, 6000);
    let weights = weights_file(5);
    let (map, _) = map_file::<N>(&floor, &weights, 5, 0.025, [0.0; 3], &mut rng, |b| {
        b.landmarks(LandmarkOptions::default()).unwrap();
    });
    Setup { floor, map }
}

fn truth(rng: &mut Pcg64) -> [f64; 3] {
    [
        unit(rng) * 0.1,
        unit(rng) * 0.1,
        (unit(rng) * 2.0 - 1.0) * std::f64::consts::PI,
    ]
}

fn error_m(fix: &floor_localize::Fix, t: [f64; 3]) -> f64 {
    (fix.camera_pose.x - t[0]).hypot(fix.camera_pose.y - t[1])
}

#[test]
fn landmarks_merge_the_features_each_image_sees() {
    let setup = setup();
    let map = Map::parse(&setup.map).unwrap();
    let landmarks = map.landmarks().unwrap();
    assert!(landmarks.len() > 300, "{} landmarks", landmarks.len());
    // Every landmark is one of the floor's features, where the floor has it.
    for i in 0..landmarks.len() {
        let l = landmarks.get(i).unwrap();
        let nearest = setup
            .floor
            .points
            .iter()
            .enumerate()
            .map(|(j, (p, _, _))| (j, (p[0] - l.position[0]).hypot(p[1] - l.position[1])))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        assert!(
            nearest.1 < 1e-6,
            "landmark {i} is {} m from a feature",
            nearest.1
        );
        let turn = floor_localize_angle(l.orientation, common::Floor::orientation(nearest.0));
        // Stored to 1/256 turn.
        assert!(turn < 0.013, "landmark {i} orientation off by {turn} rad");
        assert!(l.seen >= 3);
    }
}

fn floor_localize_angle(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

#[test]
fn kidnapped_and_tracked_frames_are_placed() {
    let setup = setup();
    let map = Map::parse(&setup.map).unwrap();
    let localizer =
        LandmarkLocalizer::new(map, Config::default(), LandmarkConfig::default()).unwrap();
    let mut scratch = Box::new(LandmarkScratch::new());
    let mut rng = Pcg64::seed_from_u64(3);
    let mut ransac = Pcg64::seed_from_u64(4);
    for _ in 0..10 {
        let t = truth(&mut rng);
        let (keypoints, descriptors) = setup.floor.view(&CAMERA, t, 0.05, N, &mut rng);
        let frame = Frame {
            image: IMAGE,
            keypoints: &keypoints,
            descriptors: &descriptors,
        };
        let fix = localizer.locate(&frame, &mut scratch, &mut ransac).unwrap();
        assert_eq!(fix.status, Status::Ok, "{t:?}");
        assert!(error_m(&fix, t) < 5e-5, "{t:?}: {} m", error_m(&fix, t));
        // Tracked from a prediction 1 mm and 1 degree off.
        let prediction = Prediction {
            camera_pose: Pose2::new(t[0] + 0.001, t[1] - 0.0007, t[2] + 0.017),
            position_m: 0.002,
            yaw_rad: 0.03,
        };
        let tracked = localizer
            .track(&frame, &prediction, &mut scratch, &mut ransac)
            .unwrap();
        assert_eq!(tracked.status, Status::Ok, "{t:?}");
        assert!(
            error_m(&tracked, t) < 5e-5,
            "{t:?}: {} m",
            error_m(&tracked, t)
        );
    }
}

#[test]
fn the_cell_vote_with_early_stop_finds_the_exhaustive_fix() {
    let setup = setup();
    let map = Map::parse(&setup.map).unwrap();
    let exhaustive = LandmarkConfig {
        consensus: Consensus::Exhaustive,
        stop_at: 0,
        ..LandmarkConfig::default()
    };
    let voted = LandmarkConfig::default();
    assert!(matches!(voted.consensus, Consensus::CellVote { .. }) && voted.stop_at > 0);
    let a = LandmarkLocalizer::new(map, Config::default(), exhaustive).unwrap();
    let b = LandmarkLocalizer::new(map, Config::default(), voted).unwrap();
    let mut scratch = Box::new(LandmarkScratch::new());
    let mut rng = Pcg64::seed_from_u64(13);
    for _ in 0..8 {
        let t = truth(&mut rng);
        let (keypoints, descriptors) = setup.floor.view(&CAMERA, t, 0.05, N, &mut rng);
        let frame = Frame {
            image: IMAGE,
            keypoints: &keypoints,
            descriptors: &descriptors,
        };
        let fa = a
            .locate(&frame, &mut scratch, &mut Pcg64::seed_from_u64(1))
            .unwrap();
        let fb = b
            .locate(&frame, &mut scratch, &mut Pcg64::seed_from_u64(1))
            .unwrap();
        assert_eq!(fa.status, Status::Ok, "{t:?}");
        assert_eq!(fb.status, Status::Ok, "{t:?}");
        assert!(error_m(&fb, t) < 5e-5, "{t:?}: {} m", error_m(&fb, t));
        let apart =
            (fa.camera_pose.x - fb.camera_pose.x).hypot(fa.camera_pose.y - fb.camera_pose.y);
        assert!(apart < 1e-5, "{t:?}: the fixes are {apart} m apart");
    }
}

#[test]
fn a_frame_of_another_floor_fails() {
    let setup = setup();
    let map = Map::parse(&setup.map).unwrap();
    let localizer =
        LandmarkLocalizer::new(map, Config::default(), LandmarkConfig::default()).unwrap();
    let mut scratch = Box::new(LandmarkScratch::new());
    let mut rng = Pcg64::seed_from_u64(8);
    let elsewhere = square_floor(&mut rng, 0.1, 6000);
    for _ in 0..5 {
        let t = truth(&mut rng);
        let (keypoints, descriptors) = elsewhere.view(&CAMERA, t, 0.05, N, &mut rng);
        let frame = Frame {
            image: IMAGE,
            keypoints: &keypoints,
            descriptors: &descriptors,
        };
        let fix = localizer.locate(&frame, &mut scratch, &mut rng).unwrap();
        assert!(!fix.status.is_ok(), "placed a frame of another floor");
    }
}

#[test]
fn bad_input_is_refused() {
    let setup = setup();
    let map = Map::parse(&setup.map).unwrap();
    let bad = LandmarkConfig {
        min_consensus: 1,
        ..LandmarkConfig::default()
    };
    assert_eq!(
        LandmarkLocalizer::new(map, Config::default(), bad).unwrap_err(),
        LocalizeError::BadParameter {
            name: "minimum consensus"
        }
    );
    for (bad, name) in [
        (
            LandmarkConfig {
                consensus: Consensus::CellVote { cell_m: 0.001 },
                ..LandmarkConfig::default()
            },
            "consensus cell",
        ),
        (
            LandmarkConfig {
                stop_at: 3,
                ..LandmarkConfig::default()
            },
            "early stop",
        ),
        (
            LandmarkConfig {
                stop_batch: 0,
                ..LandmarkConfig::default()
            },
            "early stop",
        ),
    ] {
        assert_eq!(
            LandmarkLocalizer::new(map, Config::default(), bad).unwrap_err(),
            LocalizeError::BadParameter { name }
        );
    }
    let localizer =
        LandmarkLocalizer::new(map, Config::default(), LandmarkConfig::default()).unwrap();
    let mut scratch = Box::new(LandmarkScratch::new());
    let mut rng = Pcg64::seed_from_u64(9);
    let (keypoints, descriptors) = setup
        .floor
        .view(&CAMERA, [0.05, 0.05, 0.0], 0.0, N, &mut rng);
    let wrong_size = Frame {
        image: floor_graph::ImageSize::new(IMAGE.width + 1, IMAGE.height),
        keypoints: &keypoints,
        descriptors: &descriptors,
    };
    assert!(matches!(
        localizer.locate(&wrong_size, &mut scratch, &mut rng),
        Err(LocalizeError::CameraMismatch { .. })
    ));
    let uneven = Frame {
        image: IMAGE,
        keypoints: &keypoints,
        descriptors: &descriptors[1..],
    };
    assert!(localizer.locate(&uneven, &mut scratch, &mut rng).is_err());
    let prediction = Prediction {
        camera_pose: Pose2::new(f64::NAN, 0.0, 0.0),
        position_m: 0.001,
        yaw_rad: 0.01,
    };
    let frame = Frame {
        image: IMAGE,
        keypoints: &keypoints,
        descriptors: &descriptors,
    };
    assert!(
        localizer
            .track(&frame, &prediction, &mut scratch, &mut rng)
            .is_err()
    );
    // A map without landmarks.
    let mut rng = Pcg64::seed_from_u64(21);
    let floor = square_floor(&mut rng, 0.1, 600);
    let (plain, _) = map_file::<N>(
        &floor,
        &weights_file(5),
        2,
        0.025,
        [0.0; 3],
        &mut rng,
        |_| {},
    );
    let plain = Map::parse(&plain).unwrap();
    assert!(LandmarkLocalizer::new(plain, Config::default(), LandmarkConfig::default()).is_err());
}
