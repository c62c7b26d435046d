//! `floor demo`: the whole job on a fresh machine. Synthesises a small floor (map and query
//! sets), builds the map with the default model, localizes every query frame with ours and
//! with the paper's baseline, and prints the accuracy and speed table.

use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, Parser};
use floor_io::Dataset;

use crate::common::{
    EstimatorArg, FeatureArgs, LocateArgs, MapOptions, Model, PositionArg, RetrievalArg, build_map,
    localize_dataset,
};
use crate::eval::{Report, report};
use crate::synth::Texture;
use crate::{Cli, CliError, Command};

/// Arguments of `floor demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Working folder (default: a new folder under the system's temporary directory).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Side of the mapped square, metres.
    #[arg(long, default_value_t = 0.25)]
    pub area: f64,
    /// Query frames (random poses, any yaw).
    #[arg(long, default_value_t = 100)]
    pub queries: usize,
    /// Floor kind.
    #[arg(long, value_enum, default_value_t = Texture::Asphalt)]
    pub texture: Texture,
    /// The paper's camera (808x608 at 0.135 mm/px) instead of the half preset.
    #[arg(long)]
    pub full: bool,
    /// Neighbours.
    #[arg(long, default_value_t = 3)]
    pub k: usize,
    /// Seed of the floor and the query poses.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Feature options.
    #[command(flatten)]
    pub features: FeatureArgs,
}

/// Runs `floor demo`.
///
/// # Errors
/// Synthesis, mapping or localization fails (the message says which file).
pub fn run(args: &DemoArgs) -> Result<(), CliError> {
    let started = Instant::now();
    let root = match &args.out {
        Some(p) => p.clone(),
        None => std::env::temp_dir().join(format!("floor-demo-{}", std::process::id())),
    };
    let area = args.area.to_string();
    let queries = args.queries.to_string();
    let seed = args.seed.to_string();
    let texture = format!("{:?}", args.texture).to_lowercase();
    let mut argv = vec![
        "floor",
        "synth",
        "--out",
        root.to_str().ok_or("--out must be valid UTF-8")?,
        "--area",
        &area,
        "--queries",
        &queries,
        "--seed",
        &seed,
        "--texture",
        &texture,
    ];
    if !args.full {
        argv.push("--half");
    }
    let Command::Synth(synth) = Cli::try_parse_from(&argv)?.command else {
        return Err("internal: synth arguments".into());
    };
    eprintln!(
        "1/3 synthesising a {texture} floor of {} m x {} m in {}",
        args.area,
        args.area,
        root.display()
    );
    crate::synth::run(&synth)?;
    let map_set = Dataset::open_map(root.join("map"))?;
    let query_set = Dataset::open(root.join("query"))?;
    let model = Model::load(None)?;

    eprintln!(
        "2/3 building the map of {} images with {}",
        map_set.len(),
        model.name
    );
    let t = Instant::now();
    let frames = crate::common::ground_truth_frames(&map_set)?;
    let map = build_map::<256>(
        &map_set,
        &frames,
        &model,
        &args.features,
        &MapOptions::default(),
        true,
    )?;
    let map_s = t.elapsed().as_secs_f64();
    floor_io::write_bytes_atomic(&root.join("floor.fmap"), &map)?;

    eprintln!(
        "3/3 localizing {} query frames: ours, the learned embedding alone, the paper's baseline",
        query_set.len()
    );
    let mut locate = LocateArgs {
        model: None,
        nodes: Some(256),
        k: args.k,
        position: PositionArg::Projected,
        estimator: EstimatorArg::Rigid,
        retrieval: None,
        probes: None,
        rerank: None,
        voters: None,
        baseline: false,
        seed: 1,
        features: args.features,
    };
    let ours = localize_dataset::<256>(&map, &model, &query_set, &locate, true)?;
    let name_ours = format!("ours ({})", locate.describe());
    let r_ours = report(&map, &query_set, args.k, &ours)?;
    crate::locate::write_run(&root.join("run"), &ours)?;
    locate.retrieval = Some(RetrievalArg::Embedding);
    locate.rerank = Some(0);
    let knn = localize_dataset::<256>(&map, &model, &query_set, &locate, true)?;
    let name_knn = format!("ours ({}, learned model alone)", locate.describe());
    let r_knn = report(&map, &query_set, args.k, &knn)?;
    locate.baseline = true;
    let base = localize_dataset::<256>(&map, &model, &query_set, &locate, true)?;
    let r_base = report(&map, &query_set, args.k, &base)?;

    let cam = query_set.meta().camera;
    println!(
        "\nfloor demo: {} floor, {} map images ({} bytes, built in {map_s:.1} s), {} query frames, {}x{} px at {} mm/px, SIFT {}, k = {}\n",
        texture,
        map_set.len(),
        map.len(),
        query_set.len(),
        cam.width,
        cam.height,
        cam.meters_per_pixel * 1e3,
        if args.features.fast {
            "fast"
        } else {
            "upsampled"
        },
        args.k
    );
    println!("{}", Report::header());
    println!("{}", r_ours.row(&name_ours));
    println!("{}", r_knn.row(&name_knn));
    println!("{}", r_base.row("baseline (paper)"));
    println!(
        "\ngraph -> pose: ours {:.3} ms, baseline {:.3} ms median: {:.0}x faster on this {}-image map\n",
        r_ours.graph_to_pose.median_ms,
        r_base.graph_to_pose.median_ms,
        r_base.graph_to_pose.median_ms / r_ours.graph_to_pose.median_ms,
        map_set.len()
    );
    println!("{}", r_ours.stages());
    println!(
        "estimate.tum and frames.csv in {}; check with: evo_ape tum {} {}",
        root.join("run").display(),
        root.join("query/groundtruth.tum").display(),
        root.join("run/estimate.tum").display()
    );
    eprintln!("done in {:.1} s", started.elapsed().as_secs_f64());
    Ok(())
}
