//! The survey drive's geometry, simulated odometry and the featureless strip.

use floor_io::synth::path::{Area, OdometryNoise, SurveyDrive, survey, wheel_odometry};
use floor_io::synth::{FeaturelessStrip, Floor, ProceduralFloor, TextureKind};
use floor_io::{Pose2, wrap_angle};

#[test]
fn lanes_are_joined_by_turns_with_even_steps() {
    let drive = SurveyDrive::default();
    let frames = survey(&Area::from_size(0.3, 0.1), &drive).unwrap();
    // Three lanes of 31 frames and two turns of round(pi * 0.025 / 0.01) = 8 steps, so 7
    // frames inside each.
    assert_eq!(frames.len(), 3 * 31 + 2 * 7);
    for w in frames.windows(2) {
        let ((s0, a), (s1, b)) = (w[0], w[1]);
        let d = (b.x - a.x).hypot(b.y - a.y);
        assert!(s1 > s0);
        // Lane steps are exact apart from the 1 mm wander; turn chords are a little shorter
        // than their arcs.
        assert!((0.0095..0.0105).contains(&d), "step {d}");
        // pi / 8 per turn step, plus the wobble.
        assert!(wrap_angle(b.yaw - a.yaw).abs() < 0.45, "{a:?} -> {b:?}");
    }
    // Lane 1 drives back towards -x at y = 0.05.
    let p = frames[31 + 7 + 10].1;
    assert!((p.y - 0.05).abs() < 1.1e-3 && wrap_angle(p.yaw - std::f64::consts::PI).abs() < 0.03);
    assert!(
        survey(
            &Area::from_size(0.3, 0.1),
            &SurveyDrive { step: 0.0, ..drive }
        )
        .is_err()
    );
}

#[test]
fn odometry_drifts_but_follows_the_steps() {
    let frames = survey(&Area::from_size(0.2, 0.05), &SurveyDrive::default()).unwrap();
    let mut rng = rand_pcg::Pcg64::new(1, 2);
    let odo = wheel_odometry(&frames, &OdometryNoise::default(), &mut rng);
    assert_eq!(odo.len(), frames.len());
    assert_eq!(odo[0].1, Pose2::IDENTITY);
    for k in 1..frames.len() {
        let truth = frames[k - 1].1.inverse().compose(&frames[k].1);
        let meas = odo[k - 1].1.inverse().compose(&odo[k].1);
        assert!((truth.x - meas.x).hypot(truth.y - meas.y) < 1e-3);
        assert!(wrap_angle(truth.yaw - meas.yaw).abs() < 0.01);
    }
}

#[test]
fn the_strip_is_uniform_and_the_rest_untouched() {
    let floor = ProceduralFloor::new(TextureKind::Epoxy, 1, 1e-4).unwrap();
    let strip = FeaturelessStrip {
        floor: ProceduralFloor::new(TextureKind::Epoxy, 1, 1e-4).unwrap(),
        x0: 0.01,
        x1: 0.02,
        value: 0.5,
    };
    let (mut a, mut b) = (vec![0.0f32; 300 * 4], vec![0.0f32; 300 * 4]);
    floor.read_texels(0, 0, 300, 4, &mut a).unwrap();
    strip.read_texels(0, 0, 300, 4, &mut b).unwrap();
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        let cx = ((i % 300) as f64 + 0.5) * 1e-4;
        if (0.01..0.02).contains(&cx) {
            assert_eq!(*y, 0.5);
        } else {
            assert_eq!(x, y);
        }
    }
}
