#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod adjust;
pub mod align;
mod error;
pub mod features;
pub mod keyframes;
pub mod mosaic;
mod pipeline;
pub mod register;
mod report;
pub mod retrieve;

use std::path::Path;
use std::time::Instant;

use floor_io::Dataset;
use floor_io::dataset::TIMESTAMP_TOLERANCE;
use floor_io::tum::read_tum;
use rayon::prelude::*;

pub use adjust::{CameraFreedom, Perturbation};
pub use error::SurveyError;
pub use features::FrameFeatures;
pub use pipeline::{ASSUMED_FOCAL_WIDTHS, Priors, Survey, SurveyConfig, solve};
pub use register::{Link, LinkKind, Rejection};
pub use report::{
    CameraPerturbations, DropReason, DroppedFrame, PairResidual, RejectedPair, StageSeconds,
    SurveyReport,
};

/// The optional wheel-odometry file of a dataset folder (TUM, `base_link` in `odom`): the
/// dataset format's name for it, floor-io's.
pub use floor_io::dataset::ODOMETRY_FILE;

/// SIFT on every frame of `dataset`, on every core; a frame that cannot be read or described
/// gets the reason instead. `progress` is called once per frame, from any thread.
///
/// # Errors
/// [`SurveyError::BadConfig`] if the detector refuses `max_keypoints`.
pub fn dataset_features(
    dataset: &Dataset,
    max_keypoints: usize,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<Result<FrameFeatures, String>>, SurveyError> {
    features::detector(max_keypoints)
        .map_err(|_| SurveyError::BadConfig("max_keypoints refused by the SIFT detector"))?;
    let camera = dataset.meta().camera;
    Ok((0..dataset.len())
        .into_par_iter()
        .map_init(
            || features::detector(max_keypoints),
            |sift, i| {
                let out = match (sift.as_mut(), dataset.load_image(i)) {
                    (Ok(sift), Ok(image)) => features::extract(sift, &camera, &image)
                        .map_err(|e| format!("{}: {e}", dataset.frames()[i].image)),
                    (_, Err(e)) => Err(e.to_string()),
                    (Err(e), _) => Err(e.to_string()),
                };
                progress();
                out
            },
        )
        .collect())
}

/// The dataset's anchors (frames with a `groundtruth.tum` pose, as camera poses) and its
/// odometry (`odometry.tum`, as camera poses, joined on timestamps).
///
/// # Errors
/// [`SurveyError::Io`] for an unreadable or malformed `odometry.tum`.
pub fn dataset_priors(dataset: &Dataset) -> Result<Priors, SurveyError> {
    let anchors = (0..dataset.len())
        .filter_map(|i| dataset.camera_pose(i).map(|p| (i, p)))
        .collect();
    let path = dataset.root().join(ODOMETRY_FILE);
    let odometry = if path.exists() {
        let mut odo = read_tum(&path)?;
        odo.sort_by(|a, b| a.timestamp.total_cmp(&b.timestamp));
        dataset
            .frames()
            .iter()
            .map(|f| {
                let k = odo.partition_point(|p| p.timestamp < f.timestamp - TIMESTAMP_TOLERANCE);
                odo.get(k)
                    .filter(|p| (p.timestamp - f.timestamp).abs() <= TIMESTAMP_TOLERANCE)
                    .map(|p| dataset.meta().camera_pose(&p.pose))
            })
            .collect()
    } else {
        Vec::new()
    };
    Ok(Priors { anchors, odometry })
}

/// Surveys a dataset folder: features, priors from its optional `groundtruth.tum` (anchors)
/// and `odometry.tum`, then [`solve`]. Feature time is added to the report.
///
/// # Errors
/// As [`dataset_features`], [`dataset_priors`] and [`solve`].
pub fn survey_dataset(
    dataset: &Dataset,
    config: &SurveyConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<Survey, SurveyError> {
    let priors = dataset_priors(dataset)?;
    survey_dataset_with(dataset, priors, config, progress)
}

/// [`survey_dataset`] with the caller's priors instead of the dataset's own (for example the
/// frames of a new survey localized in an existing map, as anchors).
///
/// # Errors
/// As [`dataset_features`] and [`solve`].
pub fn survey_dataset_with(
    dataset: &Dataset,
    priors: Priors,
    config: &SurveyConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<Survey, SurveyError> {
    config.validate()?;
    let t = Instant::now();
    let features = dataset_features(dataset, config.max_keypoints, progress)?;
    let feature_secs = t.elapsed().as_secs_f64();
    let config = SurveyConfig {
        focal_px: config
            .focal_px
            .or(dataset.meta().camera.optics.map(|(lens, _)| lens.fx)),
        ..*config
    };
    let mut survey = solve(&dataset.meta().camera, &features, &priors, &config)?;
    survey.report.seconds.features = feature_secs;
    survey.report.seconds.total += feature_secs;
    Ok(survey)
}

/// Whether a dataset folder is a survey (some frame has no ground-truth pose).
pub fn is_survey(dataset: &Dataset) -> bool {
    dataset.frames().iter().any(|f| f.pose.is_none())
}

/// Reads a TUM file of camera or `base_link` poses into `(timestamp, pose)` pairs.
///
/// # Errors
/// [`SurveyError::Io`] naming the file.
pub fn read_poses(path: &Path) -> Result<Vec<(f64, floor_graph::Pose2)>, SurveyError> {
    Ok(read_tum(path)?
        .into_iter()
        .map(|p| (p.timestamp, p.pose))
        .collect())
}
