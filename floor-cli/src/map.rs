//! `floor map`: features, graphs and embeddings of a mapping dataset, written as a map file.
//! A dataset without a pose for every frame (a survey drive) is posed first by floor-survey.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use floor_io::{Dataset, Pose2};
use floor_survey::{CameraFreedom, Survey, SurveyConfig};

use crate::CliError;
use crate::outputs::{self, Input, Output};

use crate::frontend::{FeatureArgs, Features};
use crate::localizing::{LocateArgs, localize_dataset};
use crate::mapping::{MapOptions, build_map_corrected};
use crate::progress::progress;
use crate::weights::{Model, check_nodes};

/// Arguments of `floor map`.
#[derive(Debug, Args)]
pub struct MapArgs {
    /// Mapping dataset folder. With a `groundtruth.tum` pose for every image those poses are
    /// used; otherwise (a survey drive) the poses are estimated from the images, with the
    /// frames that have a pose as anchors and an `odometry.tum` as priors.
    #[arg(long)]
    pub dataset: PathBuf,
    /// Weights file (default: the built-in `models/default.fgcn`, or `models/paper.fgcn`
    /// with `--paper`).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// A map for the paper's pipeline (`floor locate --paper`): embeddings from the built-in
    /// `models/paper.fgcn` unless `--model` names another.
    #[arg(long)]
    pub paper: bool,
    /// Graph nodes (and stored keypoints) per map image.
    #[arg(long, default_value_t = 256)]
    pub nodes: usize,
    /// The map file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Extend this map: the dataset's frames are localized in it, surveyed with those fixes
    /// as anchors (so the map frame and the old poses stay as they are), and written
    /// together with the old map's images as one map. The old map must have been built with
    /// the same model and node count, without `--compress`.
    #[arg(long)]
    pub extend: Option<PathBuf>,
    /// Survey options.
    #[command(flatten)]
    pub survey: SurveyArgs,
    /// Feature options.
    #[command(flatten)]
    pub features: FeatureArgs,
    /// Optional sections.
    #[command(flatten)]
    pub sections: MapOptions,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// A survey's default keyframe rule: a new map image when the overlap with the last one drops
/// below this (measured: the same query accuracy and success as every frame on the 0.3 m
/// survey of EVALUATION.md, with a fifth of the images).
pub const DEFAULT_KEYFRAME_OVERLAP: f64 = 0.6;

/// Options of the survey (mapping without ground truth).
#[derive(Clone, Debug, Args)]
pub struct SurveyArgs {
    /// Write every posed frame's pose here (TUM, `base_link` in the map frame).
    #[arg(long)]
    pub poses_out: Option<PathBuf>,
    /// Write the survey's report here as JSON (it is always printed to stderr).
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Render the surveyed floor stitched from the estimated poses (downsampled), with the
    /// survey path (red), the loop closures (blue), the worst pairs (orange) and a scale bar.
    #[arg(long)]
    pub mosaic: Option<PathBuf>,
    /// Keyframes: keep a new map image when its footprint overlaps the last kept one by less
    /// than this fraction (a survey at camera rate holds far more frames than a map needs).
    /// Default: 0.6 for a survey; every frame of a ground-truth map set. 1 keeps every frame.
    #[arg(long, value_parser = parse_overlap)]
    pub keyframe_overlap: Option<f64>,
    /// Estimate the poses from the images even when the ground truth has every frame (the
    /// ground truth then only anchors the map frame).
    #[arg(long)]
    pub survey: bool,
    /// Keypoints per frame for the survey's registration (at most 1024).
    #[arg(long, default_value_t = 1000)]
    pub survey_keypoints: usize,
    /// Each survey frame is registered with this many following frames.
    #[arg(long, default_value_t = 3)]
    pub ahead: usize,
    /// What the survey estimates of each frame's camera besides its pose: `rigid` (the
    /// calibrated camera exactly), `tilt` (height and tilt to first order, 3 per frame) or
    /// `homography` (height and tilt exactly, 5 per frame). The map's keypoints are then
    /// corrected with each frame's estimate.
    #[arg(long, default_value = "tilt", value_parser = parse_freedom)]
    pub survey_camera: CameraFreedom,
    /// Prior standard deviation of each frame's camera tilt (roll and pitch), degrees.
    #[arg(long, default_value_t = 2.0, value_parser = floor_io::flags::positive::<f64>)]
    pub tilt_sigma_deg: f64,
    /// Prior standard deviation of each frame's relative camera height change.
    #[arg(long, default_value_t = 0.03, value_parser = floor_io::flags::positive::<f64>)]
    pub height_sigma: f64,
}

/// `--keyframe-overlap`: a fraction in `(0, 1]`.
fn parse_overlap(s: &str) -> Result<f64, String> {
    let v = floor_io::flags::fraction::<f64>(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err("must be greater than 0 and at most 1".into())
    }
}

fn parse_freedom(s: &str) -> Result<CameraFreedom, String> {
    s.parse()
}

impl SurveyArgs {
    /// The survey configuration the arguments describe.
    pub fn config(&self) -> SurveyConfig {
        let defaults = SurveyConfig::default();
        SurveyConfig {
            max_keypoints: self.survey_keypoints,
            ahead: self.ahead,
            register: floor_survey::register::RegisterConfig {
                homography_inliers: self.survey_camera != CameraFreedom::Rigid,
                ..defaults.register
            },
            adjust: floor_survey::adjust::AdjustConfig {
                freedom: self.survey_camera,
                tilt_sigma_rad: self.tilt_sigma_deg.to_radians(),
                height_sigma: self.height_sigma,
                ..defaults.adjust
            },
            ..defaults
        }
    }

    /// The survey's output files, for [`outputs::check`].
    pub fn outputs(&self) -> Vec<Output<'_>> {
        [
            ("--poses-out", &self.poses_out),
            ("--report", &self.report),
            ("--mosaic", &self.mosaic),
        ]
        .into_iter()
        .filter_map(|(flag, p)| p.as_deref().map(|p| Output::File(flag, p)))
        .collect()
    }
}

/// Checks every output path of `floor map` before any work: files in existing folders, and
/// none of them an input (the dataset's files, the model, the map to extend).
///
/// # Errors
/// The first mistake, naming the flag.
pub fn check_paths(args: &MapArgs) -> Result<(), CliError> {
    let mut inputs = vec![Input::Folder("--dataset", &args.dataset)];
    if let Some(m) = &args.model {
        inputs.push(Input::File("--model", m));
    }
    if let Some(m) = &args.extend {
        inputs.push(Input::File("--extend", m));
    }
    let mut outs = vec![Output::File("--out", &args.out)];
    outs.extend(args.survey.outputs());
    outputs::check(&inputs, &outs)
}

/// The frames of a map, `(frame index, camera pose)`, and the survey that posed them.
#[derive(Debug)]
pub struct MapFrames {
    /// The frames stored as map images.
    pub frames: Vec<(usize, Pose2)>,
    /// The posed frames left out as images by the keyframe rule: their keypoints still join
    /// the landmark merge (`--landmarks`), so a landmark is the mean of every frame that saw
    /// it.
    pub views: Vec<(usize, Pose2)>,
    /// The survey, when the poses were estimated.
    pub survey: Option<Survey>,
}

/// The frames a map is built from, `(frame index, camera pose)`: the ground truth when every
/// frame has one (and `args.survey` is off), otherwise the survey's estimates (its report on
/// stderr and, as asked, its JSON report and poses written).
///
/// # Errors
/// The survey fails, or an output cannot be written.
pub fn map_frames(
    dataset: &Dataset,
    args: &SurveyArgs,
    show_progress: bool,
) -> Result<MapFrames, CliError> {
    map_frames_anchored(dataset, args, None, show_progress)
}

/// [`map_frames`] with anchors from elsewhere (frames localized in a map being extended)
/// added to the dataset's own; any anchor makes it a survey.
///
/// # Errors
/// As [`map_frames`].
pub fn map_frames_anchored(
    dataset: &Dataset,
    args: &SurveyArgs,
    anchors: Option<Vec<(usize, Pose2)>>,
    show_progress: bool,
) -> Result<MapFrames, CliError> {
    let frames: Vec<(usize, Pose2)>;
    if args
        .keyframe_overlap
        .is_some_and(|o| !(o > 0.0 && o <= 1.0))
    {
        return Err("--keyframe-overlap must be in (0, 1]".into());
    }
    let survey = if args.survey || anchors.is_some() || floor_survey::is_survey(dataset) {
        let bar = if show_progress {
            progress(dataset.len(), "survey")
        } else {
            indicatif::ProgressBar::hidden()
        };
        let mut priors = floor_survey::dataset_priors(dataset)?;
        priors.anchors.extend(anchors.into_iter().flatten());
        let survey =
            floor_survey::survey_dataset_with(dataset, priors, &args.config(), &|| bar.inc(1))?;
        bar.finish_and_clear();
        eprintln!("{}", survey.report);
        frames = survey
            .poses
            .iter()
            .enumerate()
            .filter_map(|(i, p)| p.map(|p| (i, p)))
            .collect();
        if let Some(path) = &args.report {
            let json = serde_json::to_vec_pretty(&survey.report)?;
            floor_io::write_bytes_atomic(path, &json)?;
        }
        if let Some(path) = &args.mosaic {
            let (image, info) = floor_survey::mosaic::mosaic(
                dataset,
                &survey,
                &floor_survey::mosaic::MosaicOptions::default(),
            )?;
            floor_io::image::save_rgb_png(path, &image)?;
            eprintln!(
                "{}: {} x {} px at {:.2} mm per pixel, scale bar {} mm",
                path.display(),
                info.size.0,
                info.size.1,
                info.metres_per_pixel * 1e3,
                info.scale_bar_m * 1e3
            );
        }
        Some(survey)
    } else {
        frames = crate::mapping::ground_truth_frames(dataset)?;
        None
    };
    if let Some(path) = &args.poses_out {
        let meta = dataset.meta();
        let poses: Vec<(f64, Pose2)> = frames
            .iter()
            .map(|&(i, p)| (dataset.frames()[i].timestamp, meta.base_pose(&p)))
            .collect();
        floor_io::tum::write_tum(path, &poses)?;
    }
    let mut frames = frames;
    let mut views = Vec::new();
    let keyframe_overlap = args
        .keyframe_overlap
        .or(survey.is_some().then_some(DEFAULT_KEYFRAME_OVERLAP));
    if let Some(max_overlap) = keyframe_overlap.filter(|&o| o < 1.0) {
        let camera = dataset.meta().camera;
        let before = frames.len();
        let kept = floor_survey::keyframes::keyframes(&camera, &frames, max_overlap);
        let mut is_kept = vec![false; frames.len()];
        for &k in &kept {
            is_kept[k] = true;
        }
        views = frames
            .iter()
            .zip(&is_kept)
            .filter(|&(_, &kept)| !kept)
            .map(|(f, _)| *f)
            .collect();
        frames = kept.into_iter().map(|k| frames[k]).collect();
        let poses: Vec<Pose2> = frames.iter().map(|f| f.1).collect();
        let area = floor_survey::keyframes::covered_area(&camera, &poses, 1e-3);
        eprintln!(
            "keyframes: {} of {before} frames (overlap below {max_overlap}), {:.0} images per m^2 over {area:.4} m^2 covered",
            frames.len(),
            frames.len() as f64 / area
        );
    }
    Ok(MapFrames {
        frames,
        views,
        survey,
    })
}

/// [`build_map_onto`] with each survey frame's keypoints corrected by its estimated camera
/// perturbation (its tilt and height of that moment, [`Survey::corrected`]): each keypoint is
/// moved to where the ideal camera at the frame's pose sees that floor point, so that the
/// localizer, which projects the map's keypoints through the ideal camera at the image's
/// pose, finds them where the floor has them. The frames' views (the posed frames that are not
/// keyframes) join the landmark merge. Without a survey, or when every perturbation is nil,
/// no keypoint is moved.
///
/// # Errors
/// As [`build_map_onto`].
#[allow(clippy::too_many_arguments)]
pub fn build_survey_map(
    nodes: usize,
    old: Option<&floor_db::Map<'_>>,
    dataset: &Dataset,
    frames: &MapFrames,
    model: &Model,
    feature_args: &FeatureArgs,
    options: &MapOptions,
    show_progress: bool,
) -> Result<Vec<u8>, CliError> {
    let perturbed = frames.survey.as_ref().filter(|s| {
        s.perturbations
            .iter()
            .flatten()
            .any(|p| *p != floor_survey::Perturbation::NONE)
    });
    let Some(survey) = perturbed else {
        return build_map_corrected(
            nodes,
            old,
            dataset,
            (&frames.frames, &frames.views),
            model,
            feature_args,
            options,
            show_progress,
            &|_, features| features,
        );
    };
    let camera = dataset.meta().camera;
    let [cu, cv] = camera.centre();
    // Rectified pixel -> offset from the centre (+y up) -> the floor's offset -> the ideal
    // camera's pixel; strongest first as before.
    let correct = |i: usize, features: Features| -> Features {
        let (keypoints, descriptors) = features
            .keypoints
            .iter()
            .zip(&features.descriptors)
            .filter_map(|(k, d)| {
                let r = [f64::from(k.x) - cu, cv - f64::from(k.y)];
                let h = survey.corrected(i, r)?;
                let uv = [cu + h[0], cv - h[1]];
                camera.contains(uv).then(|| {
                    let mut k = *k;
                    (k.x, k.y) = (uv[0] as f32, uv[1] as f32);
                    (k, *d)
                })
            })
            .unzip();
        Features {
            keypoints,
            descriptors,
        }
    };
    build_map_corrected(
        nodes,
        old,
        dataset,
        (&frames.frames, &frames.views),
        model,
        feature_args,
        options,
        show_progress,
        &correct,
    )
}

/// The frames of `dataset` that localize in the map being extended, with their camera poses
/// in its frame: the anchors of the new survey.
///
/// # Errors
/// Localization cannot run (a refused map, an unreadable image).
fn localized_anchors(
    bytes: &[u8],
    map: &floor_db::Map<'_>,
    dataset: &Dataset,
    model: &Model,
    args: &MapArgs,
) -> Result<Vec<(usize, Pose2)>, CliError> {
    let nodes = usize::from(map.nodes());
    let locate = LocateArgs {
        nodes: Some(nodes),
        ..LocateArgs::defaults(args.features)
    };
    let results = localize_dataset(bytes, model, dataset, &locate, !args.quiet)?;
    let anchors: Vec<(usize, Pose2)> = results
        .iter()
        .enumerate()
        .filter(|(_, r)| r.ok())
        .filter_map(|(i, r)| r.fix.as_ref().map(|f| (i, f.camera_pose)))
        .collect();
    eprintln!(
        "extend: {} of {} frames localized in the map of {} images; they anchor the new survey",
        anchors.len(),
        dataset.len(),
        map.len()
    );
    if anchors.is_empty() {
        return Err(
            "--extend: no frame of the new survey localizes in the old map; do they overlap?"
                .into(),
        );
    }
    Ok(anchors)
}

/// Runs `floor map`.
///
/// # Errors
/// The dataset or model cannot be read, the survey fails, an image has too few keypoints,
/// writing fails.
pub fn run(args: &MapArgs) -> Result<(), CliError> {
    check_paths(args)?;
    let dataset = Dataset::open(&args.dataset)?;
    // Before any work: a folder mixed from two writes, or an image of another size.
    dataset.verify_folder()?;
    let model = Model::load_or_builtin(args.model.as_deref(), args.paper)?;
    let t = Instant::now();
    let old_bytes = match &args.extend {
        Some(path) => Some(crate::map_file::read_map("--extend", path)?),
        None => None,
    };
    let old = match (&old_bytes, &args.extend) {
        (Some(bytes), Some(path)) => {
            let weights = model.weights()?;
            let name = format!("--extend {}", path.display());
            let map =
                floor_db::Map::parse_for_model(bytes, weights.identity()).map_err(|e| match e {
                    floor_db::MapError::ModelMismatch { .. } => format!(
                        "{name}: built with another model than {} ({e}); pass the model it was \
                         built with as --model",
                        model.name
                    )
                    .into(),
                    e => crate::map_file::map_file_error(&name, e),
                })?;
            // The new images join the old ones' pixel units: the same camera only.
            crate::map_file::check_camera(&map, dataset.meta().camera, 0.0).map_err(|e| {
                format!("{name}: {e}; a map is extended only with frames of its own camera")
            })?;
            if usize::from(map.nodes()) != args.nodes {
                return Err(format!(
                    "--nodes {}: the map to extend ({name}) has {} nodes per image; pass \
                     --nodes {}",
                    args.nodes,
                    map.nodes(),
                    map.nodes()
                )
                .into());
            }
            Some(map)
        }
        _ => None,
    };
    let anchors = match (&old_bytes, &old) {
        (Some(bytes), Some(map)) => Some(localized_anchors(bytes, map, &dataset, &model, args)?),
        _ => None,
    };
    let frames = map_frames_anchored(&dataset, &args.survey, anchors, !args.quiet)?;
    let bytes = build_survey_map(
        check_nodes(args.nodes)?,
        old.as_ref(),
        &dataset,
        &frames,
        &model,
        &args.features,
        &args.sections,
        !args.quiet,
    )?;
    floor_io::write_bytes_atomic(&args.out, &bytes)?;
    let images = frames.frames.len() + old.map_or(0, |m| m.len());
    eprintln!(
        "{}: {} images, {} bytes ({} per image), {:.1} s, model {}",
        args.out.display(),
        images,
        bytes.len(),
        bytes.len() / images.max(1),
        t.elapsed().as_secs_f64(),
        model.name
    );
    if let Ok(map) = floor_db::Map::parse(&bytes)
        && let Some(landmarks) = map.landmarks()
    {
        let section = |wanted: floor_graph::container::Tag| {
            map.sections()
                .filter(|&(t, _)| t == wanted)
                .map(|(_, len)| len)
                .sum::<usize>()
        };
        let landmark_bytes = section(floor_db::tag::LMRK);
        let per_landmark = landmark_bytes as f64 / landmarks.len().max(1) as f64;
        eprintln!(
            "  {} landmarks in {} bytes ({:.1} per landmark, {:.1} per image)",
            landmarks.len(),
            landmark_bytes,
            per_landmark,
            landmarks.len() as f64 / images.max(1) as f64
        );
        if let Some(density) = interior_density(&map, landmarks) {
            eprintln!(
                "  {:.0} landmarks per m^2 among the image centres: {:.2} MB/m^2 of landmarks",
                density,
                density * per_landmark / 1e6
            );
        }
    }
    Ok(())
}

/// Landmarks per square metre within the bounding box of the map images' centres, where
/// every point of the floor is seen by the images around it (`None` for a box of no area).
fn interior_density(map: &floor_db::Map<'_>, landmarks: &floor_db::Landmarks<'_>) -> Option<f64> {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for i in 0..map.len() {
        let p = map.pose(i)?;
        for a in 0..2 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
    let inside = (0..landmarks.len())
        .filter_map(|i| landmarks.get(i))
        .filter(|l| (0..2).all(|a| l.position[a] >= lo[a] && l.position[a] <= hi[a]))
        .count();
    (area > 0.0).then(|| inside as f64 / area)
}
