//! `floor locate`: localize every frame of a dataset against a map; writes `estimate.tum`
//! and `frames.csv` (DESIGN.md).

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::Args;
use floor_io::{Dataset, Pose2};

use crate::CliError;
use crate::common::{FrameResult, LocateArgs, Model, localize_dataset, median, read_map};

/// Arguments of `floor locate`.
#[derive(Debug, Args)]
pub struct LocateCmd {
    /// The map file.
    #[arg(long)]
    pub map: PathBuf,
    /// The frames: a dataset folder (ground truth optional).
    #[arg(long)]
    pub dataset: PathBuf,
    /// Output folder for `estimate.tum` and `frames.csv`.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the fixes as a rosbag2 (MCAP) folder: `/floor/pose`, CDR-encoded
    /// `geometry_msgs/PoseWithCovarianceStamped` in `map`, stamped with the frame timestamps.
    #[arg(long)]
    pub mcap: Option<PathBuf>,
    /// Localizer options.
    #[command(flatten)]
    pub locate: LocateArgs,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Localizes `dataset` against the map file at `map_path` with the options in `args`.
///
/// # Errors
/// As [`localize_dataset`].
pub fn localize(
    map_path: &Path,
    dataset: &Dataset,
    args: &LocateArgs,
    progress: bool,
) -> Result<(Vec<u8>, Vec<FrameResult>), CliError> {
    let map = read_map(map_path)?;
    let model = Model::load(args.model.as_deref())?;
    let results = localize_dataset(&map, &model, dataset, args, progress)
        .map_err(|e| format!("{}: {e}", map_path.display()))?;
    Ok((map, results))
}

/// The columns of `frames.csv`: DESIGN.md's up to the variances of the `base_link` pose
/// (`reason` is the failure in words, empty for `ok`), then the transform the pose stage fitted
/// and how the answer was found (`global`, `tracked`, `relocalized`, `lost`).
pub const FRAMES_HEADER: &str = "timestamp,image,status,x,y,yaw,inliers,neighbours,latency_ms,\
                                 reason,var_x,var_y,var_yaw,estimator,mode";

/// One row of `frames.csv` (no line end).
pub fn frame_row(r: &FrameResult) -> String {
    let quote = |s: &str| {
        if s.contains([',', '"', '\n']) {
            format!("\"{}\"", s.replace('"', "\"\"").replace('\n', " "))
        } else {
            s.to_owned()
        }
    };
    let image = quote(&r.image);
    let latency = 1e3 * r.total_s();
    let mode = r.mode.as_str();
    let (inliers, ids) = r.fix.as_ref().map_or((0, String::new()), |f| {
        let ids: Vec<String> = f.neighbours.iter().map(u32::to_string).collect();
        (f.inliers, ids.join(" "))
    });
    match (&r.fix, r.ok()) {
        (Some(f), true) => {
            let c = &f.covariance;
            format!(
                "{},{image},ok,{},{},{},{inliers},{ids},{latency:.3},,{:e},{:e},{:e},{},{mode}",
                r.timestamp,
                f.pose.x,
                f.pose.y,
                f.pose.yaw,
                c[0][0],
                c[1][1],
                c[2][2],
                f.model.name()
            )
        }
        _ => {
            let reason = r
                .failure
                .as_ref()
                .map_or_else(|| "failed".to_owned(), ToString::to_string);
            format!(
                "{},{image},failed,,,,{inliers},{ids},{latency:.3},{},,,,,{mode}",
                r.timestamp,
                quote(&reason)
            )
        }
    }
}

/// Writes `RUN/estimate.tum` (successful fixes, `base_link`) and `RUN/frames.csv` (every
/// frame), atomically.
///
/// # Errors
/// The folder or a file cannot be written.
pub fn write_run(dir: &Path, results: &[FrameResult]) -> Result<(), CliError> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let poses: Vec<(f64, Pose2)> = results
        .iter()
        .filter(|r| r.ok())
        .filter_map(|r| r.fix.as_ref().map(|f| (r.timestamp, f.pose)))
        .collect();
    floor_io::tum::write_tum(&dir.join("estimate.tum"), &poses)?;
    floor_io::write_atomic(&dir.join("frames.csv"), |w: &mut dyn Write| {
        writeln!(w, "{FRAMES_HEADER}")?;
        for r in results {
            writeln!(w, "{}", frame_row(r))?;
        }
        Ok(())
    })?;
    Ok(())
}

/// Writes the placed frames' fixes as a rosbag2 (MCAP) folder at `path`, in one go: the
/// folder appears complete or not at all (floor-ros2's `BagWriter`).
///
/// # Errors
/// The bag cannot be written, or `path` exists.
pub fn write_bag(path: &Path, results: &[FrameResult]) -> Result<(), CliError> {
    let err = |e: floor_ros2::BagError| format!("--mcap {}: {e}", path.display());
    let mut bag = floor_ros2::BagWriter::create(path).map_err(err)?;
    for r in results {
        if let Some(f) = r.fix.as_ref().filter(|f| f.status.is_ok()) {
            let stamp_ns = (r.timestamp * 1e9).round() as i64;
            bag.write_pose(stamp_ns, &f.pose, &f.covariance)
                .map_err(err)?;
        }
    }
    bag.finish().map_err(err)?;
    Ok(())
}

/// Runs `floor locate`.
///
/// # Errors
/// As [`localize`] and [`write_run`].
pub fn run(args: &LocateCmd) -> Result<(), CliError> {
    if let Some(path) = args.mcap.as_ref().filter(|p| p.exists()) {
        return Err(format!(
            "--mcap {}: already exists; choose a new folder",
            path.display()
        )
        .into());
    }
    let dataset = Dataset::open(&args.dataset)?;
    let (_, results) = localize(&args.map, &dataset, &args.locate, !args.quiet)?;
    write_run(&args.out, &results)?;
    if let Some(path) = &args.mcap {
        write_bag(path, &results)?;
    }
    let ok = results.iter().filter(|r| r.ok()).count();
    let mut latency: Vec<f64> = results.iter().map(|r| 1e3 * r.locate_s).collect();
    eprintln!(
        "{}: {ok} of {} frames localized, graph -> pose median {:.3} ms",
        args.out.display(),
        results.len(),
        median(&mut latency)
    );
    Ok(())
}
