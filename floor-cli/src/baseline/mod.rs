//! `floor baseline` (feature `opencv`): the same query frames through our default pipeline
//! and through a plain OpenCV similarity pipeline in one run, with the figures of
//! `floor eval` for both and the ratio of their medians (issue 17).
//!
//! The OpenCV pipeline is what a user of OpenCV would write for one frame and its `k`
//! neighbours: `SIFT::create` (OpenCV's defaults, `nfeatures` as given) on the query and on
//! each neighbour's map image, `BFMatcher` (L2) `knnMatch` with k = 2 and Lowe's ratio test,
//! `estimateAffinePartial2D` (RANSAC, 3 px) per neighbour, and the fused answer: the median
//! position and the circular median yaw of the neighbours with enough inliers. The
//! neighbours are our own localizer's (`--retrieval ours`: the pose stage alone is compared)
//! or the `k` map images nearest the query's true position (`--retrieval truth`).
//!
//! This module holds the command: its arguments, the checks of its input and the run of both
//! pipelines; `opencv` holds the OpenCV pipeline, `report` the figures and the files
//! written.

mod opencv;
mod report;

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use floor_db::Map;
use floor_io::Dataset;
use floor_io::cv::{self, CvRansac};
use floor_localize::MAX_NEIGHBOURS;
use serde::Serialize;

pub use opencv::{CvCandidate, cv_candidate, fuse_cv, nearest_map_images, pair_map_images};
pub use report::{BaselineReport, CvSettings, Summary, write_frames_csv};

use crate::CliError;
use crate::frontend::FeatureArgs;
use crate::localizing::{FrameResult, LocateArgs};
use crate::map_file::{QUERY_SCALE_TOLERANCE, check_camera, read_map};
use crate::stats::median;

use crate::locate::localize;

/// Where the OpenCV pipeline's neighbours come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum NeighbourSource {
    /// The map images our localizer used for the same frame (`Fix::neighbours`): the pose
    /// stages alone are compared.
    Ours,
    /// The `k` map images whose centres are nearest the query's true camera position.
    Truth,
}

/// Arguments of `floor baseline`.
#[derive(Debug, Args)]
pub struct BaselineArgs {
    /// The map file, built from `--map-dataset` with its ground truth (`floor map`).
    #[arg(long)]
    pub map: PathBuf,
    /// The mapping dataset folder the map was built from (OpenCV needs the images).
    #[arg(long)]
    pub map_dataset: PathBuf,
    /// Query dataset folder with ground truth.
    #[arg(long)]
    pub dataset: PathBuf,
    /// The OpenCV pipeline's neighbours.
    #[arg(long, value_enum, default_value_t = NeighbourSource::Ours)]
    pub retrieval: NeighbourSource,
    /// Neighbours per frame, for ours and for OpenCV.
    #[arg(long, default_value_t = 3)]
    pub k: usize,
    /// OpenCV SIFT's `nfeatures` (0 keeps every keypoint).
    #[arg(long, default_value_t = 1000)]
    pub cv_features: u32,
    /// Lowe's ratio for OpenCV's matches.
    #[arg(long, default_value_t = 0.8)]
    pub ratio: f32,
    /// A neighbour's fit counts towards OpenCV's answer with at least this many inliers.
    #[arg(long, default_value_t = 10)]
    pub min_inliers: usize,
    /// Keep OpenCV 4.6's SIFT positions as reported; by default a quarter pixel is taken
    /// off x and y, where its upsampled image puts them (see the floor-features README).
    #[arg(long)]
    pub raw_cv_keypoints: bool,
    /// Our SIFT without upsampling (for a map built with `floor map --fast`).
    #[arg(long)]
    pub fast: bool,
    /// Our weights file (default: the built-in model); the map's.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Our RANSAC seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the figures here as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write per-frame errors of both pipelines here (CSV).
    #[arg(long)]
    pub frames_csv: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Refuses bad arguments and input before any work.
fn check_inputs(args: &BaselineArgs, dataset: &Dataset) -> Result<(), CliError> {
    if args.k == 0 || args.k > MAX_NEIGHBOURS {
        return Err(format!("--k must be in 1..={MAX_NEIGHBOURS}").into());
    }
    if !(args.ratio > 0.0 && args.ratio <= 1.0) {
        return Err("--ratio must be in (0, 1]".into());
    }
    if let Some(f) = dataset.frames().iter().find(|f| f.pose.is_none()) {
        return Err(format!(
            "{}: baseline needs ground truth for every query frame; {} has none in groundtruth.tum",
            dataset.root().display(),
            f.image
        )
        .into());
    }
    let outs: Vec<crate::outputs::Output<'_>> =
        [("--json", &args.json), ("--frames-csv", &args.frames_csv)]
            .into_iter()
            .filter_map(|(flag, p)| p.as_deref().map(|p| crate::outputs::Output::File(flag, p)))
            .collect();
    crate::outputs::check(
        &[
            crate::outputs::Input::File("--map", &args.map),
            crate::outputs::Input::Folder("--map-dataset", &args.map_dataset),
            crate::outputs::Input::Folder("--dataset", &args.dataset),
        ],
        &outs,
    )?;
    Ok(())
}

/// Runs both pipelines on the query set.
///
/// # Errors
/// Missing ground truth, cameras that differ from the map's, a map that is not the map
/// dataset's, an image that cannot be read, OpenCV refusing an input.
pub fn evaluate(
    args: &BaselineArgs,
) -> Result<(BaselineReport, Vec<FrameResult>, Vec<FrameResult>), CliError> {
    let dataset = Dataset::open(&args.dataset)?;
    check_inputs(args, &dataset)?;
    let map_dataset = Dataset::open(&args.map_dataset)?;
    let map_bytes = read_map("--map", &args.map)?;
    let map = Map::parse(&map_bytes).map_err(|e| {
        crate::map_file::map_file_error(&format!("--map {}", args.map.display()), e)
    })?;
    check_camera(&map, map_dataset.meta().camera, 0.0)
        .map_err(|e| format!("{}: {e}", args.map_dataset.display()))?;
    check_camera(&map, dataset.meta().camera, QUERY_SCALE_TOLERANCE)
        .map_err(|e| format!("{}: {e}", args.dataset.display()))?;
    let frame_of = pair_map_images(&map, &map_dataset)?;

    // Ours: what `floor eval` runs with default options.
    let locate = LocateArgs {
        model: args.model.clone(),
        k: args.k,
        seed: args.seed,
        ..LocateArgs::defaults(FeatureArgs { fast: args.fast })
    };
    let (_, ours) = localize(&args.map, &dataset, &locate, !args.quiet, &mut |_| Ok(()))?;

    let (theirs, map_images_described, map_features_s) =
        opencv::locate_all(args, &map, (&map_dataset, &frame_of), &dataset, &ours)?;

    let ours_summary = Summary::of(&map_bytes, &dataset, args.k, &ours)?;
    let cv_summary = Summary::of(&map_bytes, &dataset, args.k, &theirs)?;
    let ratio = |a: f64, b: f64| a / b;
    let report = BaselineReport {
        frames: dataset.len(),
        map_images: map.len(),
        k: args.k,
        retrieval: args.retrieval,
        median_position_ratio: ratio(
            ours_summary.report.median_position_mm,
            cv_summary.report.median_position_mm,
        ),
        median_rotation_ratio: ratio(
            ours_summary.report.median_rotation_deg,
            cv_summary.report.median_rotation_deg,
        ),
        median_time_ratio: ratio(ours_summary.median_frame_ms, cv_summary.median_frame_ms),
        ours: ours_summary,
        opencv: cv_summary,
        opencv_settings: CvSettings {
            version: cv::version(),
            nfeatures: args.cv_features,
            ratio: args.ratio,
            ransac_threshold_px: CvRansac::default().threshold_px,
            min_inliers: args.min_inliers,
            quarter_pixel_correction: !args.raw_cv_keypoints,
            map_images_described,
            map_features_s,
        },
    };
    Ok((report, ours, theirs))
}

/// Runs `floor baseline`.
///
/// # Errors
/// As [`evaluate`]; an output cannot be written.
pub fn run(args: &BaselineArgs) -> Result<(), CliError> {
    let (report, ours, theirs) = evaluate(args)?;
    if let Some(path) = &args.json {
        floor_io::write_bytes_atomic(path, &serde_json::to_vec_pretty(&report)?)?;
    }
    if let Some(path) = &args.frames_csv {
        write_frames_csv(path, &ours, &theirs)?;
    }
    outln!("{}", report.table());
    let mut times: Vec<f64> = theirs.iter().map(|r| 1e3 * r.total_s()).collect();
    eprintln!(
        "OpenCV: {} map images described in {:.2} s (once, not in the time per frame); \
         query median {:.2} ms",
        report.opencv_settings.map_images_described,
        report.opencv_settings.map_features_s,
        median(&mut times)
    );
    Ok(())
}
