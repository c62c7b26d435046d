//! `embed` with the default widths (128 -> 64 -> 32 -> 16, attention, softmax) on full graphs
//! of N = 64..512 keypoints, plus the share of the time spent in floor-graph's propagation.
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use floor_gcn::{Scratch, Weights, embed};
use floor_graph::{EdgeWeight, NormalizedAdjacency};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;
use std::hint::black_box;

#[path = "support/data.rs"]
mod data;

use data::{graph, unit, weights_file};

fn bench_n<const N: usize>(c: &mut Criterion, name: &str, edge: EdgeWeight) {
    let mut rng = Pcg64::seed_from_u64(N as u64);
    let g = graph::<N>(&mut rng);
    let bytes = weights_file(edge, &mut rng);
    let weights = Weights::parse(&bytes).unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    c.bench_with_input(BenchmarkId::new(name, N), &N, |b, _| {
        b.iter(|| embed(black_box(&weights), black_box(g.view()), &mut scratch).unwrap())
    });
}

/// What floor-graph's part costs: building `Â` and applying it at the three layer widths.
fn bench_propagation<const N: usize>(c: &mut Criterion, edge: EdgeWeight) {
    let mut rng = Pcg64::seed_from_u64(N as u64);
    let g = graph::<N>(&mut rng);
    let mut buffer = vec![0.0f32; NormalizedAdjacency::FLOATS_PER_NODE * N];
    let input: Vec<f32> = (0..N * 64).map(|_| unit(&mut rng)).collect();
    let mut output = vec![0.0f32; N * 64];
    c.bench_with_input(BenchmarkId::new("propagation_gaussian", N), &N, |b, _| {
        b.iter(|| {
            let mut adj = NormalizedAdjacency::new(black_box(g.view()), edge, &mut buffer).unwrap();
            for cols in [64, 32, 16] {
                adj.apply(&input, &mut output, cols, 64).unwrap();
            }
            black_box(&output);
        })
    });
    c.bench_with_input(BenchmarkId::new("adjacency_new_gaussian", N), &N, |b, _| {
        b.iter(|| {
            NormalizedAdjacency::new(black_box(g.view()), edge, &mut buffer)
                .map(|a| a.len())
                .unwrap()
        })
    });
    let mut adj = NormalizedAdjacency::new(g.view(), edge, &mut buffer).unwrap();
    for cols in [64, 16] {
        let name = format!("apply_gaussian_cols{cols}");
        c.bench_with_input(BenchmarkId::new(name, N), &N, |b, _| {
            b.iter(|| {
                adj.apply(black_box(&input), &mut output, cols, 64).unwrap();
                black_box(&output);
            })
        });
    }
}

fn embed_benches(c: &mut Criterion) {
    let gaussian = EdgeWeight::Gaussian { sigma: 0.1 };
    bench_n::<64>(c, "embed_gaussian", gaussian);
    bench_n::<128>(c, "embed_gaussian", gaussian);
    bench_n::<256>(c, "embed_gaussian", gaussian);
    bench_n::<512>(c, "embed_gaussian", gaussian);
    bench_n::<256>(c, "embed_distance", EdgeWeight::Distance);
    bench_propagation::<256>(c, gaussian);
}

criterion_group!(benches, embed_benches);
criterion_main!(benches);
