//! `floor features IMAGE`: SIFT keypoints and descriptors of one image, as JSON.

use std::path::PathBuf;

use clap::Args;
use serde_json::json;

use crate::CliError;
use crate::frontend::{FeatureArgs, features};

/// Arguments of `floor features`.
#[derive(Debug, Args)]
pub struct FeaturesArgs {
    /// The image (PNG, JPEG, TIFF; converted to 8-bit grey).
    pub image: PathBuf,
    /// Keep the this many strongest keypoints.
    #[arg(long, default_value_t = 256)]
    pub n: usize,
    /// Feature options.
    #[command(flatten)]
    pub features: FeatureArgs,
}

/// Runs `floor features`: prints `{image, width, height, keypoints: [{x, y, size, angle,
/// response, octave, descriptor}]}`, angles in radians, strongest first.
///
/// # Errors
/// The image cannot be read or is refused by the detector.
pub fn run(args: &FeaturesArgs) -> Result<(), CliError> {
    let image = floor_io::image::load_grey(&args.image)?;
    let mut sift = args.features.sift(args.n)?;
    let floor_features::Features {
        keypoints,
        descriptors,
    } = features(&mut sift, &image, None).map_err(|e| format!("{}: {e}", args.image.display()))?;
    let list: Vec<_> = keypoints
        .iter()
        .zip(&descriptors)
        .map(|(k, d)| {
            json!({
                "x": k.x, "y": k.y, "size": k.size, "angle": k.angle,
                "response": k.response, "octave": k.octave, "descriptor": d.0.to_vec(),
            })
        })
        .collect();
    let out = json!({
        "image": args.image.display().to_string(),
        "width": image.width(),
        "height": image.height(),
        "mode": if args.features.fast { "fast" } else { "upsampled" },
        "keypoints": list,
    });
    outln!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}
