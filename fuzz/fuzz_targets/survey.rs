//! The survey solver on arbitrary frames: copies of one keypoint pattern moved by arbitrary
//! motions and perturbations (so pairs do register and the adjustment runs), arbitrary anchors
//! and odometry. Never a panic; a solved survey has finite poses and an account that adds up.
#![no_main]

use floor_graph::{Descriptor, Pose2};
use floor_io::Camera;
use floor_survey::{FrameFeatures, Priors, SurveyConfig, solve};
use libfuzzer_sys::fuzz_target;

#[derive(arbitrary::Arbitrary, Debug)]
struct Input {
    pattern: Vec<[f32; 2]>,
    frames: Vec<([f32; 3], Vec<(u8, [f32; 2])>, bool)>,
    anchors: Vec<(u8, [f64; 3])>,
    odometry: Vec<Option<[f64; 3]>>,
    ahead: u8,
    huber: f64,
}

fn descriptor(i: usize) -> Descriptor {
    let mut d = [0u8; 128];
    let mut z = (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    for b in &mut d {
        z ^= z << 13;
        z ^= z >> 7;
        z ^= z << 17;
        *b = (z & 0x7f) as u8;
    }
    Descriptor(d)
}

fuzz_target!(|input: Input| {
    let pattern: Vec<[f64; 2]> = input
        .pattern
        .iter()
        .take(96)
        .map(|p| [f64::from(p[0]), f64::from(p[1])])
        .collect();
    let features: Vec<Result<FrameFeatures, String>> = input
        .frames
        .iter()
        .take(12)
        .map(|(motion, nudges, unreadable)| {
            if *unreadable {
                return Err("unreadable".to_owned());
            }
            let (s, c) = f64::from(motion[2]).sin_cos();
            let mut points: Vec<[f64; 2]> = pattern
                .iter()
                .map(|p| {
                    [
                        c * p[0] - s * p[1] + f64::from(motion[0]),
                        s * p[0] + c * p[1] + f64::from(motion[1]),
                    ]
                })
                .collect();
            for (k, d) in nudges.iter().take(16) {
                if let Some(p) = points.get_mut(usize::from(*k)) {
                    p[0] += f64::from(d[0]);
                    p[1] += f64::from(d[1]);
                }
            }
            let descriptors = (0..points.len()).map(descriptor).collect();
            Ok(FrameFeatures {
                points,
                descriptors,
            })
        })
        .collect();
    let priors = Priors {
        anchors: input
            .anchors
            .iter()
            .take(4)
            .map(|(f, p)| (usize::from(*f), Pose2::new(p[0], p[1], p[2])))
            .collect(),
        odometry: input
            .odometry
            .iter()
            .take(12)
            .map(|p| p.map(|p| Pose2::new(p[0], p[1], p[2])))
            .collect(),
    };
    let mut config = SurveyConfig {
        ahead: usize::from(input.ahead),
        ..SurveyConfig::default()
    };
    config.adjust.huber_px = input.huber;
    config.adjust.max_iterations = 8;
    if let Ok(survey) = solve(&Camera::HALF, &features, &priors, &config) {
        let r = &survey.report;
        assert_eq!(survey.poses.len(), features.len());
        assert_eq!(r.posed + r.dropped.len(), r.frames);
        assert!(survey.poses.iter().flatten().all(Pose2::is_finite));
        assert!(r.residual_rms_px.is_finite());
    }
});
