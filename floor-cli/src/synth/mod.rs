//! `floor synth`: render a map set (zig-zag at a density) and a query set (random poses or a
//! smooth trajectory) of a synthetic or photographed floor.
//!
//! [`run`] builds the floor and the simulated camera; `args` holds the command line,
//! `map_set` the map set (or a survey drive instead), `query_set` the query set and its
//! paths, `size` the check that a set fits before it is rendered, and `write` the
//! rendering of a set into its folder and putting every set in place.

mod args;
mod map_set;
mod query_set;
mod size;
mod write;

use clap::ValueEnum;
use floor_io::synth::path::{self, Area};
use floor_io::synth::{AlteredFloor, CameraSim, Floor, PhotoFloor, ProceduralFloor};

pub use args::{SynthArgs, parse_capture};
pub use size::{MEMORY_FIXED, MEMORY_PER_FRAME, PNG_BYTES_PER_PIXEL};

use crate::CliError;
use map_set::{render_map, render_survey};
use query_set::render_queries;
use write::commit_all;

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

/// The survey's truth file, beside the survey folder (never inside it).
pub const SURVEY_TRUTH: &str = "survey-truth.tum";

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
            Box::new(ProceduralFloor::new(args.texture, args.seed, texel)?)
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
            outln!(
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
