//! `floor import`: bring another dataset into the dataset folder format.

use std::path::PathBuf;

use clap::Args;
use floor_io::import::{MicroGpsOptions, PixelOrigin, import_microgps};

use crate::CliError;

/// Arguments of `floor import`.
#[derive(Debug, Args)]
pub struct ImportArgs {
    /// A Micro-GPS / HD Ground `database.txt` (image paths relative to its folder).
    #[arg(long)]
    pub microgps: PathBuf,
    /// Output dataset folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Millimetres per stitched-map pixel.
    #[arg(long, value_parser = floor_io::flags::positive::<f64>)]
    pub mm_per_px: f64,
    /// Image pixel coordinates the transforms expect: top-left-pixel (OpenCV),
    /// top-left-corner, one-based (MATLAB) or centre.
    #[arg(long, default_value = "top-left-pixel", value_parser = parse_origin)]
    pub pixel_origin: String,
    /// Timestamps are `i / rate` in file order, Hz.
    #[arg(long, default_value_t = 1.0, value_parser = floor_io::flags::positive::<f64>)]
    pub rate: f64,
}

/// `--pixel-origin`: one of the names [`PixelOrigin`] reads, checked as the command line is
/// read.
fn parse_origin(s: &str) -> Result<String, String> {
    s.parse::<PixelOrigin>()
        .map(|_| s.to_owned())
        .map_err(|e| e.to_string())
}

/// Runs `floor import`.
///
/// # Errors
/// Bad arguments and anything the importer reports.
pub fn run(args: &ImportArgs) -> Result<(), CliError> {
    let origin: PixelOrigin = args.pixel_origin.parse()?;
    let summary = import_microgps(
        &args.microgps,
        &args.out,
        &MicroGpsOptions {
            mm_per_px: args.mm_per_px,
            origin,
            rate_hz: args.rate,
        },
    )?;
    outln!(
        "imported {} frames ({} unreliable skipped), {}x{} px at {:.4} mm/px (median transform scale {:.4}) -> {}",
        summary.frames,
        summary.skipped,
        summary.camera.width,
        summary.camera.height,
        summary.camera.metres_per_pixel * 1e3,
        summary.median_scale,
        args.out.display()
    );
    Ok(())
}
