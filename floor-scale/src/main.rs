//! `floor-scale`: calibrate the synthetic landmark floor on a rendered one, generate floors
//! of any area, and benchmark the landmark localizer on them (issue 22).

use std::error::Error;
use std::path::PathBuf;
use std::time::Instant;

use clap::{Parser, Subcommand};
use floor_db::Map;
use floor_features::{ImageView, Sift, SiftConfig};
use floor_localize::{Config, Consensus, LandmarkConfig, LandmarkLocalizer};
use floor_scale::bench::{self, Summary};
use floor_scale::stats::landmark_of;
use floor_scale::{Query, QueryModel, Stats, TruthFrame, calibrate, map_file};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

/// Synthetic landmark floors at scale.
#[derive(Parser)]
#[command(name = "floor-scale", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Measures the statistics on a landmark map and a query dataset of its floor with ground
    /// truth (SIFT as `floor eval` runs it: default configuration, the map's graph nodes).
    Calibrate {
        /// The landmark map (`floor map --landmarks-only`).
        #[arg(long)]
        map: PathBuf,
        /// The query dataset (images.csv, groundtruth.tum).
        #[arg(long)]
        dataset: PathBuf,
        /// Where to write the statistics (JSON).
        #[arg(long)]
        out: PathBuf,
        /// Seed of the mixture fits.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Writes the landmark map of a square floor of `--area` m^2 drawn from the statistics.
    Generate {
        /// The statistics (JSON from `calibrate`).
        #[arg(long)]
        stats: PathBuf,
        /// Floor area, m^2 (a square).
        #[arg(long)]
        area: f64,
        /// Seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The map file to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// Localizes generated query frames of a generated map, kidnapped and tracked; prints a
    /// JSON summary (and per-frame results with `--frames-out`).
    Bench {
        /// The statistics the map was generated from.
        #[arg(long)]
        stats: PathBuf,
        /// The map (from `generate`).
        #[arg(long)]
        map: PathBuf,
        /// Query frames.
        #[arg(long, default_value_t = 200)]
        queries: usize,
        /// Seed of the queries.
        #[arg(long, default_value_t = 2)]
        seed: u64,
        /// Voters (default: the localizer's).
        #[arg(long)]
        voters: Option<usize>,
        /// Nearest codes per voter.
        #[arg(long)]
        neighbours: Option<usize>,
        /// kd-tree leaves per lookup.
        #[arg(long)]
        leaves: Option<usize>,
        /// The consensus: `exhaustive` or `vote:CELL_M` (the cell vote, cells of CELL_M metres).
        #[arg(long)]
        consensus: Option<String>,
        /// Early stop: the search stops once this many keypoints agree (0: never).
        #[arg(long)]
        stop_at: Option<usize>,
        /// Voters per batch of the early stop.
        #[arg(long)]
        stop_batch: Option<usize>,
        /// A stress test beyond the measured statistics: code residuals this many times as
        /// large, detection this many times rarer, this many times the distractors.
        #[arg(long, default_value_t = 1.0)]
        difficulty: f64,
        /// Per-frame results (JSON lines).
        #[arg(long)]
        frames_out: Option<PathBuf>,
    },
}

fn main() {
    if let Err(e) = run(Cli::parse()) {
        eprintln!("floor-scale: {e}");
        std::process::exit(1);
    }
}

fn read(path: &PathBuf) -> Result<Vec<u8>, Box<dyn Error>> {
    std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()).into())
}

fn load_stats(path: &PathBuf) -> Result<Stats, Box<dyn Error>> {
    let stats: Stats =
        serde_json::from_slice(&read(path)?).map_err(|e| format!("{}: {e}", path.display()))?;
    stats.validate()?;
    Ok(stats)
}

fn run(cli: Cli) -> Result<(), Box<dyn Error>> {
    match cli.command {
        Command::Calibrate {
            map,
            dataset,
            out,
            seed,
        } => {
            let bytes = read(&map)?;
            let parsed = Map::parse(&bytes).map_err(|e| format!("{}: {e}", map.display()))?;
            let data = floor_io::dataset::Dataset::open(&dataset)?;
            let camera = data.meta().camera;
            let map_camera = parsed.camera();
            if camera.optics.is_some()
                || (camera.width, camera.height) != (map_camera.width, map_camera.height)
                || camera.metres_per_pixel != map_camera.metres_per_pixel
            {
                return Err("calibration needs query frames from the map's ideal camera".into());
            }
            let nodes = usize::from(parsed.nodes());
            let mut sift = Sift::new(SiftConfig::default().with_max_features(nodes))?;
            let mut frames = Vec::new();
            for f in data.frames() {
                let Some(base) = f.pose else { continue };
                let image = floor_io::image::load_grey(&data.root().join(&f.image))?;
                let (w, h) = image.dimensions();
                let view = ImageView::packed(image.as_raw().as_slice(), w, h)?;
                let (mut keypoints, mut descriptors) = (Vec::new(), Vec::new());
                sift.detect_and_compute(view, &mut keypoints, &mut descriptors)?;
                frames.push(TruthFrame {
                    pose: data.meta().camera_pose(&base),
                    keypoints,
                    descriptors,
                });
            }
            let source = format!(
                "floor-scale calibrate --map {} --dataset {} --seed {seed} ({} frames)",
                map.display(),
                dataset.display(),
                frames.len()
            );
            let stats = calibrate(&parsed, &frames, &source, seed)?;
            std::fs::write(&out, serde_json::to_string_pretty(&stats)?)?;
            // The real frames through the same benchmark, to compare with a generated floor
            // of the calibration map's size.
            let landmarks = *parsed.landmarks().ok_or("the map has no landmarks")?;
            let queries: Vec<Query> = frames
                .into_iter()
                .map(|f| Query {
                    truth: f
                        .keypoints
                        .iter()
                        .map(|k| {
                            landmark_of(&landmarks, &map_camera, &f.pose, k)
                                .and_then(|(i, _)| u32::try_from(i).ok())
                        })
                        .collect(),
                    pose: f.pose,
                    keypoints: f.keypoints,
                    descriptors: f.descriptors,
                })
                .collect();
            // Before (the exhaustive consensus over every voter) and the default.
            let before = LandmarkConfig {
                consensus: Consensus::Exhaustive,
                stop_at: 0,
                ..LandmarkConfig::default()
            };
            for (name, config) in [
                ("exhaustive", before),
                ("default", LandmarkConfig::default()),
            ] {
                let localizer = LandmarkLocalizer::new(parsed, Config::default(), config)?;
                let results = bench::run(
                    &localizer,
                    &queries,
                    &config,
                    &mut Pcg64::seed_from_u64(seed),
                )?;
                println!(
                    "{}",
                    serde_json::json!({"real_frames": Summary::of(&results), "config": name,
                        "landmarks": landmarks.len(), "map_bytes": bytes.len()})
                );
            }
            let q = &stats.query;
            eprintln!(
                "{} landmarks/m^2 inside ({} over the centres' box); frames: {} keypoints at most, \
                 median matched fraction {:.3}, median distractors {}, pixel residual radius median {:.3}, \
                 angle residual interquartile range {:.4} rad, code residual radius median {:.2}",
                stats.density_per_m2.round(),
                stats.density_box_per_m2.round(),
                q.max_keypoints,
                q.matched_fraction.median(),
                q.distractors.median(),
                q.pixel.radius.median(),
                q.angle.at(0.75) - q.angle.at(0.25),
                q.code.radius.median(),
            );
        }
        Command::Generate {
            stats,
            area,
            seed,
            out,
        } => {
            let stats = load_stats(&stats)?;
            if !(area.is_finite() && area > 0.0) {
                return Err("--area must be positive".into());
            }
            let t = Instant::now();
            let bytes = map_file(&stats, area.sqrt(), seed)?;
            let built = t.elapsed().as_secs_f64();
            std::fs::write(&out, &bytes)?;
            let map = Map::parse(&bytes)?;
            let n = map.landmarks().map_or(0, |l| l.len());
            println!(
                "{{\"area_m2\": {area}, \"landmarks\": {n}, \"bytes\": {}, \"mb_per_m2\": {:.4}, \"generate_s\": {built:.2}}}",
                bytes.len(),
                bytes.len() as f64 / area / 1e6
            );
        }
        Command::Bench {
            stats,
            map,
            queries,
            seed,
            voters,
            neighbours,
            leaves,
            consensus,
            stop_at,
            stop_batch,
            difficulty,
            frames_out,
        } => {
            let stats = load_stats(&stats)?;
            let bytes = read(&map)?;
            let parsed = Map::parse(&bytes).map_err(|e| format!("{}: {e}", map.display()))?;
            let landmarks = *parsed.landmarks().ok_or("the map has no landmarks")?;
            let mut config = LandmarkConfig::default();
            config.voters = voters.unwrap_or(config.voters);
            config.neighbours = neighbours.unwrap_or(config.neighbours);
            config.leaves = leaves.unwrap_or(config.leaves);
            config.stop_at = stop_at.unwrap_or(config.stop_at);
            config.stop_batch = stop_batch.unwrap_or(config.stop_batch);
            match consensus.as_deref() {
                None => {}
                Some("exhaustive") => config.consensus = Consensus::Exhaustive,
                Some(s) => {
                    let cell_m = s
                        .strip_prefix("vote:")
                        .and_then(|c| c.parse::<f64>().ok())
                        .ok_or("--consensus is exhaustive or vote:CELL_M")?;
                    config.consensus = Consensus::CellVote { cell_m };
                }
            }
            let localizer = LandmarkLocalizer::new(parsed, Config::default(), config)?;
            // The floor's side: the landmarks' extent.
            let (columns, rows) = landmarks.grid_size();
            let side = (columns.min(rows) as f64) * landmarks.cell_side();
            let model = QueryModel::new(&stats)?.with_difficulty(difficulty)?;
            let mut rng = Pcg64::seed_from_u64(seed);
            let frames: Vec<_> = (0..queries)
                .map(|_| model.query(&landmarks, side, &mut rng))
                .collect();
            let results = bench::run(&localizer, &frames, &config, &mut rng)?;
            if let Some(path) = frames_out {
                let lines: Vec<String> = results
                    .iter()
                    .map(serde_json::to_string)
                    .collect::<Result<_, _>>()?;
                std::fs::write(path, lines.join("\n") + "\n")?;
            }
            let summary = Summary::of(&results);
            println!(
                "{}",
                serde_json::json!({
                    "landmarks": landmarks.len(),
                    "map_bytes": bytes.len(),
                    "side_m": side, "difficulty": difficulty,
                    "config": {"voters": config.voters, "neighbours": config.neighbours, "leaves": config.leaves, "consensus": format!("{:?}", config.consensus), "stop_at": config.stop_at, "stop_batch": config.stop_batch},
                    "summary": summary,
                })
            );
        }
    }
    Ok(())
}
