//! Brute-force matching of 256 x 256 descriptors (goal: at most 0.3 ms on one core).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use floor_pose::{MatchConfig, match_descriptors};

#[path = "support/data.rs"]
mod data;

fn bench(c: &mut Criterion) {
    let (query, train) = data::descriptors();
    c.bench_function("match_256x256_ratio_mutual", |b| {
        b.iter(|| {
            match_descriptors::<256>(
                black_box(&query),
                black_box(&train),
                &MatchConfig::default(),
            )
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
