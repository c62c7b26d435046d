//! CPU time per call of `embed` and its propagation at N = 256, from this thread's scheduler
//! statistics (`/proc/thread-self/schedstat`, Linux; floor-bench-support's harness). On a shared, loaded machine criterion's
//! wall-clock figures include the time spent waiting for a core; these do not. Each figure is
//! the median over 9 rounds of at least 0.5 s CPU each.
//! `cargo bench -p floor-gcn --bench cpu_time`
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;

use floor_bench_support::{benching, median_cpu_ns};
use floor_gcn::{Scratch, Weights, embed};
use floor_graph::{EdgeWeight, NormalizedAdjacency};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

#[path = "support/data.rs"]
mod data;

const N: usize = 256;

fn main() {
    // `cargo test --benches` only checks that it runs.
    if !benching() {
        return;
    }
    let gaussian = EdgeWeight::Gaussian { sigma: 0.1 };
    for (name, edge) in [
        ("embed_gaussian_256", gaussian),
        ("embed_knn8_256", EdgeWeight::Knn { k: 8, sigma: 0.1 }),
        ("embed_distance_256", EdgeWeight::Distance),
    ] {
        let mut rng = Pcg64::seed_from_u64(N as u64);
        let g = data::graph::<N>(&mut rng);
        let bytes = data::weights_file(edge, &mut rng);
        let weights = Weights::parse(&bytes).unwrap();
        let mut scratch = Box::new(Scratch::<N>::new());
        median_cpu_ns(name, || {
            black_box(embed(black_box(&weights), black_box(g.view()), &mut scratch).unwrap());
        });
    }
    let mut rng = Pcg64::seed_from_u64(N as u64);
    let g = data::graph::<N>(&mut rng);
    let mut buffer = vec![0.0f32; NormalizedAdjacency::FLOATS_PER_NODE * N];
    let input: Vec<f32> = (0..N * 64).map(|_| data::unit(&mut rng)).collect();
    let mut output = vec![0.0f32; N * 64];
    median_cpu_ns("propagation_gaussian_256", || {
        let mut adj = NormalizedAdjacency::new(black_box(g.view()), gaussian, &mut buffer).unwrap();
        for cols in [64, 32, 16] {
            adj.apply(&input, &mut output, cols, 64).unwrap();
        }
        black_box(&output);
    });
    median_cpu_ns("adjacency_new_gaussian_256", || {
        black_box(NormalizedAdjacency::new(black_box(g.view()), gaussian, &mut buffer).unwrap());
    });
    let mut adj = NormalizedAdjacency::new(g.view(), gaussian, &mut buffer).unwrap();
    median_cpu_ns("apply_gaussian_cols64_256", || {
        adj.apply(black_box(&input), &mut output, 64, 64).unwrap();
        black_box(&output);
    });
}
