//! `floor eval`: localize a query set with ground truth and report the figures of
//! docs/ARCHITECTURE.md, "How the project measures": unaligned position and rotation errors,
//! failure and success rates, retrieval recall@k and per-stage latency; optionally as JSON and
//! SVG plots ([`crate::plots`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::Args;
use floor_db::Map;
use floor_io::{Camera, Dataset, Pose2};
use serde::Serialize;

use crate::index::{IndexRecall, index_recall};
use crate::localizing::{FrameResult, LocateArgs};
use crate::locate::{RUN_FILES, check_sift_mode, localize, write_run};
use crate::outputs::{self, Input, Output};
use crate::stats::{median, quantile};
use crate::{CliError, Outcome};

/// Arguments of `floor eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// The map file.
    #[arg(long)]
    pub map: PathBuf,
    /// Query dataset folder with ground truth.
    #[arg(long)]
    pub dataset: PathBuf,
    /// Localizer options.
    #[command(flatten)]
    pub locate: LocateArgs,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also write `estimate.tum` and `frames.csv` here.
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// Write `trajectory.svg` (truth coloured by error) and `errors.svg` (histogram) here.
    #[arg(long)]
    pub plots: Option<PathBuf>,
    /// Also compare the map's quantized embedding search with exact `f32` search (map
    /// embeddings rebuilt from the map's keypoints): recall@1/3/5/15 of both.
    #[arg(long)]
    pub index_recall: bool,
    /// The map's own poses (TUM, as `floor map --poses-out` writes them): with
    /// `--align-truth`, the map frame is rigidly aligned to the truth's before scoring (a map
    /// built from a survey has its own frame).
    #[arg(long, requires = "align_truth")]
    pub align_poses: Option<PathBuf>,
    /// The truth of the map's poses (TUM, in the query set's frame), e.g. `survey-truth.tum`.
    #[arg(long, requires = "align_poses")]
    pub align_truth: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The rigid motion from a map's frame to its truth's, from the poses of both joined on
/// timestamps, and the map poses' errors after it.
///
/// # Errors
/// A file cannot be read, or fewer than two poses are shared.
pub fn map_alignment(
    poses: &Path,
    truth: &Path,
) -> Result<(Pose2, floor_survey::align::PoseErrors), CliError> {
    let estimate = floor_survey::read_poses(poses)?;
    let mut truth_poses = floor_survey::read_poses(truth)?;
    truth_poses.sort_by(|a, b| a.0.total_cmp(&b.0));
    let pairs: Vec<(Pose2, Pose2)> = estimate
        .iter()
        .filter_map(|&(t, e)| {
            let k = truth_poses.partition_point(|p| p.0 < t - 1e-6);
            truth_poses
                .get(k)
                .filter(|p| (p.0 - t).abs() <= 1e-6)
                .map(|p| (e, p.1))
        })
        .collect();
    let alignment = floor_survey::align::rigid_alignment(&pairs).ok_or_else(|| {
        format!(
            "{} and {} share {} timestamp{}; an alignment needs at least 2 distinct poses at \
             the same timestamps (within 1e-6 s): are they of the same drive?",
            poses.display(),
            truth.display(),
            pairs.len(),
            if pairs.len() == 1 { "" } else { "s" }
        )
    })?;
    Ok((
        alignment,
        floor_survey::align::pose_errors(&pairs, &alignment),
    ))
}

/// Brings each result's truth into the map frame, given the motion from the map frame to the
/// truth's: the errors scored afterwards are those after the alignment.
pub fn align_results(results: &mut [FrameResult], map_to_truth: &Pose2) {
    let back = map_to_truth.inverse();
    for r in results {
        r.truth = r.truth.map(|p| back.compose(&p));
    }
}

/// Median and 95th percentile, milliseconds.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Latency {
    /// Median.
    pub median_ms: f64,
    /// 95th percentile.
    pub p95_ms: f64,
}

impl Latency {
    fn of(mut seconds: Vec<f64>) -> Self {
        for s in &mut seconds {
            *s *= 1e3;
        }
        Self {
            median_ms: median(&mut seconds),
            p95_ms: quantile(&mut seconds, 0.95),
        }
    }
}

/// The figures of one evaluation.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Report {
    /// Query frames.
    pub frames: usize,
    /// Map images.
    pub map_images: usize,
    /// Neighbours retrieved.
    pub k: usize,
    /// Median position error of successful fixes, mm.
    pub median_position_mm: f64,
    /// 95th percentile of the position error, mm.
    pub p95_position_mm: f64,
    /// Median rotation error, degrees.
    pub median_rotation_deg: f64,
    /// Fraction of frames without a usable fix (unreadable frames included).
    pub failure_rate: f64,
    /// Frames that could not be read (`bad input`); the latencies leave them out.
    pub unreadable: usize,
    /// Fraction of frames with a fix within 5 mm.
    pub success_rate: f64,
    /// `(j, recall@j)` for j = 1, 3, ... up to k: at least one of the first j neighbours
    /// covers half of the query's footprint.
    pub recall: Vec<(usize, f64)>,
    /// SIFT.
    pub features: Latency,
    /// Graph building.
    pub graph: Latency,
    /// The embedding alone (0 for the baseline).
    pub embedding: Latency,
    /// Graph -> pose: embedding, search, matching, fits, fusion.
    pub graph_to_pose: Latency,
    /// Image -> pose.
    pub total: Latency,
}

/// Errors of successful fixes against ground truth: `(position mm, rotation deg)` per frame,
/// `None` for failed frames or frames without truth.
pub fn errors(results: &[FrameResult]) -> Vec<Option<(f64, f64)>> {
    results
        .iter()
        .map(|r| {
            let (f, t) = (r.fix.as_ref()?, r.truth?);
            if !r.ok() {
                return None;
            }
            let (dx, dy) = (f.pose.x - t.x, f.pose.y - t.y);
            Some((
                1e3 * (dx * dx + dy * dy).sqrt(),
                floor_pose::angle_distance(f.pose.yaw, t.yaw).to_degrees(),
            ))
        })
        .collect()
}

/// Computes the report.
///
/// # Errors
/// The map is refused or a frame has no ground truth.
pub fn report(
    map_bytes: &[u8],
    dataset: &Dataset,
    k: usize,
    results: &[FrameResult],
) -> Result<Report, CliError> {
    let map = Map::parse(map_bytes)?;
    let camera = dataset.meta().camera;
    let errs = errors(results);
    let n = results.len();
    let mut pos: Vec<f64> = errs.iter().flatten().map(|e| e.0).collect();
    let mut rot: Vec<f64> = errs.iter().flatten().map(|e| e.1).collect();
    let under_5mm = pos.iter().filter(|&&e| e < 5.0).count();
    let failed = results.iter().filter(|r| !r.ok()).count();
    let mut hits = vec![0usize; k];
    for (i, r) in results.iter().enumerate() {
        let truth = r
            .truth
            .map(|t| dataset.meta().camera_pose(&t))
            .ok_or_else(|| {
                format!(
                    "{}: frame {i} ({}) has no pose in groundtruth.tum; eval scores every frame \
                     against its truth (`floor locate` localizes frames without it)",
                    dataset.root().display(),
                    r.image
                )
            })?;
        let Some(fix) = &r.fix else { continue };
        if let Some(first) = fix
            .neighbours
            .iter()
            .position(|&id| relevant(&map, &camera, &truth, id as usize))
        {
            for h in hits.iter_mut().skip(first) {
                *h += 1;
            }
        }
    }
    let mut recall: Vec<(usize, f64)> = [1, 3, 5, 15]
        .into_iter()
        .filter(|&j| j < k)
        .chain([k])
        .map(|j| {
            (
                j,
                hits.get(j - 1).copied().unwrap_or(0) as f64 / n.max(1) as f64,
            )
        })
        .collect();
    recall.dedup_by_key(|r| r.0);
    let lat = |f: fn(&FrameResult) -> f64| {
        Latency::of(
            results
                .iter()
                .filter(|r| !r.bad_input_failure())
                .map(f)
                .collect(),
        )
    };
    Ok(Report {
        frames: n,
        map_images: map.len(),
        k,
        median_position_mm: median(&mut pos),
        p95_position_mm: quantile(&mut pos, 0.95),
        median_rotation_deg: median(&mut rot),
        failure_rate: failed as f64 / n.max(1) as f64,
        unreadable: results.iter().filter(|r| r.bad_input_failure()).count(),
        success_rate: under_5mm as f64 / n.max(1) as f64,
        recall,
        features: lat(|r| r.features_s),
        graph: lat(|r| r.graph_s),
        embedding: lat(|r| r.embed_s),
        graph_to_pose: lat(|r| r.locate_s),
        total: lat(FrameResult::total_s),
    })
}

pub(crate) fn relevant(map: &Map<'_>, camera: &Camera, query: &Pose2, id: usize) -> bool {
    map.pose(id)
        .is_some_and(|p| camera.is_relevant(query, &Pose2::new(p[0], p[1], p[2])))
}

impl Report {
    /// The header of [`Report::row`].
    pub fn header() -> String {
        "| localizer | median position (mm) | p95 (mm) | median rotation (deg) | failed | under 5 mm | recall@k | graph -> pose median / p95 (ms) | image -> pose median (ms) |\n| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |".to_owned()
    }

    /// One markdown table row.
    pub fn row(&self, name: &str) -> String {
        let recall: Vec<String> = self
            .recall
            .iter()
            .map(|(j, r)| format!("@{j} {r:.3}"))
            .collect();
        format!(
            "| {name} | {:.4} | {:.4} | {:.4} | {:.1} % | {:.1} % | {} | {:.3} / {:.3} | {:.2} |",
            self.median_position_mm,
            self.p95_position_mm,
            self.median_rotation_deg,
            100.0 * self.failure_rate,
            100.0 * self.success_rate,
            recall.join(", "),
            self.graph_to_pose.median_ms,
            self.graph_to_pose.p95_ms,
            self.total.median_ms
        )
    }

    /// Per-stage latency as a markdown table.
    pub fn stages(&self) -> String {
        let mut s = "| stage | median (ms) | p95 (ms) |\n| --- | ---: | ---: |\n".to_owned();
        for (name, l) in [
            ("features (SIFT)", self.features),
            ("graph", self.graph),
            ("embedding", self.embedding),
            (
                "graph -> pose (embedding, search, pose)",
                self.graph_to_pose,
            ),
            ("image -> pose", self.total),
        ] {
            let _ = writeln!(s, "| {name} | {:.3} | {:.3} |", l.median_ms, l.p95_ms);
        }
        s
    }
}

/// Writes `trajectory.svg` and `errors.svg` ([`crate::plots`]) into `dir`: the queries'
/// true positions coloured by error over the map's image footprints, and the errors'
/// histogram and CDF.
///
/// # Errors
/// The map is refused, or the folder or a file cannot be written.
pub fn write_plots(dir: &Path, map_bytes: &[u8], results: &[FrameResult]) -> Result<(), CliError> {
    use crate::plots;
    let map = Map::parse(map_bytes)?;
    let camera = map.camera();
    let footprint = plots::MapFootprint {
        outlines: (0..map.len())
            .filter_map(|i| map.pose(i))
            .map(|p| camera.footprint_corners(&Pose2::new(p[0], p[1], p[2])))
            .collect(),
        camera: camera.footprint(),
    };
    let errs = errors(results);
    let queries: Vec<plots::Query> = results
        .iter()
        .zip(&errs)
        .filter_map(|(r, e)| {
            let t = r.truth?;
            let fix = match (&r.fix, e) {
                (Some(f), Some((mm, _))) => Some(([f.pose.x, f.pose.y], *mm)),
                _ => None,
            };
            Some(plots::Query {
                timestamp: r.timestamp,
                truth: [t.x, t.y],
                fix,
            })
        })
        .collect();
    let position: Vec<f64> = errs.iter().flatten().map(|e| e.0).collect();
    let failed = results.iter().filter(|r| !r.ok()).count();
    let trajectory = plots::trajectory_svg(&queries, &footprint)?;
    let histogram = plots::errors_svg(&position, failed)?;
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    floor_io::write_bytes_atomic(&dir.join("trajectory.svg"), trajectory.as_bytes())?;
    floor_io::write_bytes_atomic(&dir.join("errors.svg"), histogram.as_bytes())?;
    Ok(())
}

/// Runs `floor eval`.
///
/// # Errors
/// As [`localize`], [`report`], [`write_run`] and [`write_plots`].
pub fn run(args: &EvalArgs) -> Result<Outcome, CliError> {
    let mut inputs = vec![
        Input::File("--map", &args.map),
        Input::Folder("--dataset", &args.dataset),
    ];
    for (flag, path) in [
        ("--model", &args.locate.model),
        ("--align-poses", &args.align_poses),
        ("--align-truth", &args.align_truth),
    ] {
        if let Some(p) = path {
            inputs.push(Input::File(flag, p));
        }
    }
    let mut outs = Vec::new();
    if let Some(dir) = &args.run {
        outs.push(Output::Replaced("--run", dir, RUN_FILES));
    }
    if let Some(dir) = &args.plots {
        outs.push(Output::Folder("--plots", dir));
    }
    outputs::check(&inputs, &outs)?;
    let dataset = Dataset::open(&args.dataset)?;
    if !dataset.has_groundtruth() {
        return Err(format!(
            "--dataset {}: has no groundtruth.tum; eval scores fixes against the ground truth \
             (`floor locate` localizes frames without it)",
            args.dataset.display()
        )
        .into());
    }
    let alignment = match (&args.align_poses, &args.align_truth) {
        (Some(poses), Some(truth)) => {
            let (t, errors) = map_alignment(poses, truth)?;
            eprintln!(
                "map frame aligned to the truth over {} map poses: RMS {:.4} mm, max {:.4} mm, median rotation {:.4} deg",
                errors.count,
                errors.rms_m * 1e3,
                errors.max_m * 1e3,
                errors.median_yaw_rad.to_degrees()
            );
            Some(t)
        }
        _ => None,
    };
    let (map, mut results) = localize(&args.map, &dataset, &args.locate, !args.quiet, &mut |_| {
        Ok(())
    })?;
    crate::interrupt::check()?;
    let model = args.locate.load_model()?;
    check_sift_mode(&map, &model, &dataset, &args.locate, &results)?;
    if let Some(t) = alignment {
        align_results(&mut results, &t);
    }
    let k = args.locate.k;
    let rep = report(&map, &dataset, k, &results)?;
    if let Some(dir) = &args.run {
        write_run(dir, &results)?;
    }
    if let Some(dir) = &args.plots {
        write_plots(dir, &map, &results)?;
    }
    let index = if args.index_recall {
        let model = args.locate.load_model()?;
        let nodes = match args.locate.nodes {
            Some(n) => n,
            None => crate::map_file::map_nodes(&map)?,
        };
        let nodes = crate::weights::check_nodes(nodes)?;
        Some(index_recall(
            nodes,
            &map,
            &model,
            &dataset,
            &args.locate,
            !args.quiet,
        )?)
    } else {
        None
    };
    if args.json {
        #[derive(Serialize)]
        struct Out<'a> {
            #[serde(flatten)]
            report: &'a Report,
            #[serde(skip_serializing_if = "Option::is_none")]
            index_recall: Option<&'a IndexRecall>,
        }
        let out = Out {
            report: &rep,
            index_recall: index.as_ref(),
        };
        outln!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        let name = args.locate.describe_for(&map);
        outln!(
            "{} query frames against {} map images, k = {k}\n\n{}\n{}\n\n{}",
            rep.frames,
            rep.map_images,
            Report::header(),
            rep.row(&name),
            rep.stages()
        );
        if let Some(index) = &index {
            outln!("\n{}", index.table());
        }
    }
    if rep.unreadable > 0 {
        eprintln!(
            "warning: {} of {} frames could not be read: they count as failed (`--run RUN` \
             lists each file and why in frames.csv)",
            rep.unreadable, rep.frames
        );
    }
    Ok(Outcome::of(&results))
}
