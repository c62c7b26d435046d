//! Writes a sequence of grey images into a video file with OpenCV's `VideoWriter`: what a
//! camera recording looks like to `floor run --video`, made from rendered frames.
//!
//! `cargo run --release -p floor-io --features opencv --example images_to_video -- IMAGES OUT.avi [FPS] [CODEC]`
//!
//! IMAGES is a folder or a glob pattern (floor-io's `list_images`), FPS defaults to 60 and
//! CODEC to `MJPG` (four characters; the container follows OUT's extension). Every image must
//! have the first one's size.

use std::error::Error;

use opencv::core::{Mat, Size};
use opencv::prelude::*;
use opencv::videoio::VideoWriter;

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (Some(images), Some(out)) = (args.get(1), args.get(2)) else {
        return Err("usage: images_to_video IMAGES OUT.avi [FPS] [CODEC]".into());
    };
    let fps: f64 = args.get(3).map_or(Ok(60.0), |s| s.parse())?;
    if !(fps.is_finite() && fps > 0.0) {
        return Err(format!("FPS {fps}: must be finite and > 0").into());
    }
    let codec: Vec<char> = args.get(4).map_or("MJPG", String::as_str).chars().collect();
    let [a, b, c, d] = codec[..] else {
        return Err("CODEC must be four characters (MJPG, FFV1, ...)".into());
    };
    let files = floor_io::list_images(images)?;
    let first = floor_io::image::load_grey(&files[0])?;
    let (w, h) = first.dimensions();
    let size = Size::new(i32::try_from(w)?, i32::try_from(h)?);
    let fourcc = VideoWriter::fourcc(a, b, c, d)?;
    let mut writer = VideoWriter::new(out, fourcc, fps, size, false)?;
    if !writer.is_opened()? {
        return Err(format!("{out}: OpenCV cannot write {codec:?} video there").into());
    }
    for path in &files {
        let image = floor_io::image::load_grey_sized(path, (w, h))?;
        let mat = Mat::new_rows_cols_with_data(size.height, size.width, image.as_raw())?;
        writer.write(&mat)?;
    }
    writer.release()?;
    eprintln!("{out}: {} frames of {w}x{h} at {fps} Hz", files.len());
    Ok(())
}
