//! Repeated detection for profilers and loaded machines: wall and on-CPU time per frame.
//!
//! `cargo run --release -p floor-features --example profile_stages -- [fast|fast-dense|up] [N] [REPS] [W H]`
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
    let cfg = match mode {
        "fast" => SiftConfig::fast(),
        // The fast mode with OpenCV's every-pixel descriptor window.
        "fast-dense" => SiftConfig::fast().with_descriptor_stride(1),
        _ => SiftConfig::default(),
    };
    let mut s = Sift::new(cfg.with_max_features(n)).unwrap();
    let (mut k, mut d) = (Vec::new(), Vec::new());
    let mut times = Vec::new();
    let mut cpu = Vec::new();
    for _ in 0..reps {
        let (t, c) = (Instant::now(), cpu_ns());
        s.detect_and_compute(view, &mut k, &mut d).unwrap();
        times.push(t.elapsed().as_secs_f64() * 1e3);
        cpu.push((cpu_ns() - c) as f64 * 1e-6);
    }
    times.sort_by(f64::total_cmp);
    // On some kernels schedstat advances in scheduler ticks (4 ms here): only the mean over
    // many frames is meaningful.
    let cpu_mean = cpu.iter().sum::<f64>() / reps as f64;
    println!(
        "{mode} n={n} {w}x{h}: wall min {:.2} ms, median {:.2} ms; on-CPU mean {:.2} ms over {reps} frames; {} keypoints",
        times[0],
        times[reps / 2],
        cpu_mean,
        k.len()
    );
}

/// Nanoseconds this thread has spent on a CPU (Linux `/proc/thread-self/schedstat`), so that
/// a loaded machine's waiting time is left out; 0 elsewhere.
fn cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}
