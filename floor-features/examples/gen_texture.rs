//! Writes one procedural floor texture (the tests' generator) as a PNG.
//!
//! `cargo run --release -p floor-features --example gen_texture -- OUT.png [W H SEED]`

#[path = "../tests/common/mod.rs"]
mod common;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = args
        .first()
        .ok_or("usage: gen_texture OUT.png [W H SEED]")?;
    let w: usize = args.get(1).map_or(Ok(808), |s| s.parse())?;
    let h: usize = args.get(2).map_or(Ok(608), |s| s.parse())?;
    let seed: u64 = args.get(3).map_or(Ok(1), |s| s.parse())?;
    let scene = common::Scene::for_image(seed, w, h);
    let img = common::render(
        &scene,
        &common::Warp::identity(w, h),
        w,
        h,
        3,
        &common::Photometry::default(),
    );
    image::GrayImage::from_raw(w as u32, h as u32, img)
        .ok_or("buffer size")?
        .save(out)?;
    Ok(())
}
