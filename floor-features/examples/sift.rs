//! Detects SIFT keypoints in a PNG and prints them as JSON.
//!
//! `cargo run --release -p floor-features --example sift -- IMAGE [--n 256] [--fast] [--opencv-compat] [--kernel-extent S] [--descriptor-stride 1|2]`

use floor_features::{ImageView, Sift, SiftConfig};
use std::process::ExitCode;

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            eprintln!(
                "usage: sift IMAGE [--n N] [--fast] [--opencv-compat] [--kernel-extent S] \
                 [--descriptor-stride 1|2]"
            );
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let mut path = None;
    let mut n = 256usize;
    let mut fast = false;
    let mut compat = false;
    let mut extent = None;
    let mut stride = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--n" => n = args.next().ok_or("--n needs a value")?.parse()?,
            "--fast" => fast = true,
            "--opencv-compat" => compat = true,
            "--kernel-extent" => {
                extent = Some(
                    args.next()
                        .ok_or("--kernel-extent needs a value")?
                        .parse()?,
                );
            }
            "--descriptor-stride" => {
                stride = Some(
                    args.next()
                        .ok_or("--descriptor-stride needs a value")?
                        .parse()?,
                );
            }
            _ if path.is_none() => path = Some(a),
            _ => return Err(format!("unexpected argument {a}").into()),
        }
    }
    let path = path.ok_or("no image given")?;
    let img = image::open(&path)?.into_luma8();
    let (w, h) = img.dimensions();
    let view = ImageView::packed(img.as_raw(), w, h)?;
    let mut config = if fast {
        SiftConfig::fast()
    } else {
        SiftConfig::default()
    }
    .with_max_features(n)
    .with_opencv_compat(compat);
    if let Some(extent) = extent {
        config = config.with_kernel_extent(extent);
    }
    if let Some(stride) = stride {
        config = config.with_descriptor_stride(stride);
    }
    let mut sift = Sift::new(config)?;
    let (mut kps, mut descs) = (Vec::new(), Vec::new());
    sift.detect_and_compute(view, &mut kps, &mut descs)?;
    let list: Vec<serde_json::Value> = kps
        .iter()
        .zip(&descs)
        .map(|(k, d)| {
            serde_json::json!({
                "x": k.x,
                "y": k.y,
                "size": k.size,
                "angle": k.angle,
                "response": k.response,
                "octave": k.octave,
                "descriptor": d.as_bytes().to_vec(),
            })
        })
        .collect();
    let out = serde_json::json!({
        "image": path,
        "width": w,
        "height": h,
        "upsample": !fast,
        "keypoints": list,
    });
    println!("{}", serde_json::to_string(&out)?);
    Ok(())
}
