//! Fusion of k candidates (the paper's k = 3 .. 19): circular median, DBSCAN, covariance.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};

#[path = "support/cpu_time.rs"]
mod cpu_time;
use cpu_time::CpuTime;
use floor_pose::{Candidate, FusionConfig, PositionMode, fuse};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg64;

fn uniform(rng: &mut Pcg64, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

fn candidates(k: usize) -> Vec<Candidate> {
    let mut rng = Pcg64::seed_from_u64(k as u64);
    (0..k)
        .map(|i| {
            // One in four is an outlier far away.
            let off = if i % 4 == 3 { 0.5 } else { 0.0 };
            Candidate {
                yaw: 3.1 + uniform(&mut rng, -0.01, 0.01),
                neighbour_position: [
                    1.0 + uniform(&mut rng, -0.01, 0.01) + off,
                    2.0 + uniform(&mut rng, -0.01, 0.01),
                ],
                projected_position: [
                    1.0 + uniform(&mut rng, -1e-5, 1e-5) + off,
                    2.0 + uniform(&mut rng, -1e-5, 1e-5),
                ],
                inliers: 50 + i,
                position_variance: 1e-12,
                yaw_variance: 1e-8,
            }
        })
        .collect()
}

fn bench(c: &mut Criterion<CpuTime>) {
    for k in [3usize, 19] {
        let cands = candidates(k);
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

criterion_group! {
    name = benches;
    config = cpu_time::criterion();
    targets = bench
}
criterion_main!(benches);
