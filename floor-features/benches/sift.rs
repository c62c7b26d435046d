//! Single-thread SIFT timings, nfeatures 256, on the procedural floor texture of the `eval`
//! example (seed 2024) rendered at 808x608 and 404x304, in both modes.
#![allow(missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use floor_features::{ImageView, Sift, SiftConfig};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("sift");
    group.sample_size(20);
    for (w, h) in [(808usize, 608usize), (404, 304)] {
        let scene = common::Scene::for_image(2024, w, h);
        let img = common::render(
            &scene,
            &common::Warp::identity(w, h),
            w,
            h,
            3,
            &Default::default(),
        );
        for (mode, config) in [
            ("fast", SiftConfig::fast()),
            ("upsample", SiftConfig::default()),
        ] {
            let mut sift = Sift::new(config.with_max_features(256)).unwrap();
            let (mut k, mut d) = (Vec::new(), Vec::new());
            let view = ImageView::packed(&img, w as u32, h as u32).unwrap();
            group.bench_function(format!("{mode}/{w}x{h}"), |b| {
                b.iter(|| {
                    sift.detect_and_compute(black_box(view), &mut k, &mut d)
                        .unwrap();
                    black_box(k.len())
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
