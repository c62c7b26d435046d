//! `floor align`: estimated poses against their truth after one rigid alignment (how a
//! survey's map is judged).

use std::path::PathBuf;

use clap::Args;
use serde::Serialize;

use crate::CliError;

/// Arguments of `floor align`.
#[derive(Debug, Args)]
pub struct AlignArgs {
    /// Estimated poses (TUM), e.g. what `floor map --poses-out` wrote.
    #[arg(long)]
    pub estimate: PathBuf,
    /// Their truth (TUM), joined on timestamps.
    #[arg(long)]
    pub truth: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `floor align`.
///
/// # Errors
/// A file cannot be read, or fewer than two poses are shared.
pub fn run(args: &AlignArgs) -> Result<(), CliError> {
    let (alignment, errors) = crate::eval::map_alignment(&args.estimate, &args.truth)?;
    if args.json {
        #[derive(Serialize)]
        struct Out {
            alignment: [f64; 3],
            #[serde(flatten)]
            errors: floor_survey::align::PoseErrors,
        }
        let out = Out {
            alignment: [alignment.x, alignment.y, alignment.yaw],
            errors,
        };
        outln!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        outln!(
            "{} poses after one rigid alignment (x {:.6} m, y {:.6} m, yaw {:.4} deg): position RMS {:.4} mm, median {:.4} mm, max {:.4} mm; rotation median {:.4} deg, max {:.4} deg",
            errors.count,
            alignment.x,
            alignment.y,
            alignment.yaw.to_degrees(),
            errors.rms_m * 1e3,
            errors.median_m * 1e3,
            errors.max_m * 1e3,
            errors.median_yaw_rad.to_degrees(),
            errors.max_yaw_rad.to_degrees()
        );
    }
    Ok(())
}
