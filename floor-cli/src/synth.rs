//! `floor synth`: render a map set (zig-zag at a density) and a query set (random poses or a
//! smooth trajectory) of a synthetic or photographed floor.

use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, ValueEnum};
use floor_graph::{Lens, Mount};
use floor_io::synth::path::{self, Area};
use floor_io::synth::{
    AlteredFloor, CameraSim, Capture, Floor, Motion, PAPER_DENSITY, PhotoFloor, ProceduralFloor,
    TextureKind,
};
use floor_io::{Camera, Pose2};
use indicatif::{ProgressBar, ProgressStyle};

use crate::CliError;

/// Floor texture kinds on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Texture {
    /// Speckled epoxy.
    Epoxy,
    /// Concrete.
    Concrete,
    /// Asphalt-like.
    Asphalt,
    /// Terrazzo.
    Terrazzo,
    /// Granite tile.
    Granite,
    /// Speckled rubber.
    Rubber,
    /// Marbled sheet vinyl.
    Vinyl,
}

impl From<Texture> for TextureKind {
    fn from(t: Texture) -> Self {
        match t {
            Texture::Epoxy => Self::Epoxy,
            Texture::Concrete => Self::Concrete,
            Texture::Asphalt => Self::Asphalt,
            Texture::Terrazzo => Self::Terrazzo,
            Texture::Granite => Self::Granite,
            Texture::Rubber => Self::Rubber,
            Texture::Vinyl => Self::Vinyl,
        }
    }
}

/// Lanes of each half of the paper's test drive (`--query-path zigzag`).
const PAPER_TEST_LANES: usize = 5;

/// How query poses are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum QueryPath {
    /// Independent uniform poses, any yaw (kidnapped robot).
    Random,
    /// A smooth random drive at `--speed`, one frame per `1 / --rate` s.
    Trajectory,
    /// The paper's test drive: a horizontal zig-zag of five lanes, then a vertical one, the
    /// frames evenly spaced along it, yaw along the drive.
    Zigzag,
}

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
    #[arg(long, value_enum, default_value_t = Texture::Epoxy)]
    pub texture: Texture,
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

/// The survey's truth file, beside the survey folder (never inside it).
pub const SURVEY_TRUTH: &str = "survey-truth.tum";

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

fn with_motion(frames: &[(f64, Pose2)], exposure: f64) -> Vec<(f64, Pose2, Option<Motion>)> {
    let motion = floor_io::synth::path_motion(frames, exposure);
    frames
        .iter()
        .zip(motion)
        .map(|(&(t, p), m)| (t, p, m))
        .collect()
}

/// Runs `floor synth`.
///
/// # Errors
/// Bad arguments, a photo too small for the area, rendering or writing errors.
pub fn run(args: &SynthArgs) -> Result<(), CliError> {
    let camera = args.camera();
    camera.validate()?;
    let area = Area::from_size(args.area.0, args.area.1);
    let floor: Box<dyn Floor> = match &args.photo {
        Some(p) => {
            let mpp = args
                .photo_mpp
                .ok_or("--photo needs --photo-mpp (metres per photo pixel)")?;
            let photo = PhotoFloor::open(p, mpp)?;
            photo.check_covers(area.to_array(), &camera)?;
            Box::new(photo)
        }
        None => {
            let texel = args.texel.unwrap_or(camera.metres_per_pixel / 2.0);
            Box::new(ProceduralFloor::new(args.texture.into(), args.seed, texel)?)
        }
    };
    let floor: Box<dyn Floor> = match args.strip {
        Some((x0, width)) => Box::new(floor_io::synth::FeaturelessStrip {
            floor,
            x0,
            x1: x0 + width,
            value: 0.5,
        }),
        None => floor,
    };
    if args.odometry && !args.survey {
        return Err("--odometry needs --survey".into());
    }
    let mut sim = CameraSim::new(camera);
    sim.camera.optics = args.optics(&camera)?;
    sim.effects.defocus_sigma_px = args.defocus_px;
    sim.effects.read_noise = args.read_noise;
    sim.effects.shot_noise = args.shot_noise;
    sim.effects.vignetting = args.vignetting;
    sim.effects.gain = args.gain;
    sim.effects.offset = args.offset;

    if !(args.exposure.is_finite() && args.exposure >= 0.0 && args.exposure * args.rate <= 1.0) {
        return Err("--exposure must be between 0 and one frame period (1 / --rate)".into());
    }
    if !(args.rate.is_finite() && args.rate > 0.0) {
        return Err("--rate must be a positive number of Hz".into());
    }
    let spacing = match args.spacing {
        Some(s) => s,
        None if args.density.is_finite() && args.density > 0.0 => {
            path::spacing_for_density(args.density)
        }
        None => return Err("--density must be positive".into()),
    };
    if !(args.floor_change.is_finite() && (0.0..=1.0).contains(&args.floor_change)) {
        return Err("--floor-change must be a fraction in [0, 1]".into());
    }
    let map_sim = CameraSim {
        capture: args.map_capture.unwrap_or(args.capture),
        ..sim
    };
    let query_sim = CameraSim {
        capture: args.query_capture.unwrap_or(args.capture),
        ..sim
    };
    let mut outputs = Vec::new();
    if args.survey {
        outputs.push(render_survey(args, &map_sim, floor.as_ref(), &area)?);
    } else {
        outputs.push(render_map(args, &map_sim, floor.as_ref(), &area, spacing)?);
    }
    if args.queries > 0 {
        if args.floor_change > 0.0 {
            let altered = AlteredFloor {
                floor: floor.as_ref(),
                fraction: args.floor_change,
                seed: args.seed ^ 0x0f1_00c4_a46e,
            };
            let share = altered.altered_share(area.to_array());
            println!(
                "floor change for the query set: {:.1} % requested, {:.2} % of the area changed \
                 (marks {:.2} %, dust {:.2} %, missing patches {:.2} %)",
                args.floor_change * 100.0,
                share.total * 100.0,
                share.marks * 100.0,
                share.dust * 100.0,
                share.missing * 100.0
            );
            outputs.push(render_queries(args, &query_sim, &altered, &area)?);
        } else {
            outputs.push(render_queries(args, &query_sim, floor.as_ref(), &area)?);
        }
    }
    commit_all(outputs)
}

/// Memory `floor synth` holds per frame while rendering a set: the path, its motion, the
/// truths, the writer's index rows, the reopened dataset (625 B measured, see the README).
pub const MEMORY_PER_FRAME: u64 = 700;
/// Memory it holds whatever the size: the procedural floor's tile cache and the render
/// buffers.
pub const MEMORY_FIXED: u64 = floor_io::synth::DEFAULT_CACHE_BYTES as u64 + (256 << 20);
/// PNG bytes per pixel of a rendered frame (synthetic floors hardly compress: 0.41 to 0.65
/// measured), with a margin.
pub const PNG_BYTES_PER_PIXEL: f64 = 0.7;

fn human(bytes: f64) -> String {
    const UNITS: [&str; 5] = ["B", "KB", "MB", "GB", "TB"];
    let mut v = bytes;
    let mut unit = 0;
    while v >= 1000.0 && unit + 1 < UNITS.len() {
        v /= 1000.0;
        unit += 1;
    }
    format!("{v:.1} {}", UNITS[unit])
}

/// Refuses a set of `frames` frames that cannot fit in the memory or on the disk left,
/// before anything is rendered.
fn check_size(args: &SynthArgs, camera: Camera, frames: usize) -> Result<(), CliError> {
    let pixels = f64::from(camera.width) * f64::from(camera.height);
    let disk = frames as f64 * (pixels * PNG_BYTES_PER_PIXEL + 64.0);
    let memory = (frames as u64)
        .saturating_mul(MEMORY_PER_FRAME)
        .saturating_add(MEMORY_FIXED);
    let free_disk = floor_io::space::available_disk(&args.out);
    let free_memory = floor_io::space::available_memory();
    let too_big_for_disk = free_disk.is_some_and(|free| disk > free as f64);
    let too_big_for_memory = free_memory.is_some_and(|free| memory > free);
    if too_big_for_disk || too_big_for_memory {
        let show = |free: Option<u64>| free.map_or("unknown".to_owned(), |f| human(f as f64));
        return Err(format!(
            "{frames} frames of {}x{} px need about {} on disk ({} free under {}) and {} of \
             memory ({} available): choose a smaller --area or a lower --density (or a larger \
             --spacing, fewer --queries)",
            camera.width,
            camera.height,
            human(disk),
            show(free_disk),
            args.out.display(),
            human(memory as f64),
            show(free_memory),
        )
        .into());
    }
    Ok(())
}

/// A rendered set, complete in its hidden folder, with what to write beside it and say.
struct Rendered {
    set: floor_io::dataset::FinishedDataset,
    /// A file beside the set (the survey's truth), written right after the set is in place.
    beside: Option<(PathBuf, Vec<(f64, Pose2)>)>,
    summary: String,
}

/// Puts every rendered set in place, one after the other, with Ctrl-C held off until the
/// last is in (so an interrupted `floor synth` leaves the earlier sets or all the new ones),
/// then prints their summaries.
fn commit_all(outputs: Vec<Rendered>) -> Result<(), CliError> {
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
        println!("{line}");
    }
    Ok(())
}

fn render_survey(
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

/// Renders `frames` with their motion blur and `sim`'s capture effects as the dataset folder
/// `dir` (with or without `groundtruth.tum`), with a progress bar, left in its hidden folder
/// until committed; returns it, the seconds it took and every frame's ground-truth camera
/// pose.
fn render_set(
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

fn render_map(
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

fn render_queries(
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
