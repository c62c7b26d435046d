//! Graph -> pose on a map of 47 x 47 = 2209 images (about the paper's 2232 per square metre):
//! the Localizer with k = 3 and the paper's baseline, in the same run.
#![allow(missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use common::*;
use criterion::{Criterion, criterion_group, criterion_main};
use floor_db::Map;
use floor_gcn::Weights;
use floor_graph::Graph;
use floor_localize::{BaselineLocalizer, Config, Localizer, Scratch};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;
use std::hint::black_box;

/// The paper's node count.
const NODES: usize = 256;

fn bench(c: &mut Criterion) {
    let mut rng = Pcg64::seed_from_u64(1);
    // 1 m^2 of floor at ~34 000 features per m^2, mapped every 2.1 cm.
    let floor = square_floor(&mut rng, 1.0, 40_000);
    let weights = weights_file(2);
    let (map, _) = map_file::<NODES>(&floor, &weights, 47, 1.0 / 46.0, [0.0; 3], &mut rng, |_| {});
    let w = Weights::parse(&weights).unwrap();
    let m = Map::parse(&map).unwrap();
    eprintln!("map: {} images, {} bytes", m.len(), map.len());
    // Embedding kNN without re-ranking: the paper's pipeline, as in the earlier figures.
    let localizer = Localizer::new(
        w,
        m,
        Config {
            rerank: None,
            ..Config::default()
        },
    )
    .unwrap();
    let baseline = BaselineLocalizer::new(m, Config::default()).unwrap();
    let queries: Vec<Box<Graph<NODES>>> = (0..16)
        .map(|_| {
            let pose = [unit(&mut rng), unit(&mut rng), unit(&mut rng) * 6.0 - 3.0];
            let (kps, descs) = floor.view(&CAMERA, pose, 0.05, NODES, &mut rng);
            Box::new(Graph::<NODES>::from_features(IMAGE, &kps, &descs).unwrap())
        })
        .collect();
    let mut scratch = Box::new(Scratch::<NODES>::new());
    let mut group = c.benchmark_group(format!("graph_to_pose/N={NODES}/k=3/map=2209"));
    let mut i = 0;
    group.bench_function("localizer", |b| {
        b.iter(|| {
            i = (i + 1) % queries.len();
            localizer
                .locate(black_box(queries[i].view()), &mut *scratch, &mut rng)
                .unwrap()
        })
    });
    group.sample_size(10);
    group.bench_function("baseline", |b| {
        b.iter(|| {
            i = (i + 1) % queries.len();
            baseline
                .locate(black_box(queries[i].view()), &mut *scratch, &mut rng)
                .unwrap()
        })
    });
    group.finish();
}

criterion_group!(locate, bench);
criterion_main!(locate);
