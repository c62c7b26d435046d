//! Repeated detection for profilers: `profile_stages [fast|up] [N] [REPS] [W H]`.
#[path = "../tests/common/mod.rs"]
mod common;
use floor_features::{ImageView, Sift, SiftConfig};
use std::time::Instant;
fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let mode = a.first().map_or("fast", String::as_str);
    let n: usize = a.get(1).map_or(256, |s| s.parse().unwrap());
    let reps: usize = a.get(2).map_or(20, |s| s.parse().unwrap());
    let w: usize = a.get(3).map_or(808, |s| s.parse().unwrap());
    let h: usize = a.get(4).map_or(608, |s| s.parse().unwrap());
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
    let cfg = if mode == "fast" {
        SiftConfig::fast()
    } else {
        SiftConfig::default()
    };
    let mut s = Sift::new(cfg.with_max_features(n)).unwrap();
    let (mut k, mut d) = (Vec::new(), Vec::new());
    let mut times = Vec::new();
    for _ in 0..reps {
        let t = Instant::now();
        s.detect_and_compute(view, &mut k, &mut d).unwrap();
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "{mode} n={n} {w}x{h}: min {:.2} ms, median {:.2} ms, {} keypoints",
        times[0],
        times[reps / 2],
        k.len()
    );
}
