//! Brute-force matching of 256 x 256 descriptors (goal: at most 0.3 ms on one core).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};

#[path = "support/cpu_time.rs"]
mod cpu_time;
use cpu_time::CpuTime;
use floor_graph::{DESCRIPTOR_LEN, Descriptor};
use floor_pose::{MatchConfig, match_descriptors};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg64;

fn descriptors(seed: u64) -> (Vec<Descriptor>, Vec<Descriptor>) {
    let mut rng = Pcg64::seed_from_u64(seed);
    let train: Vec<Descriptor> = (0..256)
        .map(|_| {
            let mut d = [0u8; DESCRIPTOR_LEN];
            rng.fill_bytes(&mut d);
            Descriptor(d)
        })
        .collect();
    // Half the query are noisy copies of train descriptors, half unrelated.
    let query = (0..256)
        .map(|i| {
            let mut d = [0u8; DESCRIPTOR_LEN];
            rng.fill_bytes(&mut d);
            if i % 2 == 0 {
                d = train[(i * 7) % 256].0;
                for b in d.iter_mut() {
                    *b = b.saturating_add((rng.next_u32() % 8) as u8);
                }
            }
            Descriptor(d)
        })
        .collect();
    (query, train)
}

fn bench(c: &mut Criterion<CpuTime>) {
    let (query, train) = descriptors(1);
    c.bench_function("match_256x256_ratio_mutual", |b| {
        b.iter(|| {
            match_descriptors::<256>(
                black_box(&query),
                black_box(&train),
                &MatchConfig::default(),
            )
        })
    });
    let plain = MatchConfig {
        ratio: 1.0,
        mutual: false,
        max_distance_squared: u32::MAX,
    };
    c.bench_function("match_256x256_nearest_only", |b| {
        b.iter(|| match_descriptors::<256>(black_box(&query), black_box(&train), &plain))
    });
}

criterion_group! {
    name = benches;
    config = cpu_time::criterion();
    targets = bench
}
criterion_main!(benches);
