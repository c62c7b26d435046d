//! The whole inference path on a dataset pair written by `floor synth`, before a trained
//! model exists: SIFT -> graph -> embedding (seeded, untrained weights) -> map file ->
//! localization of every query frame, with the Localizer (`--k` neighbours, default every map
//! image up to 32, so that untrained retrieval cannot miss) and the paper's baseline (k = 3).
//!
//! ```sh
//! floor synth --out /tmp/floor --area 0.15 --half --queries 40
//! cargo run --release -p floor-cli --example pipeline -- /tmp/floor [--fast] [--k 3] [--strategies]
//! ```
//!
//! `--strategies` also builds the map with a descriptor index, and compressed (PCA codes,
//! fewer keypoints), and adds rows for feature voting, re-ranking and the compressed map, with
//! recall@k (a retrieved image overlapping the query footprint by at least half) and bytes.
#![allow(missing_docs)]

use std::error::Error;
use std::time::Instant;

use floor_db::{CompressOptions, Map, MapBuilder, MapImage, Quantization, Selection, VoteOptions};
use floor_features::{ImageView, Sift, SiftConfig};
use floor_gcn::{ModelConfig, Output, Pooling, Scratch as GcnScratch, Weights, WeightsRepr};
use floor_graph::{EdgeWeight, Graph, ImageSize};
use floor_io::{Camera, Dataset, GrayImage, Pose2};
use floor_localize::{
    BaselineLocalizer, Config, FeatureVoting, Fix, Localizer, Scratch, Status, Strategy,
};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

const N: usize = 256;

fn graph(sift: &mut Sift, image: &GrayImage) -> Result<Box<Graph<N>>, Box<dyn Error>> {
    let (w, h) = image.dimensions();
    let view = ImageView::new(image.as_raw().as_slice(), w, h, w as usize)?;
    let (mut keypoints, mut descriptors) = (Vec::new(), Vec::new());
    sift.detect_and_compute(view, &mut keypoints, &mut descriptors)?;
    Ok(Box::new(Graph::from_features(
        ImageSize::new(w, h),
        &keypoints,
        &descriptors,
    )?))
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

#[derive(Default)]
struct Tally {
    position_mm: Vec<f64>,
    yaw_deg: Vec<f64>,
    failed: usize,
    seconds: Vec<f64>,
    found: usize,
}

impl Tally {
    /// Counts the frame if a neighbour sees at least half of the query footprint.
    fn recall(&mut self, fix: &Fix, truth: &Pose2, poses: &[Pose2], camera: &Camera) {
        if fix
            .neighbours
            .iter()
            .any(|&i| camera.overlap(truth, &poses[i as usize]) >= 0.5)
        {
            self.found += 1;
        }
    }

    fn add(&mut self, fix: &Fix, truth: &Pose2, seconds: f64) {
        self.seconds.push(seconds);
        if fix.status != Status::Ok {
            self.failed += 1;
            return;
        }
        let (dx, dy) = (fix.camera_pose.x - truth.x, fix.camera_pose.y - truth.y);
        self.position_mm.push(1000.0 * (dx * dx + dy * dy).sqrt());
        self.yaw_deg
            .push(floor_pose::angle_distance(fix.camera_pose.yaw, truth.yaw).to_degrees());
    }

    fn row(&mut self, name: &str, frames: usize) {
        let under_5mm = self.position_mm.iter().filter(|&&e| e < 5.0).count();
        println!(
            "| {name} | {:.4} | {:.4} | {:.4} | {:.1} % | {:.1} % | {:.2} | {:.3} |",
            median(&mut self.position_mm.clone()),
            self.position_mm.iter().copied().fold(0.0, f64::max),
            median(&mut self.yaw_deg),
            100.0 * self.failed as f64 / frames as f64,
            100.0 * under_5mm as f64 / frames as f64,
            1000.0 * median(&mut self.seconds),
            self.found as f64 / frames as f64,
        );
    }
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().collect();
    let root = args
        .get(1)
        .ok_or("usage: pipeline DATASET_ROOT [--fast] [--k K]")?;
    let fast = args.iter().any(|a| a == "--fast");
    let strategies = args.iter().any(|a| a == "--strategies");
    let k_arg = args
        .iter()
        .position(|a| a == "--k")
        .and_then(|i| args.get(i + 1))
        .map(|k| k.parse::<usize>());
    let map_set = Dataset::open_map(format!("{root}/map"))?;
    let query_set = Dataset::open(format!("{root}/query"))?;
    let mut sift = Sift::new(if fast {
        SiftConfig::fast()
    } else {
        SiftConfig::default()
    })?;

    let mut model = ModelConfig::paper();
    model.edge_weight = EdgeWeight::Gaussian { sigma: 0.1 };
    model.pooling = Pooling::Mean;
    model.output = Output::L2;
    let mut tensors = vec![0.0; model.tensor_len()?];
    floor_gcn::init_glorot(&model, &mut Pcg64::seed_from_u64(1), &mut tensors)?;
    let weights_file = WeightsRepr::new(model, &tensors).to_vec()?;
    let weights = Weights::parse(&weights_file)?;

    let camera = map_set.meta().camera;
    let info = Camera::ideal(camera.width, camera.height, camera.metres_per_pixel);
    let dim = weights.config().embedding_len();
    let mut builder = MapBuilder::new(
        info,
        weights.identity(),
        N as u16,
        dim,
        Quantization::SymmetricI8,
    )?;
    let new_builder = || {
        MapBuilder::new(
            info,
            weights.identity(),
            N as u16,
            dim,
            Quantization::SymmetricI8,
        )
    };
    let mut indexed = new_builder()?;
    indexed.vote_index(VoteOptions::default())?;
    // (code bytes, keypoints kept, descriptor index entries) per image.
    let compressions = [
        (16usize, 48usize, 16usize),
        (16, 64, 16),
        (24, 64, 16),
        (32, 96, 16),
        (16, 48, 32),
        (16, 64, 32),
    ];
    let mut compressed = Vec::new();
    for &(dims, max_keypoints, per_image) in &compressions {
        let mut b = new_builder()?;
        b.vote_index(VoteOptions {
            per_image,
            ..VoteOptions::default()
        })?;
        b.compress_keypoints(CompressOptions {
            dims,
            max_keypoints,
            selection: Selection::Strongest,
        })?;
        compressed.push(b);
    }
    let mut map_poses = Vec::new();
    let mut gcn = Box::new(GcnScratch::<N>::new());
    let started = Instant::now();
    for i in 0..map_set.len() {
        let g = graph(&mut sift, &map_set.load_image(i)?)?;
        let e = floor_gcn::embed(&weights, g.view(), &mut gcn)?;
        let p = map_set.camera_pose(i).ok_or("map frame without pose")?;
        let image = MapImage {
            pose: [p.x, p.y, p.yaw],
            embedding: e.as_slice(),
            keypoints: g.keypoints(),
            descriptors: g.descriptors(),
        };
        builder.add(&image)?;
        map_poses.push(p);
        if strategies {
            indexed.add(&image)?;
            for b in &mut compressed {
                b.add(&image)?;
            }
        }
    }
    let map_file = builder.build()?;
    let map = Map::parse(&map_file)?;
    eprintln!(
        "map: {} images in {:.1} s, {} bytes ({} per image)",
        map.len(),
        started.elapsed().as_secs_f64(),
        map_file.len(),
        map_file.len() / map.len().max(1)
    );

    let k = match k_arg {
        Some(k) => k?,
        None => map.len().min(floor_localize::MAX_NEIGHBOURS),
    };
    let localizer = Localizer::new(
        weights,
        map,
        Config {
            k,
            // The paper's pipeline: embedding kNN, no re-ranking (the map has no index).
            rerank: None,
            ..Config::default()
        },
    )?;
    let baseline = BaselineLocalizer::new(map, Config::default())?;
    // The extra maps and their localizers (only with --strategies).
    let mut extra_files: Vec<(String, Vec<u8>)> = Vec::new();
    if strategies {
        extra_files.push(("full keypoints + descriptor index".into(), indexed.build()?));
        for (b, &(dims, kp, entries)) in compressed.iter().zip(&compressions) {
            extra_files.push((
                format!("compressed: {kp} keypoints x {dims}-byte codes, {entries} index entries"),
                b.build()?,
            ));
        }
    }
    let mut extra: Vec<(String, Localizer<'_>, Tally)> = Vec::new();
    for (name, file) in &extra_files {
        let m = Map::parse(file)?;
        let per = file.len() as f64 / m.len() as f64;
        println!(
            "map {name}: {} bytes, {per:.0} bytes per image, {:.2} MB/m^2 at 2232 images/m^2",
            file.len(),
            per * 2232.0 / 1e6
        );
        let voting = Strategy::Voting(FeatureVoting::default());
        let mut rows = vec![(
            format!("{name}: voting, k = 3"),
            Config {
                strategy: voting,
                rerank: None,
                ..Config::default()
            },
        )];
        rows.push((
            format!("{name}: voting top-8 re-ranked to 3"),
            Config {
                strategy: voting,
                rerank: Some(8),
                ..Config::default()
            },
        ));
        for (row, config) in rows {
            extra.push((row, Localizer::new(weights, m, config)?, Tally::default()));
        }
    }
    let per = map_file.len() as f64 / map.len() as f64;
    println!(
        "map full keypoints: {} bytes, {per:.0} bytes per image, {:.2} MB/m^2 at 2232 images/m^2",
        map_file.len(),
        per * 2232.0 / 1e6
    );
    let mut scratch = Box::new(Scratch::<N>::new());
    let mut rng = Pcg64::seed_from_u64(2);
    let (mut ours, mut paper, mut sift_s) = (Tally::default(), Tally::default(), Vec::new());
    for i in 0..query_set.len() {
        let image = query_set.load_image(i)?;
        let t = Instant::now();
        let g = graph(&mut sift, &image)?;
        sift_s.push(t.elapsed().as_secs_f64());
        let truth = query_set
            .camera_pose(i)
            .ok_or("query frame without ground truth")?;
        let t = Instant::now();
        let fix = localizer.locate(g.view(), &mut *scratch, &mut rng)?;
        ours.add(&fix, &truth, t.elapsed().as_secs_f64());
        ours.recall(&fix, &truth, &map_poses, &camera);
        let t = Instant::now();
        let fix = baseline.locate(g.view(), &mut *scratch, &mut rng)?;
        paper.add(&fix, &truth, t.elapsed().as_secs_f64());
        paper.recall(&fix, &truth, &map_poses, &camera);
        for (_, l, tally) in &mut extra {
            let t = Instant::now();
            let fix = l.locate(g.view(), &mut *scratch, &mut rng)?;
            tally.add(&fix, &truth, t.elapsed().as_secs_f64());
            tally.recall(&fix, &truth, &map_poses, &camera);
        }
    }
    let frames = query_set.len();
    println!(
        "{frames} query frames, {} map images, SIFT ({}) median {:.1} ms per frame",
        map.len(),
        if fast { "fast" } else { "upsampled" },
        1000.0 * median(&mut sift_s)
    );
    println!(
        "| localizer | median position error (mm) | max (mm) | median yaw error (deg) | failed | under 5 mm | graph -> pose median (ms) | recall@k |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    ours.row(&format!("embedding kNN, untrained, k = {k}"), frames);
    paper.row("baseline (paper), k = 3", frames);
    for (name, _, tally) in &mut extra {
        tally.row(name, frames);
    }
    Ok(())
}
