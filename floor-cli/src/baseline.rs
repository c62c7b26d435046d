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

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Args, ValueEnum};
use floor_db::Map;
use floor_graph::Camera;
use floor_io::cv::{self, CvRansac, OpenCvSift, OpenCvSiftConfig};
use floor_io::{Dataset, GrayImage, Pose2};
use floor_localize::{Fix, MAX_NEIGHBOURS, Status};
use serde::Serialize;

use crate::CliError;
use crate::eval::{Report, errors, report};
use crate::frontend::{FeatureArgs, Features, rectify};
use crate::localizing::{FrameResult, LocateArgs};
use crate::locate::localize;
use crate::map_file::{QUERY_SCALE_TOLERANCE, check_camera, read_map};
use crate::progress::progress;
use crate::stats::{median, quantile};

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

/// The figures of one pipeline: `floor eval`'s report plus the tail of the error
/// distribution and the time per frame.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// What `floor eval` reports for these results.
    #[serde(flatten)]
    pub report: Report,
    /// 90th percentile of the position error of successful fixes, mm.
    pub p90_position_mm: f64,
    /// Largest position error of a successful fix, mm.
    pub max_position_mm: f64,
    /// Median time per frame, image -> pose, ms.
    pub median_frame_ms: f64,
}

impl Summary {
    fn of(
        map_bytes: &[u8],
        dataset: &Dataset,
        k: usize,
        results: &[FrameResult],
    ) -> Result<Self, CliError> {
        let report = report(map_bytes, dataset, k, results)?;
        let mut pos: Vec<f64> = errors(results).iter().flatten().map(|e| e.0).collect();
        let max_position_mm = pos.iter().copied().reduce(f64::max).unwrap_or(f64::NAN);
        Ok(Self {
            p90_position_mm: quantile(&mut pos, 0.9),
            max_position_mm,
            median_frame_ms: report.total.median_ms,
            report,
        })
    }

    fn row(&self, name: &str) -> String {
        let r = &self.report;
        format!(
            "| {name} | {:.1} % | {:.1} % | {:.4} | {:.4} | {:.4} | {:.4} | {:.2} |",
            100.0 * r.success_rate,
            100.0 * r.failure_rate,
            r.median_position_mm,
            self.p90_position_mm,
            self.max_position_mm,
            r.median_rotation_deg,
            self.median_frame_ms
        )
    }
}

/// The OpenCV pipeline's settings, as run.
#[derive(Clone, Debug, Serialize)]
pub struct CvSettings {
    /// OpenCV's version.
    pub version: String,
    /// `SIFT::create`'s `nfeatures`.
    pub nfeatures: u32,
    /// Lowe's ratio.
    pub ratio: f32,
    /// `estimateAffinePartial2D`'s RANSAC threshold, pixels.
    pub ransac_threshold_px: f64,
    /// Inliers a neighbour needs to count.
    pub min_inliers: usize,
    /// Whether the quarter-pixel offset of OpenCV 4.6's SIFT was taken off.
    pub quarter_pixel_correction: bool,
    /// Map images whose features were computed (each once, not timed per frame).
    pub map_images_described: usize,
    /// Seconds spent on them.
    pub map_features_s: f64,
}

/// Everything `floor baseline` measures.
#[derive(Clone, Debug, Serialize)]
pub struct BaselineReport {
    /// Query frames.
    pub frames: usize,
    /// Map images.
    pub map_images: usize,
    /// Neighbours per frame.
    pub k: usize,
    /// Where OpenCV's neighbours came from.
    pub retrieval: NeighbourSource,
    /// Our default `floor locate`.
    pub ours: Summary,
    /// The OpenCV pipeline.
    pub opencv: Summary,
    /// Its settings.
    pub opencv_settings: CvSettings,
    /// Our median position error over OpenCV's (below 1: ours is more accurate).
    pub median_position_ratio: f64,
    /// Our median rotation error over OpenCV's.
    pub median_rotation_ratio: f64,
    /// Our median time per frame over OpenCV's.
    pub median_time_ratio: f64,
}

impl BaselineReport {
    /// The figures as a markdown table with the ratios below it.
    pub fn table(&self) -> String {
        format!(
            "{} query frames against {} map images, k = {}, OpenCV neighbours: {:?}\n\n\
             | pipeline | success (< 5 mm) | failed | median position (mm) | p90 (mm) | max (mm) | median yaw (deg) | median time per frame (ms) |\n\
             | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n{}\n{}\n\n\
             ours / OpenCV: median position {:.3}, median yaw {:.3}, median time {:.3}",
            self.frames,
            self.map_images,
            self.k,
            self.retrieval,
            self.ours.row("ours (floor locate defaults)"),
            self.opencv.row(&format!(
                "OpenCV {} SIFT {} + ratio {} + estimateAffinePartial2D",
                self.opencv_settings.version,
                self.opencv_settings.nfeatures,
                self.opencv_settings.ratio
            )),
            self.median_position_ratio,
            self.median_rotation_ratio,
            self.median_time_ratio
        )
    }
}

/// What one neighbour says about the query's camera pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CvCandidate {
    /// Camera position, metres.
    pub position: [f64; 2],
    /// Camera yaw, radians.
    pub yaw: f64,
    /// Inliers of the fit.
    pub inliers: usize,
}

/// The candidate of one fit of query pixels to neighbour pixels (as floor-pose's
/// `candidate`): the query's image centre through the fit into the neighbour image and on to
/// the world with the neighbour's camera pose; the yaw is the neighbour's minus the fit's
/// pixel rotation (the v axis points down, so a clockwise pixel rotation is a
/// counter-clockwise world one). `None` for a non-finite result.
pub fn cv_candidate(fit: &cv::CvFit, camera: &Camera, neighbour: &Pose2) -> Option<CvCandidate> {
    let in_neighbour = fit.apply(camera.centre());
    let position = camera.pixel_to_world(neighbour, in_neighbour)?;
    let m = &fit.matrix;
    let yaw = floor_io::wrap_angle(neighbour.yaw - m[1][0].atan2(m[0][0]));
    (yaw.is_finite() && position.iter().all(|c| c.is_finite())).then_some(CvCandidate {
        position,
        yaw,
        inliers: fit.inliers,
    })
}

/// The median of `v` (sorted in place), the mean of the middle two for an even count.
fn middle(v: &mut [f64]) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(v[n / 2]),
        _ => Some(0.5 * (v[n / 2 - 1] + v[n / 2])),
    }
}

/// OpenCV's answer from its candidates: those with at least `min_inliers` inliers, their
/// per-axis median position and the circular median of their yaws (robust to one wrong
/// neighbour out of three, with no tuning). `None` if no candidate qualifies.
pub fn fuse_cv(candidates: &[CvCandidate], min_inliers: usize) -> Option<(Pose2, usize, usize)> {
    let used: Vec<&CvCandidate> = candidates
        .iter()
        .filter(|c| c.inliers >= min_inliers)
        .collect();
    let mut xs: Vec<f64> = used.iter().map(|c| c.position[0]).collect();
    let mut ys: Vec<f64> = used.iter().map(|c| c.position[1]).collect();
    let yaws: Vec<f64> = used.iter().map(|c| c.yaw).collect();
    let (x, y) = (middle(&mut xs)?, middle(&mut ys)?);
    let yaw = floor_pose::circular_median(&yaws).ok()?;
    let inliers = used.iter().map(|c| c.inliers).sum();
    Some((Pose2::new(x, y, yaw), used.len(), inliers))
}

/// For each map image, the index of the mapping dataset's frame with its camera pose.
///
/// # Errors
/// A map image has no frame with its pose (the map was built from another dataset, or from
/// a survey's estimated poses).
pub fn pair_map_images(map: &Map<'_>, dataset: &Dataset) -> Result<Vec<usize>, CliError> {
    const TOLERANCE: f64 = 1e-9;
    let mut posed: Vec<(Pose2, usize)> = (0..dataset.len())
        .filter_map(|j| dataset.camera_pose(j).map(|p| (p, j)))
        .collect();
    posed.sort_by(|a, b| a.0.x.total_cmp(&b.0.x));
    (0..map.len())
        .map(|i| {
            let p = map
                .pose(i)
                .ok_or_else(|| format!("map image {i} has no pose"))?;
            let from = posed.partition_point(|q| q.0.x < p[0] - TOLERANCE);
            posed[from..]
                .iter()
                .take_while(|q| q.0.x <= p[0] + TOLERANCE)
                .find(|q| {
                    (q.0.y - p[1]).abs() <= TOLERANCE
                        && floor_pose::angle_distance(q.0.yaw, p[2]) <= TOLERANCE
                })
                .map(|q| q.1)
                .ok_or_else(|| {
                    format!(
                        "map image {i} (camera at {:.6}, {:.6}, {:.6}) matches no frame of {} by \
                         its ground-truth pose: give the dataset the map was built from",
                        p[0],
                        p[1],
                        p[2],
                        dataset.root().display()
                    )
                    .into()
                })
        })
        .collect()
}

/// The `k` map images whose camera positions are nearest `position`, nearest first.
pub fn nearest_map_images(map: &Map<'_>, position: [f64; 2], k: usize) -> Vec<u32> {
    let mut by_distance: Vec<(f64, u32)> = (0..map.len())
        .filter_map(|i| {
            let p = map.pose(i)?;
            let (dx, dy) = (p[0] - position[0], p[1] - position[1]);
            Some((dx * dx + dy * dy, u32::try_from(i).ok()?))
        })
        .collect();
    by_distance.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    by_distance.into_iter().take(k).map(|(_, i)| i).collect()
}

/// OpenCV's SIFT with the positions made comparable with ours: optionally a quarter pixel
/// off (OpenCV 4.6 reports upsampled keypoints at `x_up / 2`, it sampled at
/// `x_up / 2 - 0.25`), then the lens taken out into the ideal camera of the map's scale as
/// our front end does ([`rectify`]).
struct CvFront {
    sift: OpenCvSift,
    quarter_pixel: bool,
    scale: f64,
}

impl CvFront {
    fn features(&mut self, image: &GrayImage, camera: &Camera) -> Result<Features, CliError> {
        let (mut keypoints, mut descriptors) = (Vec::new(), Vec::new());
        self.sift
            .detect_and_compute(image, &mut keypoints, &mut descriptors)?;
        if self.quarter_pixel {
            for k in &mut keypoints {
                k.x -= 0.25;
                k.y -= 0.25;
            }
        }
        if camera.optics.is_some() || camera.metres_per_pixel != self.scale {
            return Ok(rectify(camera, self.scale, &keypoints, &descriptors));
        }
        Ok((keypoints, descriptors))
    }
}

/// Matches, fits and fuses one query against its neighbours.
fn locate_cv(
    query: &Features,
    neighbours: &[(Pose2, &Features)],
    camera: &Camera,
    args: &BaselineArgs,
) -> Result<Option<(Pose2, usize, usize)>, CliError> {
    let ransac = CvRansac::default();
    let mut found = Vec::with_capacity(neighbours.len());
    for (pose, feats) in neighbours {
        let matches = cv::ratio_match(&query.1, &feats.1, args.ratio)?;
        if matches.len() < 2 {
            continue;
        }
        let mut src = Vec::with_capacity(matches.len());
        let mut dst = Vec::with_capacity(matches.len());
        for m in &matches {
            let (Some(q), Some(t)) = (query.0.get(m.query), feats.0.get(m.train)) else {
                continue;
            };
            src.push([f64::from(q.x), f64::from(q.y)]);
            dst.push([f64::from(t.x), f64::from(t.y)]);
        }
        if let Some(fit) = cv::estimate_affine_partial_2d(&src, &dst, &ransac)? {
            found.extend(cv_candidate(&fit, camera, pose));
        }
    }
    Ok(fuse_cv(&found, args.min_inliers))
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

    // OpenCV, on one thread like ours.
    cv::single_thread()?;
    let c = map.camera();
    let camera = Camera::ideal(c.width, c.height, c.metres_per_pixel);
    camera.validate().map_err(|e| format!("map camera: {e}"))?;
    let mut front = CvFront {
        sift: OpenCvSift::new(OpenCvSiftConfig {
            nfeatures: args.cv_features,
            ..OpenCvSiftConfig::default()
        })?,
        quarter_pixel: !args.raw_cv_keypoints,
        scale: c.metres_per_pixel,
    };
    let (query_camera, map_camera) = (dataset.meta().camera, map_dataset.meta().camera);
    let mut cache: HashMap<u32, Features> = HashMap::new();
    let mut map_features_s = 0.0;
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        progress(dataset.len(), "opencv")
    };
    let mut theirs = Vec::with_capacity(dataset.len());
    for (i, r) in ours.iter().enumerate() {
        let truth = r
            .truth
            .ok_or_else(|| format!("{}: no ground truth", r.image))?;
        let ids: Vec<u32> = match args.retrieval {
            NeighbourSource::Ours => r
                .fix
                .as_ref()
                .map(|f| f.neighbours.iter().copied().take(args.k).collect())
                .unwrap_or_default(),
            NeighbourSource::Truth => {
                let t = dataset.meta().camera_pose(&truth);
                nearest_map_images(&map, [t.x, t.y], args.k)
            }
        };
        let t = Instant::now();
        for &id in &ids {
            if cache.contains_key(&id) {
                continue;
            }
            let j = *frame_of
                .get(id as usize)
                .ok_or_else(|| format!("map image {id} is not in the map"))?;
            let image = map_dataset.load_image(j)?;
            let feats = front
                .features(&image, &map_camera)
                .map_err(|e| format!("{}: {e}", map_dataset.frames()[j].image))?;
            cache.insert(id, feats);
        }
        map_features_s += t.elapsed().as_secs_f64();
        let neighbours: Vec<(Pose2, &Features)> = ids
            .iter()
            .filter_map(|id| {
                let p = map.pose(*id as usize)?;
                Some((Pose2::new(p[0], p[1], p[2]), cache.get(id)?))
            })
            .collect();
        let image = dataset.load_image(i)?;
        let t = Instant::now();
        let query = front
            .features(&image, &query_camera)
            .map_err(|e| format!("{}: {e}", r.image))?;
        let features_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let answer = locate_cv(&query, &neighbours, &camera, args)?;
        let locate_s = t.elapsed().as_secs_f64();
        let mut fix = Fix {
            status: Status::NoVerifiedCandidate,
            pose: Pose2::IDENTITY,
            camera_pose: Pose2::IDENTITY,
            covariance: [[0.0; 3]; 3],
            camera_covariance: [[0.0; 3]; 3],
            inliers: 0,
            used: 0,
            // OpenCV's estimateAffinePartial2D fits a similarity.
            model: floor_pose::ModelKind::Similarity,
            neighbours: Default::default(),
        };
        for &id in &ids {
            let _ = fix.neighbours.push(id);
        }
        if let Some((camera_pose, used, inliers)) = answer {
            fix.status = Status::Ok;
            fix.camera_pose = camera_pose;
            fix.pose = dataset.meta().base_pose(&camera_pose);
            (fix.used, fix.inliers) = (used, inliers);
        }
        let placed = fix.status.is_ok();
        theirs.push(FrameResult {
            timestamp: r.timestamp,
            image: r.image.clone(),
            fix: Some(fix),
            failure: (!placed).then_some(floor_loc::Failure::NoVerifiedCandidate),
            mode: if placed {
                floor_loc::Mode::Global
            } else {
                floor_loc::Mode::Lost
            },
            truth: r.truth,
            features_s,
            graph_s: 0.0,
            embed_s: 0.0,
            locate_s,
        });
        bar.inc(1);
    }
    bar.finish_and_clear();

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
            map_images_described: cache.len(),
            map_features_s,
        },
    };
    Ok((report, ours, theirs))
}

/// Writes one line per frame: both pipelines' status, position and yaw errors and time.
///
/// # Errors
/// The file cannot be written.
pub fn write_frames_csv(
    path: &Path,
    ours: &[FrameResult],
    theirs: &[FrameResult],
) -> Result<(), CliError> {
    let (e_ours, e_theirs) = (errors(ours), errors(theirs));
    floor_io::write_atomic(path, |w: &mut dyn std::io::Write| {
        writeln!(
            w,
            "timestamp,image,neighbours,ours_status,ours_position_mm,ours_yaw_deg,ours_ms,\
             opencv_status,opencv_position_mm,opencv_yaw_deg,opencv_ms,opencv_used,opencv_inliers"
        )?;
        for (((a, b), ea), eb) in ours.iter().zip(theirs).zip(&e_ours).zip(&e_theirs) {
            let image = if a.image.contains([',', '"']) {
                format!("\"{}\"", a.image.replace('"', "\"\""))
            } else {
                a.image.clone()
            };
            let ids: Vec<String> = b
                .fix
                .iter()
                .flat_map(|f| f.neighbours.iter().map(u32::to_string))
                .collect();
            let status = |r: &FrameResult| if r.ok() { "ok" } else { "failed" };
            let err = |e: &Option<(f64, f64)>| {
                e.map_or((String::new(), String::new()), |(p, y)| {
                    (format!("{p:.6}"), format!("{y:.6}"))
                })
            };
            let ((pa, ya), (pb, yb)) = (err(ea), err(eb));
            let (used, inliers) = b.fix.as_ref().map_or((0, 0), |f| (f.used, f.inliers));
            writeln!(
                w,
                "{},{image},{},{},{pa},{ya},{:.3},{},{pb},{yb},{:.3},{used},{inliers}",
                a.timestamp,
                ids.join(" "),
                status(a),
                1e3 * a.total_s(),
                status(b),
                1e3 * b.total_s()
            )?;
        }
        Ok(())
    })?;
    Ok(())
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
    println!("{}", report.table());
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

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;

    fn cand(x: f64, y: f64, yaw: f64, inliers: usize) -> CvCandidate {
        CvCandidate {
            position: [x, y],
            yaw,
            inliers,
        }
    }

    #[test]
    fn fusion_takes_medians_of_the_neighbours_with_enough_inliers() {
        let c = [
            cand(1.0, 2.0, PI - 0.01, 50),
            cand(1.2, 2.4, -PI + 0.03, 40),
            cand(9.0, -9.0, 0.0, 5),
            cand(1.1, 2.1, PI - 0.02, 12),
        ];
        let (pose, used, inliers) = fuse_cv(&c, 10).unwrap();
        assert_eq!((used, inliers), (3, 102));
        assert!((pose.x - 1.1).abs() < 1e-12 && (pose.y - 2.1).abs() < 1e-12);
        // Across the wrap: the middle of the three yaws (pi - 0.02, pi - 0.01, pi + 0.03).
        assert!(floor_pose::angle_distance(pose.yaw, PI - 0.01) < 1e-12);
        let (two, _, _) = fuse_cv(&c[..2], 10).unwrap();
        assert!((two.x - 1.1).abs() < 1e-12 && (two.y - 2.2).abs() < 1e-12);
        assert!(fuse_cv(&c[2..3], 10).is_none());
        assert!(fuse_cv(&[], 10).is_none());
    }

    #[test]
    fn candidate_follows_the_pixel_and_yaw_convention() {
        let camera = Camera::ideal(5, 3, 0.5);
        // The query's centre (2, 1) lands on neighbour pixel (4, 1), rotated by +90 degrees
        // in the pixel frame.
        let (s, c) = (PI / 2.0).sin_cos();
        let [cu, cv] = camera.centre();
        let fit = cv::CvFit {
            matrix: [
                [c, -s, 4.0 - (c * cu - s * cv)],
                [s, c, 1.0 - (s * cu + c * cv)],
                [0.0, 0.0, 1.0],
            ],
            inliers: 20,
        };
        let neighbour = Pose2::new(10.0, 20.0, 0.3);
        let got = cv_candidate(&fit, &camera, &neighbour).unwrap();
        let want = camera.pixel_to_world(&neighbour, [4.0, 1.0]).unwrap();
        assert!((got.position[0] - want[0]).abs() < 1e-12);
        assert!((got.position[1] - want[1]).abs() < 1e-12);
        assert!(floor_pose::angle_distance(got.yaw, 0.3 - PI / 2.0) < 1e-12);
        assert_eq!(got.inliers, 20);
    }
}
