//! Exact top-k search over synthetic quantized embeddings of several map sizes.
#![allow(missing_docs)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use floor_db::{Quantization, search_exact};
use std::hint::black_box;

const DIM: usize = 16;

/// Deterministic pseudo-random codes (xorshift), no RNG crate needed.
fn codes(n: usize) -> Vec<u8> {
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    (0..n * DIM)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 56) as u8
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("search_exact/dim=16/k=3");
    group.sample_size(20);
    let query: Vec<f32> = (0..DIM).map(|i| (i as f32 * 0.37).sin() * 0.5).collect();
    for n in [2_232usize, 100_000, 1_000_000, 10_000_000] {
        let codes = codes(n);
        group.bench_with_input(BenchmarkId::from_parameter(n), &codes, |b, codes| {
            b.iter(|| {
                search_exact(
                    black_box(codes),
                    DIM,
                    Quantization::SymmetricI8,
                    1.0 / 127.0,
                    &query,
                    3,
                )
                .unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(search, bench);
criterion_main!(search);
