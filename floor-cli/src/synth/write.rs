//! Writing the sets: each rendered with its motion blur and a progress bar into a hidden
//! folder, then every set put in place at once.

use std::path::PathBuf;
use std::time::Instant;

use floor_io::Pose2;
use floor_io::synth::{CameraSim, Floor, Motion};
use indicatif::{ProgressBar, ProgressStyle};

use super::SynthArgs;
use crate::CliError;

/// The progress bar of rendering `n` frames of `what` (hidden with `--quiet`).
fn progress(quiet: bool, n: usize, what: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(n as u64);
    let style = ProgressStyle::with_template("{msg:>6} [{bar:40}] {pos}/{len} {per_sec} eta {eta}")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    bar.set_style(style);
    bar.set_message(what.to_owned());
    bar
}

/// `frames` with the motion blur of an `exposure` of seconds along their path.
fn with_motion(frames: &[(f64, Pose2)], exposure: f64) -> Vec<(f64, Pose2, Option<Motion>)> {
    let motion = floor_io::synth::path_motion(frames, exposure);
    frames
        .iter()
        .zip(motion)
        .map(|(&(t, p), m)| (t, p, m))
        .collect()
}

/// A rendered set, complete in its hidden folder, with what to write beside it and say.
pub(super) struct Rendered {
    pub(super) set: floor_io::dataset::FinishedDataset,
    /// A file beside the set (the survey's truth), written right after the set is in place.
    pub(super) beside: Option<(PathBuf, Vec<(f64, Pose2)>)>,
    pub(super) summary: String,
}

/// Puts every rendered set in place, one after the other, with Ctrl-C held off until the
/// last is in (so an interrupted `floor synth` leaves the earlier sets or all the new ones),
/// then prints their summaries.
pub(super) fn commit_all(outputs: Vec<Rendered>) -> Result<(), CliError> {
    let _all_or_none = crate::interrupt::cooperate();
    let mut summaries = Vec::new();
    for out in outputs {
        out.set.commit()?;
        if let Some((path, poses)) = &out.beside {
            floor_io::tum::write_tum(path, poses)?;
        }
        summaries.push(out.summary);
    }
    for line in summaries {
        outln!("{line}");
    }
    Ok(())
}

/// Renders `frames` with their motion blur and `sim`'s capture effects as the dataset folder
/// `dir` (with or without `groundtruth.tum`), with a progress bar, left in its hidden folder
/// until committed; returns it, the seconds it took and every frame's ground-truth camera
/// pose.
pub(super) fn render_set(
    args: &SynthArgs,
    (sim, floor): (&CameraSim, &dyn Floor),
    dir: &std::path::Path,
    frames: &[(f64, Pose2)],
    (exposure, seed): (f64, u64),
    with_truth: bool,
) -> Result<(floor_io::dataset::FinishedDataset, f64, Vec<Pose2>), CliError> {
    let t0 = Instant::now();
    let what = dir.file_name().and_then(|n| n.to_str()).unwrap_or("frames");
    let bar = progress(args.quiet, frames.len(), what);
    let moving = with_motion(frames, exposure);
    let (set, truths) = floor_io::synth::render_captured_frames_uncommitted(
        dir,
        sim,
        floor,
        &moving,
        Pose2::IDENTITY,
        seed,
        with_truth,
        &|| bar.inc(1),
    )?;
    bar.finish_and_clear();
    if args.hide_lens {
        let meta_path = set.path().join(floor_io::dataset::META_FILE);
        let mut meta = floor_io::dataset::read_meta(&meta_path)?;
        meta.camera.optics = None;
        floor_io::write_bytes_atomic(
            &meta_path,
            floor_io::dataset::meta_to_string(&meta).as_bytes(),
        )?;
    }
    Ok((set, t0.elapsed().as_secs_f64(), truths))
}
