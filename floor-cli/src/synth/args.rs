//! The command line of `floor synth`: [`SynthArgs`], its parsers, and the camera, lens and
//! mount it describes.

use std::path::PathBuf;

use clap::Args;
use floor_graph::{Lens, Mount};
use floor_io::Camera;
use floor_io::synth::{Capture, PAPER_DENSITY, TextureKind};

use super::QueryPath;
use crate::CliError;

/// Arguments of `floor synth`.
#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Output folder; `map/` and `query/` dataset folders are written inside.
    #[arg(long)]
    pub out: PathBuf,
    /// Mapped area `W` or `WxH`, metres, from the origin.
    #[arg(long, default_value = "1.0", value_parser = parse_area)]
    pub area: (f64, f64),
    /// Procedural floor kind (ignored with `--photo`).
    #[arg(long, default_value = "epoxy", value_parser = crate::choice::choice::<TextureKind>())]
    pub texture: TextureKind,
    /// Use this photo or mosaic as the floor instead (its bottom-left corner at the origin).
    #[arg(long)]
    pub photo: Option<PathBuf>,
    /// Metres per photo pixel (required with `--photo`).
    #[arg(long, value_parser = floor_io::flags::positive::<f64>)]
    pub photo_mpp: Option<f64>,
    /// Image width, pixels.
    #[arg(long, default_value_t = Camera::PAPER.width)]
    pub width: u32,
    /// Image height, pixels.
    #[arg(long, default_value_t = Camera::PAPER.height)]
    pub height: u32,
    /// Metres on the floor per pixel.
    #[arg(long, default_value_t = Camera::PAPER.metres_per_pixel, value_parser = floor_io::flags::positive::<f64>)]
    pub mpp: f64,
    /// The half-resolution preset: 404x304 px at 0.27 mm per pixel (overrides the three above).
    #[arg(long)]
    pub half: bool,
    /// Procedural texel size, metres (default: half a pixel).
    #[arg(long, value_parser = floor_io::flags::positive::<f64>)]
    pub texel: Option<f64>,
    /// Mapping density, images per square metre (the paper's 2232 by default).
    #[arg(long, default_value_t = PAPER_DENSITY, value_parser = floor_io::flags::positive::<f64>)]
    pub density: f64,
    /// Mapping grid spacing, metres (overrides `--density`).
    #[arg(long, value_parser = floor_io::flags::positive::<f64>)]
    pub spacing: Option<f64>,
    /// Number of query frames (0: no query set).
    #[arg(long, default_value_t = 200)]
    pub queries: usize,
    /// How query poses are chosen.
    #[arg(long, value_enum, default_value_t = QueryPath::Random)]
    pub query_path: QueryPath,
    /// Camera rate, Hz (timestamps of both sets).
    #[arg(long, default_value_t = 60.0, value_parser = |s: &str| floor_io::flags::in_range::<f64>(s, 1e-3, 1e4))]
    pub rate: f64,
    /// Trajectory speed, m/s.
    #[arg(long, default_value_t = 0.5, value_parser = |s: &str| floor_io::flags::in_range::<f64>(s, 1e-6, 20.0))]
    pub speed: f64,
    /// Seed of the floor, the query poses and the sensor noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Defocus blur, Gaussian sigma in pixels.
    #[arg(long, default_value_t = 0.0, value_parser = floor_io::flags::non_negative::<f64>)]
    pub defocus_px: f64,
    /// Read noise, standard deviation as a fraction of full scale.
    #[arg(long, default_value_t = 0.0, value_parser = floor_io::flags::fraction::<f64>)]
    pub read_noise: f64,
    /// Shot noise, variance per unit signal (1e-4 for a 10000 e- full well).
    #[arg(long, default_value_t = 0.0, value_parser = floor_io::flags::non_negative::<f64>)]
    pub shot_noise: f64,
    /// Vignetting: relative darkening at the corners.
    #[arg(long, default_value_t = 0.0, value_parser = floor_io::flags::fraction::<f64>)]
    pub vignetting: f64,
    /// Gain applied to the irradiance.
    #[arg(long, default_value_t = 1.0, value_parser = floor_io::flags::positive::<f64>)]
    pub gain: f64,
    /// Offset added after the gain, fraction of full scale.
    #[arg(long, default_value_t = 0.0, value_parser = floor_io::flags::finite::<f64>)]
    pub offset: f64,
    /// Exposure time, s: motion blur from the path's speed (map and trajectory frames; random
    /// queries stand still). 0 = none.
    #[arg(long, default_value_t = 0.0, value_parser = floor_io::flags::non_negative::<f64>)]
    pub exposure: f64,
    /// Render a survey drive instead of the map set: a lawn-mower drive over the area, written
    /// to `survey/` without `groundtruth.tum`, its truth kept beside it in `survey-truth.tum`.
    #[arg(long)]
    pub survey: bool,
    /// Survey lane spacing, metres.
    #[arg(long, default_value_t = 0.05, value_parser = floor_io::flags::positive::<f64>)]
    pub lane: f64,
    /// Survey distance between frames, metres.
    #[arg(long, default_value_t = 0.01, value_parser = floor_io::flags::positive::<f64>)]
    pub step: f64,
    /// Survey yaw wobble about the lane direction, degrees.
    #[arg(long, default_value_t = 1.5, value_parser = |s: &str| floor_io::flags::in_range::<f64>(s, 0.0, 90.0))]
    pub wobble_deg: f64,
    /// Also write the survey's wheel odometry (`survey/odometry.tum`): the true steps with 1 %
    /// distance, 0.1 mm sideways and 0.1 degree yaw noise per step, chained.
    #[arg(long)]
    pub odometry: bool,
    /// A featureless strip across the floor, `X:WIDTH` metres (every texel with `x` in
    /// `[X, X + WIDTH)` a uniform grey), as tape or a drain cover would be.
    #[arg(long, value_parser = parse_strip)]
    pub strip: Option<(f64, f64)>,
    /// A real camera: focal length in pixels (fx = fy, principal point at the image centre,
    /// the height above the floor `focal x --mpp`); with `--k1`, `--k2`, `--roll-deg`,
    /// `--pitch-deg`. Written to `dataset.toml` as `[camera.lens]` unless `--hide-lens`.
    #[arg(long, value_parser = floor_io::flags::positive::<f64>)]
    pub focal_px: Option<f64>,
    /// Radial distortion k1 (needs `--focal-px`).
    #[arg(long, default_value_t = 0.0, value_parser = floor_io::flags::finite::<f64>)]
    pub k1: f64,
    /// Radial distortion k2 (needs `--focal-px`).
    #[arg(long, default_value_t = 0.0, value_parser = floor_io::flags::finite::<f64>)]
    pub k2: f64,
    /// Tangential distortion p1 (needs `--focal-px`).
    #[arg(long, default_value_t = 0.0, value_parser = floor_io::flags::finite::<f64>)]
    pub p1: f64,
    /// Tangential distortion p2 (needs `--focal-px`).
    #[arg(long, default_value_t = 0.0, value_parser = floor_io::flags::finite::<f64>)]
    pub p2: f64,
    /// Radial distortion k3 (needs `--focal-px`).
    #[arg(long, default_value_t = 0.0, value_parser = floor_io::flags::finite::<f64>)]
    pub k3: f64,
    /// Camera roll away from the floor normal, degrees (needs `--focal-px`).
    #[arg(long, default_value_t = 0.0, value_parser = |s: &str| floor_io::flags::in_range::<f64>(s, -45.0, 45.0))]
    pub roll_deg: f64,
    /// Camera pitch away from the floor normal, degrees (needs `--focal-px`).
    #[arg(long, default_value_t = 0.0, value_parser = |s: &str| floor_io::flags::in_range::<f64>(s, -45.0, 45.0))]
    pub pitch_deg: f64,
    /// Render through the lens but write the ideal camera to `dataset.toml` (an uncalibrated
    /// camera, to measure what ignoring the lens costs).
    #[arg(long)]
    pub hide_lens: bool,
    /// Per-frame capture effects of both sets: `none`, `moderate`, or comma-separated
    /// `tilt=DEG,height=FRACTION,blur=PX,gradient=FRACTION,hotspot=FRACTION,jpeg=LO-HI,
    /// debris=FRACTION` (each the largest per-frame value; presets and keys apply left to
    /// right, e.g. `moderate,blur=5`). Tilted or raised frames of a lens-less set are
    /// rendered through a pinhole of 1.2 x width; their truth is the floor point under the
    /// reference pixel (the image centre for a level camera).
    #[arg(long, default_value = "none", value_parser = parse_capture)]
    pub capture: Capture,
    /// The map (or survey) set's capture effects, instead of `--capture`.
    #[arg(long, value_parser = parse_capture)]
    pub map_capture: Option<Capture>,
    /// The query set's capture effects, instead of `--capture`.
    #[arg(long, value_parser = parse_capture)]
    pub query_capture: Option<Capture>,
    /// Fraction of the floor changed between mapping and query (new marks, dust, missing
    /// patches in cells of 6 mm): the query set sees the changed floor, the map set the
    /// original.
    #[arg(long, default_value_t = 0.0)]
    pub floor_change: f64,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Parses a capture spec (see `--capture`) for clap.
///
/// # Errors
/// The spec's first bad item, its key and accepted range.
pub fn parse_capture(s: &str) -> Result<Capture, String> {
    s.parse().map_err(|e: floor_io::DataError| e.to_string())
}

impl SynthArgs {
    /// The lens and mount the arguments describe, if any.
    ///
    /// # Errors
    /// Lens options without `--focal-px`, or a description floor-graph refuses.
    pub fn optics(&self, camera: &Camera) -> Result<Option<(Lens, Mount)>, CliError> {
        let Some(f) = self.focal_px else {
            let lensless = [self.k1, self.k2, self.p1, self.p2, self.k3]
                .iter()
                .all(|&k| k == 0.0)
                && self.roll_deg == 0.0
                && self.pitch_deg == 0.0
                && !self.hide_lens;
            return if lensless {
                Ok(None)
            } else {
                Err(
                    "--k1, --k2, --p1, --p2, --k3, --roll-deg, --pitch-deg and --hide-lens need --focal-px"
                        .into(),
                )
            };
        };
        let [cx, cy] = camera.centre();
        let lens = Lens {
            k1: self.k1,
            k2: self.k2,
            p1: self.p1,
            p2: self.p2,
            k3: self.k3,
            ..Lens::pinhole(f, f, cx, cy)
        };
        let mount = Mount {
            height: f * camera.metres_per_pixel,
            roll: self.roll_deg.to_radians(),
            pitch: self.pitch_deg.to_radians(),
        };
        let real = floor_graph::Camera::real(camera.width, camera.height, lens, mount)
            .map_err(|e| format!("camera: {e}"))?;
        Ok(real.optics)
    }
}

fn parse_strip(s: &str) -> Result<(f64, f64), String> {
    let (x, w) = s
        .split_once(':')
        .ok_or_else(|| format!("{s:?}: expected X:WIDTH in metres"))?;
    let x: f64 = x
        .trim()
        .parse()
        .map_err(|_| format!("{x:?} is not a number of metres"))?;
    let w: f64 = w
        .trim()
        .parse()
        .map_err(|_| format!("{w:?} is not a number of metres"))?;
    if !(x.is_finite() && w.is_finite() && w > 0.0) {
        return Err(format!("{s:?}: X must be finite and WIDTH positive"));
    }
    Ok((x, w))
}

fn parse_area(s: &str) -> Result<(f64, f64), String> {
    let parse = |v: &str| {
        v.trim()
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite() && *x > 0.0)
            .ok_or_else(|| format!("{v:?} is not a positive number of metres"))
    };
    match s.split_once(['x', 'X']) {
        Some((w, h)) => Ok((parse(w)?, parse(h)?)),
        None => parse(s).map(|w| (w, w)),
    }
}

impl SynthArgs {
    /// The camera the arguments describe.
    pub fn camera(&self) -> Camera {
        if self.half {
            Camera::HALF
        } else {
            Camera::ideal(self.width, self.height, self.mpp)
        }
    }
}
