//! The landmark localizer per frame after SIFT on generated floors of 1 and 25 m^2 (from the
//! committed statistics): kidnapped with the default global search and with the exhaustive
//! consensus over every voter, and tracked, in the same run. The scale benchmark proper (up
//! to 2 500 m^2, success and memory) is `scripts/landmark-scale.sh`.
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use floor_db::Map;
use floor_graph::{ImageSize, Pose2};
use floor_localize::{
    Config, Consensus, Frame, LandmarkConfig, LandmarkLocalizer, LandmarkScratch, Prediction,
};
use floor_scale::{QueryModel, Stats, map_file};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

fn bench(c: &mut Criterion) {
    let stats: Stats = serde_json::from_str(include_str!("../data/epoxy-stats.json")).unwrap();
    let exhaustive = LandmarkConfig {
        consensus: Consensus::Exhaustive,
        stop_at: 0,
        ..LandmarkConfig::default()
    };
    for area in [1.0f64, 25.0] {
        let side = area.sqrt();
        let bytes = map_file(&stats, side, 1).unwrap();
        let map = Map::parse(&bytes).unwrap();
        let landmarks = *map.landmarks().unwrap();
        let model = QueryModel::new(&stats).unwrap();
        let mut rng = Pcg64::seed_from_u64(2);
        let queries: Vec<_> = (0..32)
            .map(|_| model.query(&landmarks, side, &mut rng))
            .collect();
        let camera = map.camera();
        let image = ImageSize::new(camera.width, camera.height);
        let mut scratch = Box::new(LandmarkScratch::new());
        let mut group = c.benchmark_group(format!("landmarks/{area}m2"));
        for (name, config) in [
            ("locate", LandmarkConfig::default()),
            ("locate_exhaustive", exhaustive),
        ] {
            let localizer = LandmarkLocalizer::new(map, Config::default(), config).unwrap();
            let mut i = 0;
            group.bench_function(name, |b| {
                b.iter(|| {
                    i = (i + 1) % queries.len();
                    let q = &queries[i];
                    let frame = Frame {
                        image,
                        keypoints: &q.keypoints,
                        descriptors: &q.descriptors,
                    };
                    localizer
                        .locate(black_box(&frame), &mut scratch, &mut rng)
                        .unwrap()
                })
            });
        }
        let localizer =
            LandmarkLocalizer::new(map, Config::default(), LandmarkConfig::default()).unwrap();
        let mut i = 0;
        group.bench_function("track", |b| {
            b.iter(|| {
                i = (i + 1) % queries.len();
                let q = &queries[i];
                let frame = Frame {
                    image,
                    keypoints: &q.keypoints,
                    descriptors: &q.descriptors,
                };
                let prediction = Prediction {
                    camera_pose: Pose2::new(
                        q.pose.x + 0.0005,
                        q.pose.y - 0.0003,
                        q.pose.yaw + 0.008,
                    ),
                    position_m: 0.002,
                    yaw_rad: 0.035,
                };
                localizer
                    .track(black_box(&frame), &prediction, &mut scratch, &mut rng)
                    .unwrap()
            })
        });
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
