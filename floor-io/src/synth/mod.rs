//! Synthetic floors, the camera simulator, camera paths, and writing rendered datasets.
//!
//! - [`ProceduralFloor`]: epoxy, concrete, asphalt-like textures, made tile by tile.
//! - [`PhotoFloor`]: the user's own photo or mosaic as a floor.
//! - [`CameraSim`]: renders a frame for any pose with area sampling and optional effects.
//! - [`Capture`]: per-frame random capture effects (tilt, height, blur, light, JPEG, debris)
//!   with exact ground truth; [`AlteredFloor`]: a floor changed between mapping and query.
//! - [`path`]: zig-zag mapping runs, random query poses, smooth trajectories.
//! - [`render_dataset`]: renders many frames on all cores into a dataset folder;
//!   [`render_survey`] the same without the ground truth, as a survey drive gives it.

mod altered;
mod board;
mod camera;
mod capture;
mod noise;
pub mod path;
mod photo;
mod texture;

use std::path::Path;

use rand_core::SeedableRng;
use rayon::prelude::*;

pub use altered::{AlteredFloor, AlteredShare, Change};
pub use board::{Chessboard, calibration_views};
pub use camera::{CameraSim, Effects, Motion};
pub use capture::{Capture, DEFAULT_FOCAL_WIDTHS, FrameCapture, captured_truth, default_optics};
pub use path::{Area, OdometryNoise, PAPER_DENSITY, SurveyDrive};
pub use photo::PhotoFloor;
pub use texture::{DEFAULT_CACHE_BYTES, ProceduralFloor, TILE, TextureKind};

use crate::dataset::FinishedDataset;
use crate::{DataError, Dataset, DatasetMeta, DatasetWriter, Pose2};

/// A floor as a raster of square texels.
///
/// Texel `(ix, iy)` covers `[ix t, (ix + 1) t) x [iy t, (iy + 1) t)` metres (`t` =
/// [`texel_size`](Floor::texel_size)) and its value, in `[0, 1]`, is the brightness at its
/// centre; between centres the floor is the bilinear interpolation of the texels.
pub trait Floor: Send + Sync {
    /// Texel side, metres.
    fn texel_size(&self) -> f64;

    /// The region covered, `[x0, y0, x1, y1]` metres, or `None` for an unbounded floor.
    fn bounds(&self) -> Option<[f64; 4]>;

    /// Fills `out` (row-major, `w` texels per row, row `k` is texel row `iy0 + k`, so rows
    /// go up in world `y`) with the texels `[ix0, ix0 + w) x [iy0, iy0 + h)`.
    ///
    /// # Errors
    /// [`DataError::FloorTooSmall`] if the window leaves a bounded floor;
    /// [`DataError::InvalidArgument`] if `out` is shorter than `w * h`.
    fn read_texels(
        &self,
        ix0: i64,
        iy0: i64,
        w: usize,
        h: usize,
        out: &mut [f32],
    ) -> Result<(), DataError>;
}

/// A floor with a featureless strip across it (tape, a drain cover): every texel whose centre
/// has `x` in `[x0, x1)` reads `value`.
#[derive(Clone, Copy, Debug)]
pub struct FeaturelessStrip<F> {
    /// The floor underneath.
    pub floor: F,
    /// Lower edge of the strip, metres.
    pub x0: f64,
    /// Upper edge of the strip, metres.
    pub x1: f64,
    /// Brightness of the strip, `[0, 1]`.
    pub value: f32,
}

impl<F: Floor> Floor for FeaturelessStrip<F> {
    fn texel_size(&self) -> f64 {
        self.floor.texel_size()
    }

    fn bounds(&self) -> Option<[f64; 4]> {
        self.floor.bounds()
    }

    fn read_texels(
        &self,
        ix0: i64,
        iy0: i64,
        w: usize,
        h: usize,
        out: &mut [f32],
    ) -> Result<(), DataError> {
        self.floor.read_texels(ix0, iy0, w, h, out)?;
        let t = self.texel_size();
        for row in out.chunks_mut(w.max(1)).take(h) {
            for (c, v) in row.iter_mut().enumerate() {
                let x = (ix0 as f64 + c as f64 + 0.5) * t;
                if x >= self.x0 && x < self.x1 {
                    *v = self.value;
                }
            }
        }
        Ok(())
    }
}

impl<F: Floor + ?Sized> Floor for &F {
    fn texel_size(&self) -> f64 {
        (**self).texel_size()
    }

    fn bounds(&self) -> Option<[f64; 4]> {
        (**self).bounds()
    }

    fn read_texels(
        &self,
        ix0: i64,
        iy0: i64,
        w: usize,
        h: usize,
        out: &mut [f32],
    ) -> Result<(), DataError> {
        (**self).read_texels(ix0, iy0, w, h, out)
    }
}

impl<F: Floor + ?Sized> Floor for Box<F> {
    fn texel_size(&self) -> f64 {
        (**self).texel_size()
    }

    fn bounds(&self) -> Option<[f64; 4]> {
        (**self).bounds()
    }

    fn read_texels(
        &self,
        ix0: i64,
        iy0: i64,
        w: usize,
        h: usize,
        out: &mut [f32],
    ) -> Result<(), DataError> {
        (**self).read_texels(ix0, iy0, w, h, out)
    }
}

/// The seed of frame `index`'s noise generator, from the run's seed.
pub fn frame_seed(seed: u64, index: usize) -> u64 {
    noise::mix64(noise::mix64(seed) ^ index as u64)
}

/// Renders `frames` (`(timestamp, camera pose)`) with `sim` on every core (rayon) and writes
/// them as a dataset folder at `dir` with ground truth. Frame `i`'s noise comes from a PCG64
/// seeded with [`frame_seed`]`(seed, i)`, so the output does not depend on thread timing.
/// `progress` is called once per frame written, from any thread.
///
/// # Errors
/// The first rendering or writing error; [`DataError::DuplicateTimestamp`] for repeated times.
pub fn render_dataset(
    dir: &Path,
    sim: &CameraSim,
    floor: &dyn Floor,
    frames: &[(f64, Pose2)],
    mount: Pose2,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<Dataset, DataError> {
    let frames: Vec<(f64, Pose2, Option<Motion>)> = frames
        .iter()
        .map(|&(t, p)| (t, p, sim.effects.motion))
        .collect();
    render_dataset_moving(dir, sim, floor, &frames, mount, seed, progress)
}

/// As [`render_dataset`], with each frame's own motion during the exposure (motion blur);
/// the third field replaces `sim.effects.motion` for that frame.
///
/// # Errors
/// As [`render_dataset`].
pub fn render_dataset_moving(
    dir: &Path,
    sim: &CameraSim,
    floor: &dyn Floor,
    frames: &[(f64, Pose2, Option<Motion>)],
    mount: Pose2,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<Dataset, DataError> {
    render_frames(dir, sim, floor, frames, mount, seed, progress, true)
}

/// As [`render_dataset_moving`], but the dataset gets no `groundtruth.tum`: what a survey drive
/// gives a user. The caller keeps the truth (the frames' poses) elsewhere, for checking only.
///
/// # Errors
/// As [`render_dataset`].
pub fn render_survey(
    dir: &Path,
    sim: &CameraSim,
    floor: &dyn Floor,
    frames: &[(f64, Pose2, Option<Motion>)],
    mount: Pose2,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<Dataset, DataError> {
    render_frames(dir, sim, floor, frames, mount, seed, progress, false)
}

#[allow(clippy::too_many_arguments)]
fn render_frames(
    dir: &Path,
    sim: &CameraSim,
    floor: &dyn Floor,
    frames: &[(f64, Pose2, Option<Motion>)],
    mount: Pose2,
    seed: u64,
    progress: &(dyn Fn() + Sync),
    with_truth: bool,
) -> Result<Dataset, DataError> {
    render_captured_frames(dir, sim, floor, frames, mount, seed, with_truth, progress)
        .map(|(dataset, _)| dataset)
}

/// As [`render_dataset_moving`] (`with_truth`) or [`render_survey`] (not), returning each
/// frame's ground-truth camera pose too: with `sim.capture` ([`CameraSim::capture`]) frame
/// `i` gets the capture effects [`Capture::draw`]`(seed, i, ..)`, and a tilted or raised
/// frame's truth is not its pose (see [`captured_truth`]). `groundtruth.tum` holds these
/// truths (as `base_link`, through `mount`).
///
/// # Errors
/// As [`render_dataset`].
#[allow(clippy::too_many_arguments)]
pub fn render_captured_frames(
    dir: &Path,
    sim: &CameraSim,
    floor: &dyn Floor,
    frames: &[(f64, Pose2, Option<Motion>)],
    mount: Pose2,
    seed: u64,
    with_truth: bool,
    progress: &(dyn Fn() + Sync),
) -> Result<(Dataset, Vec<Pose2>), DataError> {
    let (finished, truths) = render_captured_frames_uncommitted(
        dir, sim, floor, frames, mount, seed, with_truth, progress,
    )?;
    Ok((finished.commit()?, truths))
}

/// As [`render_captured_frames`], but the dataset is left in its hidden temporary folder
/// ([`FinishedDataset`]) for the caller to add files and commit, with other outputs.
///
/// # Errors
/// As [`render_dataset`].
#[allow(clippy::too_many_arguments)]
pub fn render_captured_frames_uncommitted(
    dir: &Path,
    sim: &CameraSim,
    floor: &dyn Floor,
    frames: &[(f64, Pose2, Option<Motion>)],
    mount: Pose2,
    seed: u64,
    with_truth: bool,
    progress: &(dyn Fn() + Sync),
) -> Result<(FinishedDataset, Vec<Pose2>), DataError> {
    sim.capture.validate()?;
    let meta = DatasetMeta {
        mount,
        ..DatasetMeta::new(sim.camera)
    };
    let mut writer = DatasetWriter::create(dir, meta)?;
    let (width, height) = (sim.camera.width, sim.camera.height);
    let truths = frames
        .par_iter()
        .enumerate()
        .map(|(i, (_, pose, motion))| {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(frame_seed(seed, i));
            let mut sim = *sim;
            sim.effects.motion = *motion;
            let capture = sim.capture.draw(seed, i, width, height);
            let (img, truth) = sim.render_captured(floor, pose, &capture, &mut rng)?;
            writer.save_image(&DatasetWriter::image_name(i), &img)?;
            progress();
            Ok::<Pose2, DataError>(truth)
        })
        .collect::<Result<Vec<Pose2>, DataError>>()?;
    for (i, ((t, _, _), truth)) in frames.iter().zip(&truths).enumerate() {
        let name = DatasetWriter::image_name(i);
        writer.push(*t, &name, with_truth.then(|| meta.base_pose(truth)))?;
    }
    Ok((writer.finish_uncommitted()?, truths))
}

/// The motion of each frame of a timed path for an exposure of `exposure` seconds, from its
/// neighbours: the mean of the backward and forward differences, leaving out a side whose yaw
/// jumps by more than 0.5 rad (a zig-zag's turn between rows); `None` where neither side is
/// smooth or `exposure` is not positive.
pub fn path_motion(frames: &[(f64, Pose2)], exposure: f64) -> Vec<Option<Motion>> {
    let diff = |a: &(f64, Pose2), b: &(f64, Pose2)| {
        let dt = b.0 - a.0;
        let dyaw = crate::wrap_angle(b.1.yaw - a.1.yaw);
        (dt > 0.0 && dyaw.abs() <= 0.5)
            .then(|| [(b.1.x - a.1.x) / dt, (b.1.y - a.1.y) / dt, dyaw / dt])
    };
    (0..frames.len())
        .map(|i| {
            if !(exposure.is_finite() && exposure > 0.0) {
                return None;
            }
            let back = (i > 0).then(|| diff(&frames[i - 1], &frames[i])).flatten();
            let fwd = frames.get(i + 1).and_then(|b| diff(&frames[i], b));
            let v = match (back, fwd) {
                (Some(a), Some(b)) => [
                    0.5 * (a[0] + b[0]),
                    0.5 * (a[1] + b[1]),
                    0.5 * (a[2] + b[2]),
                ],
                (Some(a), None) | (None, Some(a)) => a,
                (None, None) => return None,
            };
            Some(Motion {
                velocity: [v[0], v[1]],
                yaw_rate: v[2],
                exposure,
            })
        })
        .collect()
}
