//! Every retrieval strategy on one synthetic keypoint floor, side by side: recall@k
//! (docs/ARCHITECTURE.md, "Retrieval": a retrieved map image overlaps the query footprint by at
//! least half), latency, accuracy; with full and with compressed keypoint storage. Prints
//! markdown.
//!
//! ```sh
//! cargo run --release -p floor-localize --example strategies -- [--queries 200] [--baseline 20]
//! ```
//!
//! The floor is the tests' synthetic keypoint floor (1 m^2, 40 000 features, 47 x 47 = 2209
//! images, about the paper's 2232 per m^2), with untrained seeded weights: the embedding
//! rows show what an untrained encoder retrieves, not what a trained one would.
#![allow(missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use common::*;
use floor_db::{CompressOptions, Map, Selection, VoteOptions};
use floor_gcn::Weights;
use floor_localize::{
    BaselineLocalizer, Config, FeatureVoting, Fix, Localizer, Prior, Scratch, Status, Strategy,
};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

const NODES: usize = 256;

/// Row name, compressed map, strategy, re-ranking, prior radius.
type Case = (String, bool, Strategy, Option<usize>, Option<f64>);

struct Row {
    name: String,
    found: usize,
    frames: usize,
    retrieve_ms: Vec<f64>,
    total_ms: Vec<f64>,
    error_mm: Vec<f64>,
    failed: usize,
}

impl Row {
    fn new(name: &str) -> Self {
        Self {
            name: name.to_string(),
            found: 0,
            frames: 0,
            retrieve_ms: Vec::new(),
            total_ms: Vec::new(),
            error_mm: Vec::new(),
            failed: 0,
        }
    }

    fn add(&mut self, fix: &Fix, truth: [f64; 3], poses: &[[f64; 3]], ms: f64) {
        self.frames += 1;
        self.total_ms.push(ms);
        if fix
            .neighbours
            .iter()
            .any(|&i| overlap(truth, poses[i as usize]) >= 0.5)
        {
            self.found += 1;
        }
        if fix.status == Status::Ok {
            let e = (fix.camera_pose.x - truth[0]).hypot(fix.camera_pose.y - truth[1]);
            self.error_mm.push(1000.0 * e);
        } else {
            self.failed += 1;
        }
    }

    fn print(&mut self) {
        let under5 = self.error_mm.iter().filter(|&&e| e < 5.0).count();
        println!(
            "| {} | {:.3} | {} | {:.3} | {:.3} | {:.4} | {:.1} % | {:.1} % |",
            self.name,
            self.found as f64 / self.frames as f64,
            if self.retrieve_ms.is_empty() {
                "-".to_string()
            } else {
                format!("{:.3}", median(&mut self.retrieve_ms))
            },
            median(&mut self.total_ms),
            self.total_ms.iter().copied().fold(0.0, f64::max),
            median(&mut self.error_mm),
            100.0 * self.failed as f64 / self.frames as f64,
            100.0 * under5 as f64 / self.frames as f64,
        );
    }
}

fn arg(args: &[String], name: &str, default: usize) -> usize {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let queries = arg(&args, "--queries", 200);
    let baseline_queries = arg(&args, "--baseline", 20);
    let mut rng = Pcg64::seed_from_u64(1);
    let floor = square_floor(&mut rng, 1.0, 40_000);
    let weights = weights_file(2);
    let grid = 47;
    let spacing = 1.0 / 46.0;
    let t = Instant::now();
    let full = |rng: &mut Pcg64| {
        map_file::<NODES>(&floor, &weights, grid, spacing, [0.0; 3], rng, |b| {
            b.vote_index(VoteOptions::default()).unwrap();
            b.spatial_cells(0.02).unwrap();
            b.inverted_file(64, 3).unwrap();
        })
    };
    let (plain, poses) = full(&mut Pcg64::seed_from_u64(7));
    let compress = CompressOptions {
        dims: 16,
        max_keypoints: 64,
        selection: Selection::Strongest,
    };
    let (small, _) = map_file::<NODES>(
        &floor,
        &weights,
        grid,
        spacing,
        [0.0; 3],
        &mut Pcg64::seed_from_u64(7),
        |b| {
            b.vote_index(VoteOptions::default()).unwrap();
            b.spatial_cells(0.02).unwrap();
            b.inverted_file(64, 3).unwrap();
            b.compress_keypoints(compress).unwrap();
        },
    );
    let w = Weights::parse(&weights).unwrap();
    let map = Map::parse(&plain).unwrap();
    let small_map = Map::parse(&small).unwrap();
    eprintln!("maps built in {:.1} s", t.elapsed().as_secs_f64());
    for (name, bytes, m) in [("full", &plain, &map), ("compressed", &small, &small_map)] {
        let per = bytes.len() as f64 / m.len() as f64;
        println!(
            "map {name}: {} images, {} bytes, {:.0} bytes per image, {:.2} MB/m^2 at 2232 images/m^2",
            m.len(),
            bytes.len(),
            per,
            per * 2232.0 / 1e6,
        );
        for (tag, len) in m.sections() {
            println!(
                "  {tag}: {len} bytes ({:.1} per image)",
                len as f64 / m.len() as f64
            );
        }
    }
    let frames = random_frames::<NODES>(&floor, queries, &mut rng);
    let voting = |neighbours, leaves| {
        Strategy::Voting(FeatureVoting {
            neighbours,
            leaves,
            ..FeatureVoting::default()
        })
    };
    let embedding = Strategy::Embedding { probes: None };
    let cases: Vec<Case> = vec![
        (
            "embedding kNN exact (untrained)".into(),
            false,
            embedding,
            None,
            None,
        ),
        (
            "embedding kNN, IVF 64 lists, 8 probes".into(),
            false,
            Strategy::Embedding { probes: Some(8) },
            None,
            None,
        ),
        (
            "embedding top-32 re-ranked to 3".into(),
            false,
            embedding,
            Some(32),
            None,
        ),
        (
            "embedding + prior r = 2 cm".into(),
            false,
            embedding,
            None,
            Some(0.02),
        ),
        ("voting m=1, 1 leaf".into(), false, voting(1, 1), None, None),
        ("voting m=4, 1 leaf".into(), false, voting(4, 1), None, None),
        (
            "voting m=4, 4 leaves (default)".into(),
            false,
            voting(4, 4),
            None,
            None,
        ),
        (
            "voting m=4, 4 leaves, top-8 re-ranked to 3".into(),
            false,
            voting(4, 4),
            Some(8),
            None,
        ),
        (
            "voting + prior r = 2 cm".into(),
            false,
            voting(4, 4),
            None,
            Some(0.02),
        ),
        (
            "compressed map: voting m=4, 4 leaves".into(),
            true,
            voting(4, 4),
            None,
            None,
        ),
        (
            "compressed map: voting, top-8 re-ranked to 3".into(),
            true,
            voting(4, 4),
            Some(8),
            None,
        ),
    ];
    println!();
    println!(
        "{queries} queries (random pose and yaw, 0.05 px keypoint noise), k = 3, N = {NODES}, 2209 map images"
    );
    println!();
    println!(
        "| strategy | recall@3 | retrieval median (ms) | graph -> pose median (ms) | max (ms) | median position error (mm) | failed | under 5 mm |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut scratch = Box::new(Scratch::<NODES>::new());
    let mut qrng = Pcg64::seed_from_u64(5);
    for (name, compressed, strategy, rerank, prior) in cases {
        let m = if compressed { small_map } else { map };
        let config = Config {
            strategy,
            rerank,
            ..Config::default()
        };
        let localizer = Localizer::new(w, m, config).unwrap();
        let mut row = Row::new(&name);
        for (truth, graph) in &frames {
            // A tracking prior a few millimetres off the truth.
            let p = prior.map(|radius| Prior {
                x: truth[0] + 0.004 * (unit(&mut qrng) - 0.5),
                y: truth[1] + 0.004 * (unit(&mut qrng) - 0.5),
                radius,
            });
            let t = Instant::now();
            let _ = localizer
                .retrieve(graph.view(), &mut *scratch, p.as_ref())
                .unwrap();
            row.retrieve_ms.push(1000.0 * t.elapsed().as_secs_f64());
            let t = Instant::now();
            let fix = match &p {
                Some(p) => localizer.locate_near(graph.view(), p, &mut *scratch, &mut qrng),
                None => localizer.locate(graph.view(), &mut *scratch, &mut qrng),
            }
            .unwrap();
            row.add(&fix, *truth, &poses, 1000.0 * t.elapsed().as_secs_f64());
        }
        row.print();
    }
    let baseline = BaselineLocalizer::new(map, Config::default()).unwrap();
    let mut row = Row::new(&format!(
        "baseline (paper), first {baseline_queries} queries"
    ));
    for (truth, graph) in frames.iter().take(baseline_queries) {
        let t = Instant::now();
        let fix = baseline
            .locate(graph.view(), &mut *scratch, &mut qrng)
            .unwrap();
        row.add(&fix, *truth, &poses, 1000.0 * t.elapsed().as_secs_f64());
    }
    row.print();
}
