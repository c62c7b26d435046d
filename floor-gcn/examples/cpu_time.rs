//! This thread's CPU time per `embed` call (floor-bench-support's scheduler statistics),
//! which unlike criterion's wall-clock figures does not grow when other processes share the
//! cores; the graph and weights are the benches' workloads.
//! `cargo run --release -p floor-gcn --example cpu_time`
#![allow(missing_docs, clippy::unwrap_used)]

use floor_bench_support::thread_cpu_ns;
use floor_gcn::{Scratch, Weights, embed};
use floor_graph::{EdgeWeight, NormalizedAdjacency};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;
use std::hint::black_box;

#[path = "../benches/support/data.rs"]
mod data;

fn cpu_seconds() -> f64 {
    thread_cpu_ns().expect("/proc/thread-self/schedstat") as f64 * 1e-9
}

fn run<const N: usize>(edge: EdgeWeight, iterations: usize) {
    let mut rng = Pcg64::seed_from_u64(N as u64);
    let g = data::graph::<N>(&mut rng);
    let mut buffer = vec![0.0f32; NormalizedAdjacency::FLOATS_PER_NODE * N];
    let bytes = data::weights_file(edge, &mut rng);
    let w = Weights::parse(&bytes).unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    let input: Vec<f32> = (0..N * 64).map(|_| data::unit(&mut rng)).collect();
    let mut output = vec![0.0f32; N * 64];

    let t0 = cpu_seconds();
    for _ in 0..iterations {
        black_box(embed(black_box(&w), black_box(g.view()), &mut scratch).unwrap());
    }
    let t1 = cpu_seconds();
    for _ in 0..iterations {
        let mut adj = NormalizedAdjacency::new(black_box(g.view()), edge, &mut buffer).unwrap();
        for cols in [64, 32, 16] {
            adj.apply(&input, &mut output, cols, 64).unwrap();
        }
        black_box(&output);
    }
    let t2 = cpu_seconds();
    let mut dense = vec![0.0f32; N * N];
    for _ in 0..iterations {
        let adj = NormalizedAdjacency::new(black_box(g.view()), edge, &mut buffer).unwrap();
        adj.fill_dense(&mut dense).unwrap();
        for cols in [64, 32, 16] {
            adj.apply_dense(&dense, &input, &mut output, cols, 64)
                .unwrap();
        }
        black_box(&output);
    }
    let t3 = cpu_seconds();
    for _ in 0..iterations {
        let adj = NormalizedAdjacency::new(black_box(g.view()), edge, &mut buffer).unwrap();
        adj.fill_dense(&mut dense).unwrap();
        for cols in [64, 32, 16] {
            blocked_dense::<N>(&dense, &input, &mut output, cols, 64);
        }
        black_box(&output);
    }
    let t4 = cpu_seconds();
    for _ in 0..iterations {
        black_box(NormalizedAdjacency::new(black_box(g.view()), edge, &mut buffer).unwrap());
    }
    let t5 = cpu_seconds();
    println!(
        "  NormalizedAdjacency::new alone: {:.0} us",
        (t5 - t4) / iterations as f64 * 1e6
    );
    println!(
        "  prototype 4-row x 16-column register blocking on the dense Â: {:.0} us",
        (t4 - t3) / iterations as f64 * 1e6
    );
    let per = |s: f64| s / iterations as f64 * 1e6;
    println!(
        "N={N} {edge:?}: embed {:.0} us CPU, of which propagation (new + 3 applies) {:.0} us; with a dense Â (new + fill + 3 apply_dense) {:.0} us",
        per(t1 - t0),
        per(t2 - t1),
        per(t3 - t2),
    );
}

/// Prototype: 4 output rows x 16 columns of accumulators, each input segment loaded once per
/// 4 rows.
fn blocked_dense<const N: usize>(
    dense: &[f32],
    input: &[f32],
    output: &mut [f32],
    cols: usize,
    stride: usize,
) {
    for i0 in (0..N).step_by(4) {
        let mut c0 = 0;
        while c0 + 16 <= cols {
            let mut acc = [[0.0f32; 16]; 4];
            let rows: [&[f32]; 4] =
                core::array::from_fn(|r| &dense[(i0 + r) * N..(i0 + r + 1) * N]);
            for j in 0..N {
                let x: &[f32; 16] = input[j * stride + c0..j * stride + c0 + 16]
                    .try_into()
                    .unwrap();
                for r in 0..4 {
                    let w = rows[r][j];
                    for k in 0..16 {
                        acc[r][k] += w * x[k];
                    }
                }
            }
            for r in 0..4 {
                output[(i0 + r) * stride + c0..(i0 + r) * stride + c0 + 16]
                    .copy_from_slice(&acc[r]);
            }
            c0 += 16;
        }
    }
}

fn main() {
    let gaussian = EdgeWeight::Gaussian { sigma: 0.1 };
    run::<64>(gaussian, 20_000);
    run::<128>(gaussian, 5_000);
    run::<256>(gaussian, 2_000);
    run::<512>(gaussian, 500);
    run::<256>(EdgeWeight::Distance, 2_000);
}
