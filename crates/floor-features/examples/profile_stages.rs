//! Rough stage timings (detection only vs with descriptors, few vs many keypoints).
#[path = "../tests/common/mod.rs"]
mod common;
use floor_features::{ImageView, Sift, SiftConfig};
use std::time::Instant;
fn main() {
    let (w, h) = (808usize, 608usize);
    let scene = common::Scene::for_image(2024, w, h);
    let img = common::render(
        &scene,
        &common::Warp::identity(w, h),
        w,
        h,
        3,
        &Default::default(),
    );
    let view = ImageView::packed(&img, w as u32, h as u32).unwrap();
    for (name, cfg) in [("fast", SiftConfig::fast()), ("up", SiftConfig::default())] {
        for n in [1usize, 256] {
            let mut s = Sift::new(cfg.with_max_features(n)).unwrap();
            let (mut k, mut d) = (Vec::new(), Vec::new());
            let mut best = [f64::MAX; 2];
            for _ in 0..15 {
                let t = Instant::now();
                s.detect(view, &mut k).unwrap();
                best[0] = best[0].min(t.elapsed().as_secs_f64());
                let t = Instant::now();
                s.detect_and_compute(view, &mut k, &mut d).unwrap();
                best[1] = best[1].min(t.elapsed().as_secs_f64());
            }
            println!(
                "{name} n={n}: detect {:.2} ms, detect+describe {:.2} ms",
                best[0] * 1e3,
                best[1] * 1e3
            );
        }
    }
}
