//! Surveys of small rendered floors, judged against their truth only after the survey: the
//! truth never enters the dataset (except as the anchors of the anchor test).

use std::path::{Path, PathBuf};

use floor_graph::Pose2;
use floor_io::synth::path::{Area, SurveyDrive, survey};
use floor_io::synth::{CameraSim, ProceduralFloor, TextureKind, path_motion, render_survey};
use floor_io::{Camera, Dataset};
use floor_survey::align::{pose_errors, rigid_alignment};
use floor_survey::{DropReason, SurveyConfig, survey_dataset};

struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let p = std::env::temp_dir().join(format!("floor-survey-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).expect("temp dir");
        Self(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Renders a two-lane survey of a 0.1 m long strip (half preset, sensor noise, defocus and
/// motion blur) into `dir`; returns the dataset and the truth (camera poses by frame).
fn render(dir: &Path, seed: u64) -> (Dataset, Vec<Pose2>) {
    let camera = Camera::HALF;
    let floor = ProceduralFloor::new(TextureKind::Epoxy, seed, camera.metres_per_pixel / 2.0)
        .expect("floor");
    let mut sim = CameraSim::new(camera);
    sim.effects.read_noise = 0.004;
    sim.effects.defocus_sigma_px = 0.4;
    let drive = SurveyDrive::default();
    let frames: Vec<(f64, Pose2)> = survey(&Area::from_size(0.1, 0.05), &drive)
        .expect("drive")
        .into_iter()
        .map(|(s, p)| (s / 0.3, p))
        .collect();
    let motion = path_motion(&frames, 0.5e-3);
    let moving: Vec<_> = frames
        .iter()
        .zip(motion)
        .map(|(&(t, p), m)| (t, p, m))
        .collect();
    let dataset =
        render_survey(dir, &sim, &floor, &moving, Pose2::IDENTITY, seed, &|| {}).expect("render");
    (dataset, frames.into_iter().map(|(_, p)| p).collect())
}

fn pairs(poses: &[Option<Pose2>], truth: &[Pose2]) -> Vec<(Pose2, Pose2)> {
    poses
        .iter()
        .zip(truth)
        .filter_map(|(e, t)| e.map(|e| (e, *t)))
        .collect()
}

#[test]
fn a_survey_without_truth_is_posed_to_a_few_micrometres() {
    let dir = TempDir::new("plain");
    let (dataset, truth) = render(&dir.0, 3);
    assert!(
        !dataset.has_groundtruth(),
        "the survey must not carry its truth"
    );
    let survey = survey_dataset(&dataset, &SurveyConfig::default(), &|| {}).expect("survey");
    let r = &survey.report;
    assert_eq!(r.posed, truth.len(), "every frame posed: {r}");
    assert!(r.loop_closures > 0, "the two lanes see each other: {r}");
    assert!(r.residual_rms_px < 0.3, "{r}");
    // The first frame is the origin.
    assert_eq!(survey.poses[0], Some(Pose2::IDENTITY));
    let pairs = pairs(&survey.poses, &truth);
    let t = rigid_alignment(&pairs).expect("alignment");
    let e = pose_errors(&pairs, &t);
    // Measured 0.001-0.002 mm RMS; the bound leaves room for other platforms' rounding.
    assert!(e.rms_m < 0.01e-3, "RMS {} mm", e.rms_m * 1e3);
    assert!(e.max_m < 0.03e-3, "max {} mm", e.max_m * 1e3);
    assert!(e.median_yaw_rad.to_degrees() < 0.01, "{e:?}");
}

#[test]
fn anchors_fix_the_map_frame_and_a_broken_frame_is_dropped_with_its_reason() {
    let dir = TempDir::new("anchors");
    let (_, truth) = render(&dir.0, 5);
    // Four frames surveyed by hand: their poses go into groundtruth.tum, the rest have none.
    let rows = std::fs::read_to_string(dir.0.join("images.csv")).expect("images.csv");
    let stamps: Vec<f64> = rows
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .next()
                .and_then(|t| t.parse().ok())
                .expect("timestamp")
        })
        .collect();
    let anchors: Vec<(f64, Pose2)> = [0, 7, 20, truth.len() - 1]
        .iter()
        .map(|&i| (stamps[i], truth[i]))
        .collect();
    floor_io::tum::write_tum(&dir.0.join("groundtruth.tum"), &anchors).expect("anchors");
    // One frame is damaged on disk.
    std::fs::write(dir.0.join("images/000010.png"), b"not a png").expect("damage");
    let dataset = Dataset::open(&dir.0).expect("open");
    let survey = survey_dataset(&dataset, &SurveyConfig::default(), &|| {}).expect("survey");
    let r = &survey.report;
    assert_eq!(r.anchors, 4, "{r}");
    assert_eq!(r.posed, truth.len() - 1, "{r}");
    assert_eq!(survey.poses[10], None);
    assert!(
        matches!(&r.dropped[..], [d] if d.frame == 10 && matches!(d.reason, DropReason::Unreadable(_))),
        "{:?}",
        r.dropped
    );
    // No alignment: the anchors put the map in the truth's frame.
    let e = pose_errors(&pairs(&survey.poses, &truth), &Pose2::IDENTITY);
    assert!(e.rms_m < 0.05e-3, "unaligned RMS {} mm", e.rms_m * 1e3);
}

#[test]
fn frames_that_see_nothing_in_common_are_reported_not_merged() {
    let dir = TempDir::new("split");
    let (dataset, _) = render(&dir.0, 9);
    let camera = dataset.meta().camera;
    let features = floor_survey::dataset_features(&dataset, 1000, &|| {}).expect("features");
    // The second half of the frames replaced by frames of another floor: nothing links the
    // two halves, and the survey keeps the larger part.
    let other_dir = TempDir::new("split-other");
    let (other, _) = render(&other_dir.0, 10);
    let other_features = floor_survey::dataset_features(&other, 1000, &|| {}).expect("features");
    let n = features.len();
    let cut = 2 * n / 3;
    let mixed: Vec<_> = features[..cut]
        .iter()
        .cloned()
        .chain(other_features[cut..].iter().cloned())
        .collect();
    let survey = floor_survey::solve(
        &camera,
        &mixed,
        &floor_survey::Priors::default(),
        &SurveyConfig::default(),
    )
    .expect("survey");
    let r = &survey.report;
    assert!(r.components >= 2, "{r}");
    assert_eq!(r.posed, cut, "{r}");
    assert!(
        r.dropped
            .iter()
            .all(|d| d.frame >= cut && d.reason == DropReason::NotConnected),
        "{:?}",
        r.dropped
    );
}

#[test]
fn bad_configurations_are_refused() {
    let camera = Camera::HALF;
    let config = SurveyConfig {
        max_keypoints: 5000,
        ..SurveyConfig::default()
    };
    let err = floor_survey::solve(&camera, &[], &Default::default(), &config).unwrap_err();
    assert!(err.to_string().contains("max_keypoints"), "{err}");
    let err = floor_survey::solve(&camera, &[], &Default::default(), &SurveyConfig::default())
        .unwrap_err();
    assert!(err.to_string().contains("at least 2 frames"), "{err}");
}

#[test]
fn lanes_cut_apart_are_joined_by_appearance() {
    let dir = TempDir::new("joined");
    let (dataset, truth) = render(&dir.0, 4);
    let camera = dataset.meta().camera;
    let mut features = floor_survey::dataset_features(&dataset, 1000, &|| {}).expect("features");
    // The turn between the lanes is lost (say, the camera saw a drain cover): nothing in the
    // sequence ties the two lanes any more, only what they both see.
    let lane = 11;
    for f in &mut features[lane..lane + 7] {
        *f = Err("blank".to_owned());
    }
    let survey = floor_survey::solve(
        &camera,
        &features,
        &floor_survey::Priors::default(),
        &SurveyConfig::default(),
    )
    .expect("survey");
    let r = &survey.report;
    assert_eq!(r.components, 1, "{r}");
    assert!(r.retrieval_closures >= 2, "{r}");
    assert_eq!(r.posed, truth.len() - 7, "{r}");
    let pairs = pairs(&survey.poses, &truth);
    let e = pose_errors(&pairs, &rigid_alignment(&pairs).expect("alignment"));
    assert!(e.rms_m < 0.01e-3, "RMS {} mm", e.rms_m * 1e3);
}
