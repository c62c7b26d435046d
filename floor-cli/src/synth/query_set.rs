//! The query set: its poses (random, a smooth trajectory or the paper's zig-zag test
//! drive) rendered from the query floor.

use floor_io::Pose2;
use floor_io::synth::path::{self, Area};
use floor_io::synth::{CameraSim, Floor};

use super::size::check_size;
use super::write::{Rendered, render_set};
use super::{QueryPath, SynthArgs};
use crate::CliError;

/// Lanes of each half of the paper's test drive (`--query-path zigzag`).
const PAPER_TEST_LANES: usize = 5;

/// Renders the query set, `--queries` frames along `--query-path`, into `query/`.
pub(super) fn render_queries(
    args: &SynthArgs,
    sim: &CameraSim,
    floor: &dyn Floor,
    area: &Area,
) -> Result<Rendered, CliError> {
    check_size(args, sim.camera, args.queries)?;
    {
        let mut rng = rand_pcg::Pcg64::new(u128::from(args.seed) << 1 | 1, 0x5851_f42d_4c95_7f2d);
        let query_frames: Vec<(f64, Pose2)> = match args.query_path {
            QueryPath::Random => path::random_poses(area, args.queries, &mut rng)?
                .into_iter()
                .enumerate()
                .map(|(i, p)| (i as f64 / args.rate, p))
                .collect(),
            QueryPath::Trajectory => {
                let duration = (args.queries - 1) as f64 / args.rate;
                let mut t = path::smooth_trajectory(
                    area,
                    duration.max(1e-9),
                    args.rate,
                    args.speed,
                    &mut rng,
                )?;
                t.truncate(args.queries);
                t
            }
            QueryPath::Zigzag => path::paper_test_drive(area, PAPER_TEST_LANES, args.queries)?
                .into_iter()
                .enumerate()
                .map(|(i, p)| (i as f64 / args.rate, p))
                .collect(),
        };
        let query_dir = args.out.join("query");
        let query_seed = args.seed ^ 0x9e37_79b9_7f4a_7c15;
        let exposure = if args.query_path == QueryPath::Trajectory {
            args.exposure
        } else {
            0.0
        };
        let (set, secs, _) = render_set(
            args,
            (sim, floor),
            &query_dir,
            &query_frames,
            (exposure, query_seed),
            true,
        )?;
        let summary = format!(
            "query: {} frames (capture {}) in {:.1} s, {:.1} MiB -> {}",
            query_frames.len(),
            sim.capture,
            secs,
            crate::disk_usage(set.path())? as f64 / (1 << 20) as f64,
            query_dir.display()
        );
        Ok(Rendered {
            set,
            beside: None,
            summary,
        })
    }
}
