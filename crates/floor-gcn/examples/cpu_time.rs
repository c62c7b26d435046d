//! Process CPU time per `embed` call (user + system, from /proc/self/stat), which unlike
//! criterion's wall-clock figures does not grow when other processes share the cores.
//! `cargo run --release -p floor-gcn --example cpu_time`
#![allow(missing_docs, clippy::unwrap_used)]

use floor_gcn::{ModelConfig, Scratch, Weights, WeightsRepr, embed, init_glorot};
use floor_graph::{Descriptor, EdgeWeight, Graph, ImageSize, Keypoint, NormalizedAdjacency};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg64;
use std::hint::black_box;

fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap();
    let after = &stat[stat.rfind(')').unwrap() + 2..];
    let f: Vec<&str> = after.split_whitespace().collect();
    // Fields 14 and 15 (utime, stime) are 12 and 13 after the command name; clock ticks.
    let ticks: f64 = f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap();
    ticks / 100.0
}

fn unit(rng: &mut Pcg64) -> f32 {
    (rng.next_u32() >> 8) as f32 / 16_777_216.0
}

fn run<const N: usize>(edge: EdgeWeight, iterations: usize) {
    let mut rng = Pcg64::seed_from_u64(N as u64);
    let kps: Vec<Keypoint> = (0..N)
        .map(|_| {
            Keypoint::at(
                unit(&mut rng) * 807.0,
                unit(&mut rng) * 607.0,
                unit(&mut rng),
            )
        })
        .collect();
    let descs: Vec<Descriptor> = (0..N)
        .map(|_| {
            let mut d = [0u8; 128];
            for b in &mut d {
                if unit(&mut rng) > 0.4 {
                    *b = (rng.next_u32() % 161) as u8;
                }
            }
            Descriptor(d)
        })
        .collect();
    let g = Box::new(Graph::<N>::from_features(ImageSize::new(808, 608), &kps, &descs).unwrap());
    let mut config = ModelConfig::paper();
    config.edge_weight = edge;
    let mut t = vec![0.0; config.tensor_len().unwrap()];
    init_glorot(&config, &mut rng, &mut t).unwrap();
    let repr = WeightsRepr::new(config, &t);
    let mut bytes = vec![0u8; repr.buffer_len().unwrap()];
    repr.emit(&mut bytes).unwrap();
    let w = Weights::parse(&bytes).unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    let mut input = vec![0.0f32; N * 64];
    for v in &mut input {
        *v = unit(&mut rng);
    }
    let mut output = vec![0.0f32; N * 64];

    let t0 = cpu_seconds();
    for _ in 0..iterations {
        black_box(embed(black_box(&w), black_box(&g), &mut scratch).unwrap());
    }
    let t1 = cpu_seconds();
    for _ in 0..iterations {
        let adj = NormalizedAdjacency::new(black_box(&g), edge).unwrap();
        for cols in [64, 32, 16] {
            adj.apply(&input, &mut output, cols, 64).unwrap();
        }
        black_box(&output);
    }
    let t2 = cpu_seconds();
    let mut dense = vec![0.0f32; N * N];
    for _ in 0..iterations {
        let adj = NormalizedAdjacency::new(black_box(&g), edge).unwrap();
        adj.fill_dense(&mut dense).unwrap();
        for cols in [64, 32, 16] {
            adj.apply_dense(&dense, &input, &mut output, cols, 64)
                .unwrap();
        }
        black_box(&output);
    }
    let t3 = cpu_seconds();
    for _ in 0..iterations {
        let adj = NormalizedAdjacency::new(black_box(&g), edge).unwrap();
        adj.fill_dense(&mut dense).unwrap();
        for cols in [64, 32, 16] {
            blocked_dense::<N>(&dense, &input, &mut output, cols, 64);
        }
        black_box(&output);
    }
    let t4 = cpu_seconds();
    for _ in 0..iterations {
        black_box(NormalizedAdjacency::new(black_box(&g), edge).unwrap());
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
