//! `floor bench`: per-stage speed of the inference path on one core, ours and the paper's
//! baseline on the same map in the same run (medians and 95th percentiles).

use std::path::PathBuf;

use clap::Args;
use floor_io::Dataset;

use crate::eval::report;
use crate::frontend::FeatureArgs;
use crate::localizing::LocateArgs;
use crate::locate::localize_as;
use crate::{CliError, Outcome};

/// Arguments of `floor bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// The map file (e.g. from `floor map`, or the `floor.fmap` a `floor demo --out DIR`
    /// leaves behind).
    #[arg(long)]
    pub map: PathBuf,
    /// Map for the fast-SIFT rows, built with `floor map --fast` (default: `--map`). Maps
    /// are matched by frames described in the same SIFT mode: fast queries against a map of
    /// upsampled features find few common keypoints and fail often.
    #[arg(long)]
    pub fast_map: Option<PathBuf>,
    /// Query dataset folder.
    #[arg(long)]
    pub dataset: PathBuf,
    /// Weights file the map was built with (default: the built-in model).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Neighbours (1 to floor-localize's `MAX_NEIGHBOURS`).
    #[arg(long, default_value_t = 3, value_parser = crate::localizing::parse_k)]
    pub k: usize,
    /// Skip the baseline (it is slow on large maps).
    #[arg(long)]
    pub no_baseline: bool,
}

/// Runs `floor bench`: both SIFT modes, ours, and the baseline.
///
/// # Errors
/// As `floor eval`.
pub fn run(args: &BenchArgs) -> Result<Outcome, CliError> {
    let dataset = Dataset::open(&args.dataset)?;
    let mut rows = Vec::new();
    let mut outcome = Outcome::Done;
    for (fast, baseline) in [(true, false), (false, false), (true, true)] {
        if baseline && args.no_baseline {
            continue;
        }
        let locate = LocateArgs {
            model: args.model.clone(),
            k: args.k,
            baseline,
            ..LocateArgs::defaults(FeatureArgs { fast })
        };
        let (map_flag, map_path) = match (&args.fast_map, fast) {
            (Some(m), true) => ("--fast-map", m),
            _ => ("--map", &args.map),
        };
        let (map, results) =
            localize_as(map_flag, map_path, &dataset, &locate, true, &mut |_| Ok(()))?;
        crate::interrupt::check()?;
        if Outcome::of(&results) != Outcome::Done {
            outcome = Outcome::of(&results);
        }
        let rep = report(&map, &dataset, args.k, &results)?;
        let name = match (fast, baseline) {
            (_, true) => "baseline (paper), SIFT fast",
            (true, _) => "ours, SIFT fast",
            (false, _) => "ours, SIFT upsampled",
        };
        rows.push((name, map_path.display().to_string(), rep));
    }
    let first = rows.first().map(|r| &r.2).ok_or("nothing measured")?;
    outln!(
        "{} frames ({}x{} px), {} map images, k = {}, one core\n",
        first.frames,
        dataset.meta().camera.width,
        dataset.meta().camera.height,
        first.map_images,
        args.k
    );
    outln!(
        "| run | map | failed | median position (mm) | features | graph | embedding | graph -> pose | image -> pose |"
    );
    outln!("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |");
    for (name, map, r) in &rows {
        let cell = |l: crate::eval::Latency| format!("{:.3} / {:.3}", l.median_ms, l.p95_ms);
        outln!(
            "| {name} | {map} | {:.1} % | {:.4} | {} | {} | {} | {} | {} |",
            100.0 * r.failure_rate,
            r.median_position_mm,
            cell(r.features),
            cell(r.graph),
            cell(r.embedding),
            cell(r.graph_to_pose),
            cell(r.total)
        );
    }
    outln!("\nlatencies: median / p95, ms");
    if let Some((name, _, r)) = rows.iter().find(|r| r.2.failure_rate > 0.05) {
        eprintln!(
            "warning: {name} failed {:.1} % of the frames: its latencies are not those of \
             working fixes (a map built in another SIFT mode? see --fast-map)",
            100.0 * r.failure_rate
        );
    }
    if let (Some((_, _, ours)), Some((_, _, base))) = (
        rows.first(),
        rows.iter().find(|r| r.0.starts_with("baseline")),
    ) {
        outln!(
            "baseline / ours, graph -> pose: {:.0}x",
            base.graph_to_pose.median_ms / ours.graph_to_pose.median_ms
        );
    }
    let unreadable = rows.first().map_or(0, |r| r.2.unreadable);
    if unreadable > 0 {
        eprintln!(
            "warning: {unreadable} frames could not be read: they count as failed and are left \
             out of the timings (`floor locate` lists each file and why in frames.csv)"
        );
    }
    Ok(outcome)
}
