//! The map set: a zig-zag over the area at the mapping density, or instead a survey drive
//! (a lawn-mower drive, its truth kept beside it).

use floor_io::Pose2;
use floor_io::synth::path::{self, Area};
use floor_io::synth::{CameraSim, Floor};

use super::size::check_size;
use super::write::{Rendered, render_set};
use super::{SURVEY_TRUTH, SynthArgs};
use crate::CliError;

/// Renders the survey drive over `area` into `survey/`, its truth kept for
/// [`SURVEY_TRUTH`] beside it and its wheel odometry with `--odometry`.
pub(super) fn render_survey(
    args: &SynthArgs,
    sim: &CameraSim,
    floor: &dyn Floor,
    area: &Area,
) -> Result<Rendered, CliError> {
    if !(args.speed.is_finite() && args.speed > 0.0) {
        return Err("--speed must be a positive number of m/s".into());
    }
    let drive = floor_io::synth::SurveyDrive {
        lane: args.lane,
        step: args.step,
        wobble: args.wobble_deg.to_radians(),
        ..floor_io::synth::SurveyDrive::default()
    };
    let frames: Vec<(f64, Pose2)> = path::survey(area, &drive)?
        .into_iter()
        .map(|(travelled, p)| (travelled / args.speed, p))
        .collect();
    check_size(args, sim.camera, frames.len())?;
    let dir = args.out.join("survey");
    let (set, secs, truths) = render_set(
        args,
        (sim, floor),
        &dir,
        &frames,
        (args.exposure, args.seed),
        false,
    )?;
    let truth = args.out.join(SURVEY_TRUTH);
    let truth_frames: Vec<(f64, Pose2)> = frames
        .iter()
        .zip(&truths)
        .map(|(&(t, _), &p)| (t, p))
        .collect();
    if args.odometry {
        let mut rng = rand_pcg::Pcg64::new(u128::from(args.seed) << 1 | 1, 0x0d0_4e7e_12ab);
        let odometry = path::wheel_odometry(
            &frames,
            &floor_io::synth::OdometryNoise::default(),
            &mut rng,
        );
        floor_io::tum::write_tum(&set.path().join(floor_survey::ODOMETRY_FILE), &odometry)?;
    }
    let summary = format!(
        "survey: {} frames (lanes {:.1} mm apart, a frame every {:.1} mm, {:.2} m/s, capture {}) in {:.1} s, {:.1} MiB -> {} (truth in {})",
        frames.len(),
        args.lane * 1e3,
        args.step * 1e3,
        args.speed,
        sim.capture,
        secs,
        crate::disk_usage(set.path())? as f64 / (1 << 20) as f64,
        dir.display(),
        truth.display()
    );
    Ok(Rendered {
        set,
        beside: Some((truth, truth_frames)),
        summary,
    })
}

/// Renders the map set, a zig-zag over `area` at `spacing`, into `map/`.
pub(super) fn render_map(
    args: &SynthArgs,
    sim: &CameraSim,
    floor: &dyn Floor,
    area: &Area,
    spacing: f64,
) -> Result<Rendered, CliError> {
    let camera = sim.camera;
    check_size(args, camera, path::zigzag_len(area, spacing)?)?;
    let map_poses = path::zigzag(area, spacing)?;
    let map_frames: Vec<(f64, Pose2)> = map_poses
        .iter()
        .enumerate()
        .map(|(i, p)| (i as f64 / args.rate, *p))
        .collect();
    // The grid spacing actually used: the area split into whole cells.
    let cells = (
        (args.area.0 / spacing).round().max(1.0),
        (args.area.1 / spacing).round().max(1.0),
    );
    let used_spacing = [args.area.0 / cells.0, args.area.1 / cells.1];
    let map_dir = args.out.join("map");
    let (set, map_secs, _) = render_set(
        args,
        (sim, floor),
        &map_dir,
        &map_frames,
        (args.exposure, args.seed),
        true,
    )?;
    let map_bytes = crate::disk_usage(set.path())?;
    let summary = format!(
        "map:   {} frames ({} x {} px, {:.3} mm/px, spacing {:.2} x {:.2} mm, capture {}) in {map_secs:.1} s, {:.1} MiB -> {}",
        map_frames.len(),
        camera.width,
        camera.height,
        camera.metres_per_pixel * 1e3,
        used_spacing[0] * 1e3,
        used_spacing[1] * 1e3,
        sim.capture,
        map_bytes as f64 / (1 << 20) as f64,
        map_dir.display()
    );
    Ok(Rendered {
        set,
        beside: None,
        summary,
    })
}
