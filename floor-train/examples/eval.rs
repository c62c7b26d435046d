//! Retrieval recall@1/3/5/15 of weights files, of their untrained twins and of the mean SIFT
//! descriptor, on the query sets of `floor synth` folders, as a markdown table.
//!
//! ```sh
//! cargo run --release -p floor-train --example eval -- --data /tmp/data-train/asphalt \
//!     --queries 0..600 --model models/default.fgcn --untrained --mean-sift
//! ```
#![allow(missing_docs)]

use std::ops::Range;
use std::path::PathBuf;

use clap::Parser;
use floor_gcn::Weights;
use floor_train::data::{Floor, Frame};
use floor_train::eval::{Embedder, embed_frames, floor_recall, ranking};
use floor_train::features::FeatureCache;
use floor_train::model::Model;
use rand_core::SeedableRng;

#[derive(Parser)]
struct Cli {
    /// `floor synth` folders to evaluate on.
    #[arg(long = "data", required = true, num_args = 1..)]
    data: Vec<PathBuf>,
    /// Query frames, `A..B`.
    #[arg(long, default_value = "0..200", value_parser = parse_range)]
    queries: Range<usize>,
    /// Weights files.
    #[arg(long = "model", num_args = 1..)]
    models: Vec<PathBuf>,
    /// Also each model's configuration with Glorot weights (seed 1), untrained.
    #[arg(long)]
    untrained: bool,
    /// Also the mean of the N strongest SIFT descriptors as the embedding.
    #[arg(long)]
    mean_sift: bool,
    /// Graph nodes (default: each model's trained N; 256 for the mean descriptor).
    #[arg(long)]
    nodes: Option<usize>,
    /// Feature cache folder.
    #[arg(long)]
    cache: Option<PathBuf>,
    /// Upsampled SIFT instead of the fast mode.
    #[arg(long)]
    upsampled: bool,
    /// Also list, per model and floor, the queries not found at k = 3: their yaw, how many
    /// map images are relevant, the rank of the first one, and the footprint overlap of the
    /// three retrieved images.
    #[arg(long)]
    failures: bool,
}

fn parse_range(s: &str) -> Result<Range<usize>, String> {
    let (a, b) = s.split_once("..").ok_or("expected A..B")?;
    Ok(a.parse().map_err(|_| "bad start")?..b.parse().map_err(|_| "bad end")?)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cli = Cli::parse();
    let sift = if cli.upsampled {
        floor_features::SiftConfig::default()
    } else {
        floor_features::SiftConfig::fast()
    };
    let cache = FeatureCache::new(floor_train::default_cache_dir(cli.cache.as_deref()), sift);
    let floors = cli
        .data
        .iter()
        .map(|p| Floor::open(p, &cache).map(|(f, _)| f))
        .collect::<Result<Vec<_>, _>>()?;
    let files: Vec<(String, Vec<u8>)> = cli
        .models
        .iter()
        .map(|p| Ok((p.display().to_string(), std::fs::read(p)?)))
        .collect::<Result<_, std::io::Error>>()?;
    println!("| embedding | floor | queries | recall@1 | recall@3 | recall@5 | recall@15 |");
    println!("|---|---|---|---|---|---|---|");
    let row = |name: &str, floor: &Floor, r: &floor_train::eval::Recall| {
        println!(
            "| {name} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} |",
            floor.name, r.queries, r.at[0], r.at[1], r.at[2], r.at[3]
        );
    };
    for (name, bytes) in &files {
        let weights = Weights::parse(bytes)?;
        let nodes = cli.nodes.unwrap_or(weights.config().trained_nodes as usize);
        for floor in &floors {
            let r = floor_recall(Embedder::Weights(&weights), floor, &cli.queries, nodes)?;
            row(name, floor, &r);
        }
        if cli.failures {
            for floor in &floors {
                failures(Embedder::Weights(&weights), floor, &cli.queries, nodes)?;
            }
        }
        if cli.untrained {
            let model = Model::init(*weights.config(), &mut rand_pcg::Pcg64::seed_from_u64(1))?;
            for floor in &floors {
                let r = floor_recall(Embedder::Model(&model), floor, &cli.queries, nodes)?;
                row(&format!("{name} untrained"), floor, &r);
            }
        }
    }
    if cli.mean_sift {
        let nodes = cli.nodes.unwrap_or(256);
        for floor in &floors {
            let r = floor_recall(Embedder::MeanSift, floor, &cli.queries, nodes)?;
            row(&format!("mean SIFT descriptor, N = {nodes}"), floor, &r);
        }
        if cli.failures {
            for floor in &floors {
                failures(Embedder::MeanSift, floor, &cli.queries, nodes)?;
            }
        }
    }
    Ok(())
}

/// Prints the queries of `floor` whose three nearest map embeddings hold no relevant image.
fn failures(
    embedder: Embedder<'_>,
    floor: &Floor,
    queries: &Range<usize>,
    nodes: usize,
) -> Result<(), floor_train::TrainError> {
    let map: Vec<&Frame> = floor.map.iter().collect();
    let range = queries.start.min(floor.queries.len())..queries.end.min(floor.queries.len());
    let qs: Vec<&Frame> = floor.queries[range.clone()].iter().collect();
    let map_e = embed_frames(embedder, floor, &map, nodes)?;
    let q_e = embed_frames(embedder, floor, &qs, nodes)?;
    println!("\n{}: queries not found at k = 3", floor.name);
    println!(
        "| query | yaw (deg) | relevant | first relevant rank | overlap of the 3 retrieved | best overlap |"
    );
    println!("|---|---|---|---|---|---|");
    for (i, (q, e)) in qs.iter().zip(&q_e).enumerate() {
        let overlaps: Vec<f64> = map
            .iter()
            .map(|m| floor.camera.overlap(&q.pose, &m.pose))
            .collect();
        let relevant = overlaps.iter().filter(|&&o| o >= 0.5).count();
        let order = ranking(e, &map_e);
        let Some(rank) = order.iter().position(|&j| overlaps[j] >= 0.5) else {
            continue;
        };
        if rank < 3 {
            continue;
        }
        let top: Vec<String> = order[..3]
            .iter()
            .map(|&j| format!("{:.2}", overlaps[j]))
            .collect();
        let best = overlaps.iter().copied().fold(0.0f64, f64::max);
        println!(
            "| {} | {:.0} | {relevant} | {} | {} | {best:.2} |",
            range.start + i,
            q.pose.yaw.to_degrees(),
            rank + 1,
            top.join(", ")
        );
    }
    Ok(())
}
