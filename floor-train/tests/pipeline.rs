//! Feature cache, the footprint overlap and a whole (tiny) training run, twice for reproducibility.

mod common;

use std::path::PathBuf;

use floor_features::SiftConfig;
use floor_io::{Camera, Dataset, Pose2};
use floor_train::TrainOptions;
use floor_train::features::FeatureCache;

fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("floor-train-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The footprint overlap training and evaluation use is floor-io's exact one: at these poses
/// it gives the areas themselves (the sampled 16 x 12 estimate this test used to check was
/// only within 0.05 of them).
#[test]
fn footprint_overlap() {
    let camera = Camera::ideal(404, 304, 0.00027);
    let p = Pose2::new(0.1, 0.1, 0.3);
    assert!((camera.overlap(&p, &p) - 1.0).abs() < 1e-12);
    assert_eq!(camera.overlap(&p, &Pose2::new(0.5, 0.1, 0.3)), 0.0);
    // Same centre, a quarter turn: the 304 x 304 square in common, 304 / 404 of the image.
    let q = Pose2::new(0.1, 0.1, 0.3 + core::f64::consts::FRAC_PI_2);
    let o = camera.overlap(&p, &q);
    assert!((o - 304.0 / 404.0).abs() < 1e-9, "{o}");
    // Half a width to the side along +u: half the image.
    let (s, c) = 0.3f64.sin_cos();
    let shift = 0.5 * 404.0 * 0.00027;
    let r = Pose2::new(0.1 + c * shift, 0.1 + s * shift, 0.3);
    let o = camera.overlap(&p, &r);
    assert!((o - 0.5).abs() < 1e-9, "{o}");
}

#[test]
fn cache_then_train_reproducibly() {
    let dir = scratch_dir("train");
    let data = dir.join("floor");
    common::tiny_floor(&data, 5);
    let cache_dir = dir.join("cache");

    // The cache: the first load computes, the second reads the same features.
    let cache = FeatureCache::new(&cache_dir, SiftConfig::fast());
    let map = Dataset::open_map(data.join("map")).unwrap();
    let (first, fresh) = cache.load(&map).unwrap();
    assert_eq!(fresh, map.len());
    let (second, fresh) = cache.load(&map).unwrap();
    assert_eq!(fresh, 0);
    assert_eq!(first, second);
    assert!(first.iter().all(|f| f.keypoints.len() >= 3));
    let queries = Dataset::open(data.join("query")).unwrap();
    assert_eq!(cache.load(&queries).unwrap().1, queries.len());
    // Another configuration is another cache file.
    let other = FeatureCache::new(&cache_dir, SiftConfig::default());
    assert_ne!(other.file_for(map.root()), cache.file_for(map.root()));

    let run = |name: &str| {
        let out = dir.join(name);
        let options = TrainOptions {
            train_queries: 0..6,
            val_queries: 6..12,
            cache: Some(cache_dir.clone()),
            nodes: 32,
            widths: vec![8, 4],
            epochs: 3,
            curriculum: vec![1, 1],
            batch: 8,
            rotate: 0.5,
            dropout: 0.1,
            quiet: true,
            ..TrainOptions::new(vec![data.clone()], out.clone())
        };
        let summary = floor_train::run(&options).unwrap();
        assert_eq!(summary.computed_features, 0, "features come from the cache");
        assert!(summary.anchors > 0);
        let log: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&summary.log).unwrap()).unwrap();
        assert_eq!(log["epochs"].as_array().unwrap().len(), summary.epochs);
        std::fs::read(&out).unwrap()
    };
    let a = run("a.fgcn");
    let b = run("b.fgcn");
    assert_eq!(a, b, "same seed, same model");
    let weights = floor_gcn::Weights::parse(&a).unwrap();
    assert_eq!(weights.config().embedding_len(), 4);
    let _ = std::fs::remove_dir_all(&dir);
}
