//! Fusion of k candidates (the paper's k = 3 .. 19): circular median, DBSCAN, covariance.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use floor_pose::{FusionConfig, PositionMode, fuse};

#[path = "support/data.rs"]
mod data;

fn bench(c: &mut Criterion) {
    for k in [3usize, 19] {
        let cands = data::candidates(k);
        let cfg = FusionConfig::default();
        c.bench_function(&format!("fuse_{k}_projected"), |b| {
            b.iter(|| fuse::<32>(black_box(&cands), &cfg))
        });
        let paper = FusionConfig {
            mode: PositionMode::Neighbour,
            eps_m: 0.02,
            min_points: 2,
        };
        c.bench_function(&format!("fuse_{k}_neighbour"), |b| {
            b.iter(|| fuse::<32>(black_box(&cands), &paper))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
