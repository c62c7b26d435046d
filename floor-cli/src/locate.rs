//! `floor locate`: localize every frame of a dataset against a map; writes `estimate.tum`
//! and `frames.csv` (DESIGN.md).

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::Args;
use floor_io::{Dataset, Pose2};

use crate::CliError;
use crate::common::{
    FrameResult, LocateArgs, Model, localize_dataset, map_nodes, median, read_map, with_nodes,
};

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
    let nodes = match args.nodes {
        Some(n) => n,
        None => map_nodes(&map).map_err(|e| format!("{}: {e}", map_path.display()))?,
    };
    let results = with_nodes!(
        nodes,
        localize_dataset(&map, &model, dataset, args, progress)
    )
    .map_err(|e| format!("{}: {e}", map_path.display()))?;
    Ok((map, results))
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
        writeln!(
            w,
            "timestamp,image,status,x,y,yaw,inliers,neighbours,latency_ms,estimator"
        )?;
        for r in results {
            let image = if r.image.contains([',', '"']) {
                format!("\"{}\"", r.image.replace('"', "\"\""))
            } else {
                r.image.clone()
            };
            let latency = 1e3 * r.total_s();
            match (&r.fix, r.ok()) {
                (Some(f), true) => {
                    let ids: Vec<String> = f.neighbours.iter().map(u32::to_string).collect();
                    writeln!(
                        w,
                        "{},{image},ok,{},{},{},{},{},{latency:.3},{}",
                        r.timestamp,
                        f.pose.x,
                        f.pose.y,
                        f.pose.yaw,
                        f.inliers,
                        ids.join(" "),
                        f.model.name()
                    )?;
                }
                (fix, _) => {
                    let (inliers, ids) = fix.as_ref().map_or((0, String::new()), |f| {
                        let ids: Vec<String> = f.neighbours.iter().map(u32::to_string).collect();
                        (f.inliers, ids.join(" "))
                    });
                    writeln!(
                        w,
                        "{},{image},failed,,,,{inliers},{ids},{latency:.3},",
                        r.timestamp
                    )?;
                }
            }
        }
        Ok(())
    })?;
    Ok(())
}

/// Runs `floor locate`.
///
/// # Errors
/// As [`localize`] and [`write_run`].
pub fn run(args: &LocateCmd) -> Result<(), CliError> {
    let dataset = Dataset::open(&args.dataset)?;
    let (_, results) = localize(&args.map, &dataset, &args.locate, !args.quiet)?;
    write_run(&args.out, &results)?;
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
