//! `floor map`: features, graphs and embeddings of a mapping dataset, written as a map file.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use floor_io::Dataset;

use crate::CliError;
use crate::common::{FeatureArgs, MapOptions, Model, build_map, with_nodes};

/// Arguments of `floor map`.
#[derive(Debug, Args)]
pub struct MapArgs {
    /// Mapping dataset folder (every image needs a ground-truth pose).
    #[arg(long)]
    pub dataset: PathBuf,
    /// Weights file (default: the built-in `models/default.fgcn`).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Graph nodes (and stored keypoints) per map image.
    #[arg(long, default_value_t = 256)]
    pub nodes: usize,
    /// The map file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Feature options.
    #[command(flatten)]
    pub features: FeatureArgs,
    /// Optional sections.
    #[command(flatten)]
    pub sections: MapOptions,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `floor map`.
///
/// # Errors
/// The dataset or model cannot be read, an image has too few keypoints, writing fails.
pub fn run(args: &MapArgs) -> Result<(), CliError> {
    let dataset = Dataset::open_map(&args.dataset)?;
    let model = Model::load(args.model.as_deref())?;
    let t = Instant::now();
    let bytes = with_nodes!(
        args.nodes,
        build_map(
            &dataset,
            &model,
            &args.features,
            &args.sections,
            !args.quiet
        )
    )?;
    floor_io::write_bytes_atomic(&args.out, &bytes)?;
    eprintln!(
        "{}: {} images, {} bytes ({} per image), {:.1} s, model {}",
        args.out.display(),
        dataset.len(),
        bytes.len(),
        bytes.len() / dataset.len().max(1),
        t.elapsed().as_secs_f64(),
        model.name
    );
    Ok(())
}
