//! `embed` with the default widths (128 -> 64 -> 32 -> 16, attention, softmax) on full graphs
//! of N = 64..512 keypoints, plus the share of the time spent in floor-graph's propagation.
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use floor_gcn::{ModelConfig, Scratch, Weights, WeightsRepr, embed, init_glorot};
use floor_graph::{Descriptor, EdgeWeight, Graph, ImageSize, Keypoint, NormalizedAdjacency};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg64;
use std::hint::black_box;

const IMAGE: ImageSize = ImageSize::new(808, 608);

fn unit(rng: &mut Pcg64) -> f32 {
    (rng.next_u32() >> 8) as f32 / 16_777_216.0
}

fn graph<const N: usize>(rng: &mut Pcg64) -> Box<Graph<N>> {
    let kps: Vec<Keypoint> = (0..N)
        .map(|_| Keypoint::at(unit(rng) * 807.0, unit(rng) * 607.0, unit(rng)))
        .collect();
    let descs: Vec<Descriptor> = (0..N)
        .map(|_| {
            let mut d = [0u8; 128];
            for b in &mut d {
                if unit(rng) > 0.4 {
                    *b = (rng.next_u32() % 161) as u8;
                }
            }
            Descriptor(d)
        })
        .collect();
    Box::new(Graph::from_features(IMAGE, &kps, &descs).unwrap())
}

fn weights_file(edge: EdgeWeight, rng: &mut Pcg64) -> Vec<u8> {
    let mut config = ModelConfig::paper();
    config.edge_weight = edge;
    let mut t = vec![0.0; config.tensor_len().unwrap()];
    init_glorot(&config, rng, &mut t).unwrap();
    let repr = WeightsRepr::new(config, &t);
    let mut buf = vec![0u8; repr.buffer_len().unwrap()];
    repr.emit(&mut buf).unwrap();
    buf
}

fn bench_n<const N: usize>(c: &mut Criterion, name: &str, edge: EdgeWeight) {
    let mut rng = Pcg64::seed_from_u64(N as u64);
    let g = graph::<N>(&mut rng);
    let bytes = weights_file(edge, &mut rng);
    let weights = Weights::parse(&bytes).unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    c.bench_with_input(BenchmarkId::new(name, N), &N, |b, _| {
        b.iter(|| embed(black_box(&weights), black_box(&g), &mut scratch).unwrap())
    });
}

/// What floor-graph's part costs: building `Â` and applying it at the three layer widths.
fn bench_propagation<const N: usize>(c: &mut Criterion, edge: EdgeWeight) {
    let mut rng = Pcg64::seed_from_u64(N as u64);
    let g = graph::<N>(&mut rng);
    let input: Vec<f32> = (0..N * 64).map(|_| unit(&mut rng)).collect();
    let mut output = vec![0.0f32; N * 64];
    c.bench_with_input(BenchmarkId::new("propagation_gaussian", N), &N, |b, _| {
        b.iter(|| {
            let adj = NormalizedAdjacency::new(black_box(&g), edge).unwrap();
            for cols in [64, 32, 16] {
                adj.apply(&input, &mut output, cols, 64).unwrap();
            }
            black_box(&output);
        })
    });
    c.bench_with_input(BenchmarkId::new("adjacency_new_gaussian", N), &N, |b, _| {
        b.iter(|| NormalizedAdjacency::new(black_box(&g), edge).unwrap())
    });
    let adj = NormalizedAdjacency::new(&g, edge).unwrap();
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
