//! Building the normalised adjacency and applying it, per edge-weight function and graph size.
#![allow(missing_docs)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use floor_graph::{Descriptor, EdgeWeight, Graph, ImageSize, Keypoint, NormalizedAdjacency};
use std::hint::black_box;

const IMAGE: ImageSize = ImageSize::new(808, 608);

/// A deterministic spread of keypoints (a low-discrepancy sequence, no RNG needed).
fn keypoints(n: usize) -> Vec<Keypoint> {
    (0..n)
        .map(|i| {
            let f = i as f32;
            let x = (f * 0.618_034).fract() * 807.0;
            let y = (f * 0.754_877_7).fract() * 607.0;
            Keypoint::at(x, y, 1.0 + (f * 0.569_840_3).fract())
        })
        .collect()
}

fn bench_size<const N: usize>(c: &mut Criterion) {
    let kps = keypoints(N);
    let graph = Graph::<N>::from_features(IMAGE, &kps, &vec![Descriptor::ZERO; N]).unwrap();
    let weights = [
        ("distance", EdgeWeight::Distance),
        ("gaussian", EdgeWeight::Gaussian { sigma: 0.1 }),
        ("knn16", EdgeWeight::Knn { k: 16, sigma: 0.1 }),
    ];
    let mut group = c.benchmark_group(format!("adjacency/N={N}"));
    let mut buffer = vec![0.0f32; NormalizedAdjacency::FLOATS_PER_NODE * N];
    for (name, weight) in weights {
        group.bench_function(BenchmarkId::new("new", name), |b| {
            b.iter(|| {
                NormalizedAdjacency::new(black_box(graph.view()), weight, &mut buffer)
                    .map(|a| a.len())
                    .unwrap()
            })
        });
        let mut adj = NormalizedAdjacency::new(graph.view(), weight, &mut buffer).unwrap();
        for cols in [16usize, 64] {
            let x = vec![0.5f32; N * cols];
            let mut y = vec![0.0f32; N * cols];
            group.bench_function(BenchmarkId::new(format!("apply/cols={cols}"), name), |b| {
                b.iter(|| adj.apply(black_box(&x), &mut y, cols, cols).unwrap())
            });
        }
    }
    let gaussian = EdgeWeight::Gaussian { sigma: 0.1 };
    let adj = NormalizedAdjacency::new(graph.view(), gaussian, &mut buffer).unwrap();
    let mut dense = vec![0.0f32; N * N];
    adj.fill_dense(&mut dense).unwrap();
    let x = vec![0.5f32; N * 64];
    let mut y = vec![0.0f32; N * 64];
    group.bench_function("apply_dense/cols=64", |b| {
        b.iter(|| {
            adj.apply_dense(&dense, black_box(&x), &mut y, 64, 64)
                .unwrap()
        })
    });
    group.bench_function("graph_from_features/from_1000", |b| {
        let many = keypoints(1000);
        let descs = vec![Descriptor::ZERO; 1000];
        b.iter(|| Graph::<N>::from_features(IMAGE, black_box(&many), &descs).unwrap())
    });
    group.finish();
}

fn benches(c: &mut Criterion) {
    bench_size::<64>(c);
    bench_size::<256>(c);
}

criterion_group!(adjacency, benches);
criterion_main!(adjacency);
